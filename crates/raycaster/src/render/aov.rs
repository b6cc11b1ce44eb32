//! Arbitrary output values: what the pixel-centre ray of each pixel hit.

use super::integrator::oriented_normals;
use crate::geometry::Hit;
use crate::math::Vec3;

/// One pixel's AOV record.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AovSample {
    /// Distance along the unit ray direction; +∞ on a miss.
    pub depth: f32,
    /// World-space shading normal, on the side of the geometric normal that
    /// faces the ray (the normal the point is shaded with); 0 on a miss.
    pub normal: [f32; 3],
    /// Object index; −1 on a miss.
    pub object: i32,
    /// Primitive index within the object; −1 on a miss.
    pub primitive: i32,
    /// Barycentrics of vertices 1 and 2 for triangles, else the surface (u, v); 0 on a miss.
    pub uv: [f32; 2],
}

impl AovSample {
    /// The record of a ray that hit nothing.
    pub const MISS: Self = Self {
        depth: f32::INFINITY,
        normal: [0.0; 3],
        object: -1,
        primitive: -1,
        uv: [0.0; 2],
    };

    /// The record of a hit by a ray travelling along `dir`.
    pub fn from_hit(hit: &Hit, dir: Vec3) -> Self {
        // The normal the integrator shades with (see its conventions).
        let (_, n) = oriented_normals(hit, dir);
        Self {
            depth: hit.t as f32,
            normal: n.as_vec3().to_array(),
            object: hit.object as i32,
            primitive: hit.primitive as i32,
            uv: hit.barycentrics.as_vec2().to_array(),
        }
    }
}

/// AOV records for a whole image, row-major from the top-left.
#[derive(Clone, Debug, PartialEq)]
pub struct AovBuffer {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// One record per pixel.
    pub samples: Vec<AovSample>,
}
