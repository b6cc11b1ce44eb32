//! Triangle, with optional per-vertex normals, colours and texture
//! coordinates interpolated by barycentric coordinates.
//!
//! Guarantees: the test is the watertight algorithm of Woop, Benthin and
//! Wald (JCGT 2013) as in pbrt-v4: the vertices are translated to the ray
//! origin, sheared so the ray runs along +z, and the three 2-D edge
//! functions decide inside/outside. A ray through a shared edge or vertex of
//! two triangles hits at least one of them (no cracks), and a degenerate
//! (zero-area) triangle is never hit. The hit point is the barycentric
//! combination of the vertices, with pbrt's error bound γ₇·Σ|bᵢ pᵢ|.
//!
//! (u, v): the interpolated `uvs` when given, else the barycentric
//! coordinates (b₁, b₂) of vertices 1 and 2, Embree's convention.

use super::Shape;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::{max_abs, Color, Vec2, Vec3, ERROR_SCALE};

/// Optional per-vertex data of a triangle.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VertexAttributes {
    /// Shading normals (any length; normalised after interpolation).
    pub normals: Option<[Vec3; 3]>,
    /// Vertex colours (Gouraud).
    pub colors: Option<[Color; 3]>,
    /// Texture coordinates.
    pub uvs: Option<[Vec2; 3]>,
}

/// A triangle `v0 v1 v2`; its geometric normal follows the winding,
/// `(v1 − v0) × (v2 − v0)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Triangle {
    /// The three vertices.
    pub vertices: [Vec3; 3],
    normal: Vec3,
    /// Per-vertex data, boxed so that plain triangles stay small.
    pub attributes: Option<Box<VertexAttributes>>,
}

/// Barycentric coordinates and parameter of a ray–triangle hit.
#[derive(Clone, Copy, Debug)]
struct Barycentric {
    t: f64,
    b: [f64; 3],
}

impl Triangle {
    /// A triangle without per-vertex data.
    pub fn new(vertices: [Vec3; 3]) -> Self {
        Self::with_attributes(vertices, None)
    }

    /// A triangle with optional per-vertex data (attributes with every field
    /// `None` are dropped).
    pub fn with_attributes(vertices: [Vec3; 3], attributes: Option<VertexAttributes>) -> Self {
        let [a, b, c] = vertices;
        let n = (b - a).cross(c - a);
        let normal = if n.length_squared() > 0.0 {
            n.normalize()
        } else {
            Vec3::ZERO
        };
        let attributes = attributes
            .filter(|a| a.normals.is_some() || a.colors.is_some() || a.uvs.is_some())
            .map(Box::new);
        Self {
            vertices,
            normal,
            attributes,
        }
    }

    /// True when the triangle has zero area (it is never hit).
    pub fn is_degenerate(&self) -> bool {
        self.normal == Vec3::ZERO
    }

    /// The unit geometric normal (zero for a degenerate triangle).
    pub fn normal(&self) -> Vec3 {
        self.normal
    }

    #[inline]
    fn barycentric(&self, ray: &Ray) -> Option<Barycentric> {
        if self.is_degenerate() {
            return None;
        }
        let d = ray.dir;
        // Permute so that the ray's largest direction component becomes z.
        let kz = d.abs().max_position();
        let kx = (kz + 1) % 3;
        let ky = (kx + 1) % 3;
        let perm = |v: Vec3| Vec3::new(v[kx], v[ky], v[kz]);
        let d = perm(d);
        let mut p0 = perm(self.vertices[0] - ray.origin);
        let mut p1 = perm(self.vertices[1] - ray.origin);
        let mut p2 = perm(self.vertices[2] - ray.origin);
        // Shear so that the ray runs along +z.
        let sx = -d.x / d.z;
        let sy = -d.y / d.z;
        let sz = 1.0 / d.z;
        p0.x += sx * p0.z;
        p0.y += sy * p0.z;
        p1.x += sx * p1.z;
        p1.y += sy * p1.z;
        p2.x += sx * p2.z;
        p2.y += sy * p2.z;
        // Edge functions; e_i is the signed area opposite vertex i.
        let e0 = difference_of_products(p1.x, p2.y, p1.y, p2.x);
        let e1 = difference_of_products(p2.x, p0.y, p2.y, p0.x);
        let e2 = difference_of_products(p0.x, p1.y, p0.y, p1.x);
        if (e0 < 0.0 || e1 < 0.0 || e2 < 0.0) && (e0 > 0.0 || e1 > 0.0 || e2 > 0.0) {
            return None;
        }
        let det = e0 + e1 + e2;
        if det == 0.0 {
            return None;
        }
        let t_scaled = (e0 * p0.z + e1 * p1.z + e2 * p2.z) * sz;
        // Reject on the scaled t before dividing (det may be negative).
        if det < 0.0 && (t_scaled >= ray.t_min * det || t_scaled <= ray.t_max * det)
            || det > 0.0 && (t_scaled <= ray.t_min * det || t_scaled >= ray.t_max * det)
        {
            return None;
        }
        let inv = 1.0 / det;
        let t = t_scaled * inv;
        if !ray.accepts(t) {
            return None;
        }
        Some(Barycentric {
            t,
            b: [e0 * inv, e1 * inv, e2 * inv],
        })
    }
}

/// `a·b − c·d` with one rounding error (Kahan's algorithm).
#[inline]
fn difference_of_products(a: f64, b: f64, c: f64, d: f64) -> f64 {
    let cd = c * d;
    let err = (-c).mul_add(d, cd);
    a.mul_add(b, -cd) + err
}

impl Shape for Triangle {
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let Barycentric { t, b } = self.barycentric(ray)?;
        let [p0, p1, p2] = self.vertices;
        let (w0, w1, w2) = (b[0] * p0, b[1] * p1, b[2] * p2);
        let point = w0 + w1 + w2;
        let error = ERROR_SCALE * max_abs(w0.abs() + w1.abs() + w2.abs());
        let bary = Vec2::new(b[1], b[2]);
        let mut hit = Hit::new(t, point, error, self.normal, bary);
        if let Some(attr) = &self.attributes {
            if let Some([n0, n1, n2]) = attr.normals {
                let n = b[0] * n0 + b[1] * n1 + b[2] * n2;
                if n.length_squared() > 0.0 {
                    hit.shading_normal = n.normalize();
                }
            }
            if let Some([c0, c1, c2]) = attr.colors {
                hit.vertex_color = Some(b[0] * c0 + b[1] * c1 + b[2] * c2);
            }
            if let Some([t0, t1, t2]) = attr.uvs {
                hit.uv = b[0] * t0 + b[1] * t1 + b[2] * t2;
            }
        }
        Some(hit)
    }

    #[inline]
    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.barycentric(ray).map(|b| b.t)
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        self.barycentric(ray).is_some()
    }

    /// A flat surface is crossed at most once.
    fn crossings(&self, ray: &Ray) -> u32 {
        u32::from(self.occluded(ray))
    }

    fn bounds(&self) -> Aabb {
        Aabb::from_points(self.vertices)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::test_util::*;
    use proptest::prelude::*;

    fn tri() -> Triangle {
        Triangle::new([Vec3::ZERO, Vec3::X, Vec3::Y])
    }

    #[test]
    fn hit_returns_barycentrics_that_reproduce_the_point() {
        let r = Ray::new(Vec3::new(0.25, 0.5, 1.0), -Vec3::Z);
        let h = tri().intersect(&r).unwrap();
        assert_eq!(h.t, 1.0);
        assert!((h.barycentrics - Vec2::new(0.25, 0.5)).length() < 1e-15);
        let b0 = 1.0 - h.barycentrics.x - h.barycentrics.y;
        let p = b0 * Vec3::ZERO + h.barycentrics.x * Vec3::X + h.barycentrics.y * Vec3::Y;
        assert!(close(p, h.point, 1e-15));
        assert_eq!(h.geometric_normal, Vec3::Z);
        assert_valid_hit(&h);
    }

    #[test]
    fn both_sides_hit_and_outside_misses() {
        let t = tri();
        assert!(t.intersect(&Ray::new(Vec3::new(0.2, 0.2, -1.0), Vec3::Z)).is_some());
        assert!(t.intersect(&Ray::new(Vec3::new(0.6, 0.6, 1.0), -Vec3::Z)).is_none());
        assert!(t.intersect(&Ray::new(Vec3::new(-0.1, 0.2, 1.0), -Vec3::Z)).is_none());
    }

    #[test]
    fn parallel_ray_in_plane_misses() {
        assert!(tri().intersect(&Ray::new(Vec3::new(-1.0, 0.2, 0.0), Vec3::X)).is_none());
    }

    #[test]
    fn degenerate_triangles_are_never_hit() {
        let collinear = Triangle::new([Vec3::ZERO, Vec3::X, 2.0 * Vec3::X]);
        assert!(collinear.is_degenerate());
        assert!(collinear
            .intersect(&Ray::new(Vec3::new(0.5, 0.0, 1.0), -Vec3::Z))
            .is_none());
        let point = Triangle::new([Vec3::ONE; 3]);
        assert!(point.intersect(&Ray::new(Vec3::new(1.0, 1.0, 2.0), -Vec3::Z)).is_none());
    }

    #[test]
    fn sliver_triangle_is_hit_inside_and_missed_outside() {
        let s = Triangle::new([Vec3::ZERO, Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.5, 1e-9, 0.0)]);
        assert!(!s.is_degenerate());
        assert!(s.intersect(&Ray::new(Vec3::new(0.5, 0.5e-9, 1.0), -Vec3::Z)).is_some());
        assert!(s.intersect(&Ray::new(Vec3::new(0.5, 2e-9, 1.0), -Vec3::Z)).is_none());
    }

    #[test]
    fn shared_edge_is_watertight() {
        // Two triangles of a quad; rays exactly along the diagonal.
        let a = Triangle::new([Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0)]);
        let b = Triangle::new([Vec3::ZERO, Vec3::new(1.0, 1.0, 0.0), Vec3::Y]);
        let dir = Vec3::new(0.1, -0.2, -1.0).normalize();
        for i in 1..1000 {
            let s = i as f64 / 1000.0;
            // Start 3 units above the diagonal point (s, s, 0), along -dir.
            let r = Ray::new(Vec3::new(s, s, 0.0) - dir * (3.0 / -dir.z), dir);
            assert!(a.occluded(&r) || b.occluded(&r), "crack at s = {s}");
        }
    }

    #[test]
    fn interpolates_vertex_attributes() {
        let attr = VertexAttributes {
            normals: Some([Vec3::Z, Vec3::Z, Vec3::new(0.0, 1.0, 1.0)]),
            colors: Some([Vec3::X, Vec3::Y, Vec3::Z]),
            uvs: Some([Vec2::ZERO, Vec2::new(2.0, 0.0), Vec2::new(0.0, 2.0)]),
        };
        let t = Triangle::with_attributes([Vec3::ZERO, Vec3::X, Vec3::Y], Some(attr));
        let h = t.intersect(&Ray::new(Vec3::new(0.25, 0.5, 1.0), -Vec3::Z)).unwrap();
        assert!(close(h.vertex_color.unwrap(), Vec3::new(0.25, 0.25, 0.5), 1e-12));
        assert!((h.uv - Vec2::new(0.5, 1.0)).length() < 1e-12);
        assert!(close(h.shading_normal, Vec3::new(0.0, 0.5, 1.0).normalize(), 1e-12));
        assert_eq!(h.geometric_normal, Vec3::Z);
    }

    #[test]
    fn huge_coordinates() {
        let o = Vec3::splat(1e9);
        let t = Triangle::new([o, o + Vec3::X * 1e3, o + Vec3::Y * 1e3]);
        let h = t
            .intersect(&Ray::new(o + Vec3::new(100.0, 100.0, 50.0), -Vec3::Z))
            .unwrap();
        assert!((h.t - 50.0).abs() < 1e-6);
    }

    proptest! {
        #[test]
        fn barycentrics_sum_to_one_and_reproduce_point(
            ax in -5.0..5.0f64, ay in -5.0..5.0f64, az in -5.0..5.0f64,
            bx in -5.0..5.0f64, by in -5.0..5.0f64, bz in -5.0..5.0f64,
            w1 in 0.01..0.98f64, w2f in 0.01..0.99f64, ox in -9.0..9.0f64, oy in -9.0..9.0f64, oz in -9.0..9.0f64) {
            let v = [Vec3::new(1.0, 0.0, 0.0), Vec3::new(ax, ay, az), Vec3::new(bx, by, bz)];
            let t = Triangle::new(v);
            prop_assume!(!t.is_degenerate());
            prop_assume!((v[1] - v[0]).cross(v[2] - v[0]).length() > 1e-2);
            let w2 = (1.0 - w1) * w2f;
            let target = (1.0 - w1 - w2) * v[0] + w1 * v[1] + w2 * v[2];
            let o = Vec3::new(ox, oy, oz);
            // Not (nearly) in the triangle's plane: the ray then crosses it, so a
            // miss of the interior point it aims at is a bug, not rounding.
            prop_assume!(t.normal().dot(o - v[0]).abs() > 1e-3);
            let r = Ray::new(o, (target - o).normalize());
            let h = t.intersect(&r);
            prop_assert!(h.is_some(), "aimed at an interior point, missed");
            prop_assert!(t.occluded(&r));
            let h = h.unwrap();
            assert_valid_hit(&h);
            let b = h.barycentrics;
            let p = (1.0 - b.x - b.y) * v[0] + b.x * v[1] + b.y * v[2];
            prop_assert!((p - h.point).length() < 1e-9);
            prop_assert!((h.point - target).length() < 1e-6);
            prop_assert!(t.normal().dot(h.point - v[0]).abs() < 1e-9);
        }

        /// Two coplanar triangles sharing the edge (a, b), their third
        /// vertices on opposite sides of it: a ray aimed at a point of the
        /// shared edge hits one or both, never neither, with either winding
        /// of the second triangle.
        #[test]
        fn shared_edge_of_two_triangles_is_never_missed(
            px in -5.0..5.0f64, py in -5.0..5.0f64, pz in -5.0..5.0f64,
            ax in -5.0..5.0f64, ay in -5.0..5.0f64, az in -5.0..5.0f64,
            bx in -5.0..5.0f64, by in -5.0..5.0f64, bz in -5.0..5.0f64,
            slide in -0.5..0.5f64, s in 0.001..0.999f64,
            ox in -9.0..9.0f64, oy in -9.0..9.0f64, oz in -9.0..9.0f64, same_winding in any::<bool>()) {
            let (p, a, b) = (Vec3::new(px, py, pz), Vec3::new(ax, ay, az), Vec3::new(bx, by, bz));
            // The third vertex of the second triangle: p mirrored through the
            // edge's midpoint, slid along the edge (it stays on the far side).
            let q = a + b - p + slide * (b - a);
            let first = Triangle::new([p, a, b]);
            let second = Triangle::new(if same_winding { [b, a, q] } else { [a, b, q] });
            prop_assume!((a - p).cross(b - p).length() > 1e-2 * (b - a).length_squared());
            prop_assume!(!second.is_degenerate());
            let o = Vec3::new(ox, oy, oz);
            prop_assume!(first.normal().dot(o - p).abs() > 1e-3);
            let target = a + s * (b - a);
            let r = Ray::new(o, (target - o).normalize());
            prop_assert!(first.occluded(&r) || second.occluded(&r), "crack at s = {}", s);
            prop_assert_eq!(first.intersect(&r).is_some(), first.occluded(&r));
            prop_assert_eq!(second.intersect(&r).is_some(), second.occluded(&r));
        }
    }
}
