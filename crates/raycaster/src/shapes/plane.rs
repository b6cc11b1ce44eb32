//! Infinite plane: `normal · p = offset`.
//!
//! Guarantees: a ray parallel to the plane (`normal · dir == 0`) misses, even
//! when it lies in the plane; the hit point is projected back onto the plane,
//! so its error bound is a few ulps of `|p|`.
//!
//! (u, v): coordinates of the hit in an orthonormal basis of the plane whose
//! origin is the `point` given in the scene, in scene units.

use super::Shape;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::{max_abs, orthonormal_basis, Vec2, Vec3, ERROR_SCALE};

/// An infinite plane through `point` with unit `normal`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// A point on the plane, the origin of its (u, v).
    pub point: Vec3,
    /// Unit normal.
    pub normal: Vec3,
    tangent: Vec3,
    bitangent: Vec3,
}

impl Plane {
    /// A plane through `point` with normal `normal` (any non-zero length).
    pub fn new(point: Vec3, normal: Vec3) -> Self {
        let normal = normal.normalize();
        let (tangent, bitangent) = orthonormal_basis(normal);
        Self {
            point,
            normal,
            tangent,
            bitangent,
        }
    }

    /// The ray's `t` at the plane, if in its interval. A plane behind the
    /// origin is rejected without the division (the quotient's sign is the
    /// signs' product, exactly): most shadow and mirror rays leave a floor
    /// behind them.
    #[inline]
    fn hit_t(&self, ray: &Ray) -> Option<f64> {
        let denom = self.normal.dot(ray.dir);
        let num = self.normal.dot(self.point - ray.origin);
        let behind = (num < 0.0 && denom > 0.0) || (num > 0.0 && denom < 0.0);
        if denom == 0.0 || (behind && ray.t_min >= 0.0) {
            return None;
        }
        let t = num / denom;
        ray.accepts(t).then_some(t)
    }
}

impl Shape for Plane {
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let t = self.hit_t(ray)?;
        let rel = ray.at(t) - self.point;
        // Re-project onto the plane: removes the error of t along the normal.
        let rel = rel - self.normal * self.normal.dot(rel);
        let point = self.point + rel;
        let error = ERROR_SCALE * (max_abs(self.point) + max_abs(rel));
        let uv = Vec2::new(rel.dot(self.tangent), rel.dot(self.bitangent));
        Some(Hit::new(t, point, error, self.normal, uv))
    }

    #[inline]
    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.hit_t(ray)
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        self.hit_t(ray).is_some()
    }

    /// A flat surface is crossed at most once.
    fn crossings(&self, ray: &Ray) -> u32 {
        u32::from(self.occluded(ray))
    }

    fn bounds(&self) -> Aabb {
        Aabb::new(Vec3::splat(f64::NEG_INFINITY), Vec3::splat(f64::INFINITY))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::test_util::*;

    #[test]
    fn hit_from_above_and_below() {
        let p = Plane::new(Vec3::ZERO, Vec3::Y);
        let h = p.intersect(&Ray::new(Vec3::new(1.0, 2.0, 3.0), -Vec3::Y)).unwrap();
        assert_eq!(h.t, 2.0);
        assert!(close(h.point, Vec3::new(1.0, 0.0, 3.0), 1e-15));
        assert_valid_hit(&h);
        let h = p.intersect(&Ray::new(Vec3::new(0.0, -2.0, 0.0), Vec3::Y)).unwrap();
        assert_eq!(h.t, 2.0);
        // The normal keeps the plane's orientation; the integrator flips it.
        assert_eq!(h.geometric_normal, Vec3::Y);
    }

    #[test]
    fn parallel_rays_miss_even_in_the_plane() {
        let p = Plane::new(Vec3::ZERO, Vec3::Y);
        assert!(p.intersect(&Ray::new(Vec3::new(0.0, 1.0, 0.0), Vec3::X)).is_none());
        assert!(p.intersect(&Ray::new(Vec3::ZERO, Vec3::X)).is_none());
    }

    #[test]
    fn behind_origin_rejected() {
        let p = Plane::new(Vec3::ZERO, Vec3::Y);
        assert!(p.intersect(&Ray::new(Vec3::new(0.0, 1.0, 0.0), Vec3::Y)).is_none());
        assert!(!p.occluded(&Ray::new(Vec3::new(0.0, -1.0, 0.0), -Vec3::Y)));
        // Behind the origin but inside an interval that starts before it.
        let mut back = Ray::new(Vec3::new(0.0, 1.0, 0.0), Vec3::Y);
        back.t_min = -2.0;
        assert_eq!(p.intersect_t(&back), Some(-1.0));
    }

    #[test]
    fn far_plane_point_lies_on_plane() {
        let p = Plane::new(Vec3::new(1e6, 1e6, 1e6), Vec3::new(1.0, 1.0, 1.0));
        let r = Ray::new(Vec3::new(0.0, 0.0, 0.0), Vec3::new(0.3, 0.5, 0.81).normalize());
        let h = p.intersect(&r).unwrap();
        assert!(p.normal.dot(h.point - p.point).abs() <= h.point_error);
    }

    #[test]
    fn uv_is_in_scene_units() {
        let p = Plane::new(Vec3::ZERO, Vec3::Y);
        let h = p.intersect(&Ray::new(Vec3::new(3.0, 1.0, 4.0), -Vec3::Y)).unwrap();
        assert!((h.uv.length() - 5.0).abs() < 1e-12);
    }
}
