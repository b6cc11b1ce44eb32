//! The record of a ray meeting a surface.

use crate::math::{Color, Vec2, Vec3};

/// Where and how a ray met a surface.
///
/// Normals are unit length. `geometric_normal` is the true surface normal
/// with the orientation the shape defines (outward for closed solids, the
/// winding's normal for triangles and polygons); `shading_normal` is the
/// interpolated normal when the surface has one, else the geometric normal.
/// The integrator flips both to the ray's side; shapes do not.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit.
    pub t: f64,
    /// World-space hit point.
    pub point: Vec3,
    /// Conservative bound on the absolute error of each component of `point`;
    /// secondary rays start `point` offset along the normal by this much, which
    /// avoids self-intersection at every scale without a fixed epsilon.
    pub point_error: f64,
    /// True surface normal (unit length).
    pub geometric_normal: Vec3,
    /// Normal used for shading (unit length).
    pub shading_normal: Vec3,
    /// Surface parameterisation, used by textures (see each shape's docs).
    pub uv: Vec2,
    /// Barycentric coordinates of vertices 1 and 2 for triangles (Embree's
    /// `u`, `v`); the same as `uv` for other shapes.
    pub barycentrics: Vec2,
    /// Interpolated per-vertex colour, when the surface has vertex colours.
    pub vertex_color: Option<Color>,
    /// Index of the scene object that was hit (filled in by the scene).
    pub object: u32,
    /// Index of the primitive within that object (e.g. a mesh triangle).
    pub primitive: u32,
    /// Whether the surface bounds a solid (filled in by the scene): only
    /// then does a refracted ray enter or leave a medium.
    pub closed: bool,
    /// The scene material at the hit (filled in by the scene; 0, the
    /// default material, before). Carried in the hit rather than paired
    /// with it, so that a hit passes from the shape to the shader without
    /// being copied into a new aggregate: each such copy was a `memcpy`
    /// whose wide loads straddled the shape's field stores and missed
    /// store-to-load forwarding.
    pub material: u32,
}

impl Hit {
    /// A hit with the fields every surface must supply; the normal is used
    /// for both shading and geometry, and the barycentrics equal `uv`.
    #[inline]
    pub fn new(t: f64, point: Vec3, point_error: f64, normal: Vec3, uv: Vec2) -> Self {
        Self {
            t,
            point,
            point_error,
            geometric_normal: normal,
            shading_normal: normal,
            uv,
            barycentrics: uv,
            vertex_color: None,
            object: 0,
            primitive: 0,
            closed: false,
            material: 0,
        }
    }

    /// The point from which a secondary ray leaving in direction `dir` must
    /// start so that it cannot hit this surface again through rounding:
    /// `point` moved along the geometric normal, to the side `dir` goes, by
    /// the error bound projected onto the normal (pbrt-v4's OffsetRayOrigin).
    #[inline]
    pub fn spawn_origin(&self, dir: Vec3) -> Vec3 {
        let n = self.geometric_normal;
        let d = 2.0 * self.point_error * n.abs().element_sum();
        let offset = if n.dot(dir) < 0.0 { -d * n } else { d * n };
        self.point + offset
    }
}
