//! Sphere: `|p - center| = radius`.
//!
//! Guarantees: the roots come from a cancellation-free quadratic (see
//! `roots`) on the ray origin taken relative to the centre, so
//! a small sphere far from the origin or far along the ray keeps its
//! precision; the hit point is re-projected onto the sphere, so its error
//! bound is a few ulps of `|center| + radius`, independent of `t`. A ray
//! starting inside hits the far side; a tangent ray hits at its one root.
//!
//! (u, v): `u = 0.5 + atan2(x, z) / 2π` around the +Y axis, `v` from 0 at the
//! −Y pole to 1 at the +Y pole, both in [0, 1].

use super::Shape;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::{max_abs, Vec2, Vec3, ERROR_SCALE};
use std::f64::consts::PI;

/// A sphere given by centre and radius (> 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    /// Centre.
    pub center: Vec3,
    /// Radius, > 0.
    pub radius: f64,
}

impl Sphere {
    /// A sphere; `radius` must be positive.
    pub fn new(center: Vec3, radius: f64) -> Self {
        debug_assert!(radius > 0.0);
        Self { center, radius }
    }

    /// Both roots of the ray–sphere quadratic, as ray parameters.
    ///
    /// The discriminant is computed from the distance between the centre
    /// and the ray's line (pbrt-v4, after Haines et al., "Precision
    /// Improvements for Ray/Sphere Intersection", Ray Tracing Gems 2019):
    /// `b²/4 − ac = a (r² − |f|²)` with `f` the perpendicular from the centre
    /// to the line, factored as `(r − |f|)(r + |f|)`. The textbook form
    /// `b² − 4ac` cancels catastrophically for a small sphere seen from afar.
    #[inline]
    fn roots(&self, ray: &Ray) -> Option<(f64, f64)> {
        let oc = ray.origin - self.center;
        let a = ray.dir.length_squared();
        let b_half = oc.dot(ray.dir);
        if a == 0.0 {
            return None;
        }
        // Rejections first, without a division (dividers are shared by
        // the two hyperthreads of a core): g = a·f, where f is the
        // perpendicular from the centre to the ray's line, so |f| > r is
        // |g|² > a²r². A clear miss costs no square root or division; near
        // tangency the factored form below decides.
        let g = a * oc - b_half * ray.dir;
        let r2 = self.radius * self.radius;
        let g2 = g.length_squared();
        if g2 > a * a * r2 * (1.0 + 1e-6) {
            return None;
        }
        // The whole sphere outside (t_min, t_max): nothing to solve. With
        // t_center = −b/a, |t_center − t| ≥ r/√a becomes (b + a·t)² ≥ a·r²
        // on the right side; this culls most of the overlapping spheres
        // behind a hit already found.
        let slack = a * r2 * (1.0 + 1e-9);
        let beyond = -b_half - a * ray.t_max;
        let before = a * ray.t_min + b_half;
        if (beyond >= 0.0 && beyond * beyond >= slack) || (before >= 0.0 && before * before >= slack) {
            return None;
        }
        let inv_a = 1.0 / a;
        let lf2 = g2 * inv_a * inv_a;
        let lf = lf2.sqrt();
        let disc = a * (self.radius - lf) * (self.radius + lf);
        if disc < 0.0 {
            return None;
        }
        // c = |oc|² − r², as (|oc| − r)(|oc| + r) for the same reason.
        let l = oc.length();
        let c = (l - self.radius) * (l + self.radius);
        let q = -(b_half + disc.sqrt().copysign(b_half));
        if q == 0.0 {
            return Some((0.0, 0.0));
        }
        let (t0, t1) = (q * inv_a, c / q);
        Some(if t0 <= t1 { (t0, t1) } else { (t1, t0) })
    }

    #[inline]
    fn closest_root(&self, ray: &Ray) -> Option<f64> {
        let (t0, t1) = self.roots(ray)?;
        if ray.accepts(t0) {
            Some(t0)
        } else if ray.accepts(t1) {
            Some(t1)
        } else {
            None
        }
    }
}

impl Shape for Sphere {
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let t = self.closest_root(ray)?;
        let rel = ray.at(t) - self.center;
        let len = rel.length();
        if len == 0.0 {
            return None;
        }
        let n = rel / len;
        let point = self.center + n * self.radius;
        let error = ERROR_SCALE * (max_abs(self.center) + self.radius);
        let u = 0.5 + n.x.atan2(n.z) / (2.0 * PI);
        let v = 1.0 - n.y.clamp(-1.0, 1.0).acos() / PI;
        Some(Hit::new(t, point, error, n, Vec2::new(u, v)))
    }

    #[inline]
    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.closest_root(ray)
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        self.closest_root(ray).is_some()
    }

    fn bounds(&self) -> Aabb {
        let r = Vec3::splat(self.radius);
        Aabb::new(self.center - r, self.center + r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::test_util::*;
    use proptest::prelude::*;

    fn unit() -> Sphere {
        Sphere::new(Vec3::ZERO, 1.0)
    }

    #[test]
    fn head_on_hit() {
        let h = unit().intersect(&Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z)).unwrap();
        assert_eq!(h.t, 4.0);
        assert!(close(h.point, Vec3::new(0.0, 0.0, -1.0), 1e-15));
        assert!(close(h.geometric_normal, -Vec3::Z, 1e-15));
        assert_valid_hit(&h);
    }

    #[test]
    fn miss_has_negative_discriminant() {
        assert!(unit()
            .intersect(&Ray::new(Vec3::new(0.0, 1.5, -5.0), Vec3::Z))
            .is_none());
    }

    #[test]
    fn ray_from_inside_hits_far_side_with_outward_normal() {
        let h = unit().intersect(&Ray::new(Vec3::ZERO, Vec3::X)).unwrap();
        assert_eq!(h.t, 1.0);
        assert!(close(h.geometric_normal, Vec3::X, 1e-15));
    }

    #[test]
    fn tangent_ray_touches_once() {
        let h = unit().intersect(&Ray::new(Vec3::new(0.0, 1.0, -5.0), Vec3::Z)).unwrap();
        assert!((h.t - 5.0).abs() < 1e-7);
        assert!(unit()
            .intersect(&Ray::new(Vec3::new(0.0, 1.0 + 1e-9, -5.0), Vec3::Z))
            .is_none());
    }

    #[test]
    fn hits_behind_origin_are_rejected() {
        assert!(unit().intersect(&Ray::new(Vec3::new(0.0, 0.0, 5.0), Vec3::Z)).is_none());
        // t_max before the sphere.
        assert!(unit()
            .intersect(&Ray::segment(Vec3::new(0.0, 0.0, -5.0), Vec3::Z, 3.9))
            .is_none());
    }

    #[test]
    fn small_sphere_far_from_origin_keeps_precision() {
        let c = Vec3::new(1e7, -3e6, 2e7);
        let s = Sphere::new(c, 1e-3);
        let o = c + Vec3::new(0.0, 0.0, -1e4);
        let h = s.intersect(&Ray::new(o, Vec3::Z)).unwrap();
        assert!((h.t - (1e4 - 1e-3)).abs() < 1e-8, "{}", h.t);
        // Re-projected onto the sphere up to the rounding of coordinates near 1e7.
        assert!(((h.point - c).length() - 1e-3).abs() <= h.point_error);
    }

    #[test]
    fn uv_poles_and_range() {
        let s = unit();
        let top = s.intersect(&Ray::new(Vec3::new(0.0, 5.0, 0.0), -Vec3::Y)).unwrap();
        assert!((top.uv.y - 1.0).abs() < 1e-12);
        let bottom = s.intersect(&Ray::new(Vec3::new(0.0, -5.0, 0.0), Vec3::Y)).unwrap();
        assert!(bottom.uv.y.abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn hit_lies_on_surface(ox in -10.0..10.0f64, oy in -10.0..10.0f64, oz in -10.0..10.0f64,
                               tx in -0.9..0.9f64, ty in -0.9..0.9f64, tz in -0.9..0.9f64,
                               r in 0.01..5.0f64) {
            let s = Sphere::new(Vec3::new(1.0, 2.0, 3.0), r);
            let o = Vec3::new(ox, oy, oz);
            prop_assume!(Vec3::new(tx, ty, tz).length() < 0.95);
            let target = s.center + Vec3::new(tx, ty, tz) * r;
            let ray = Ray::new(o, (target - o).normalize());
            if let Some(h) = s.intersect(&ray) {
                assert_valid_hit(&h);
                prop_assert!(((h.point - s.center).length() - r).abs() < 1e-9 * (1.0 + r));
                prop_assert!((ray.at(h.t) - h.point).length() < 1e-7);
            } else {
                // A ray aimed at an interior point always crosses the surface.
                prop_assert!(false, "aimed at interior point, missed");
            }
        }

        #[test]
        fn ray_from_inside_always_hits(x in -0.99..0.99f64, y in -0.99..0.99f64, z in -0.99..0.99f64,
                                       dx in -1.0..1.0f64, dy in -1.0..1.0f64, dz in -1.0..1.0f64) {
            let p = Vec3::new(x, y, z);
            let d = Vec3::new(dx, dy, dz);
            prop_assume!(p.length() < 0.99 && d.length() > 1e-3);
            let h = unit().intersect(&Ray::new(p, d.normalize()));
            prop_assert!(h.is_some());
            prop_assert!(h.unwrap().geometric_normal.dot(d) > 0.0);
        }
    }
}
