//! Axis-aligned box (before any transform).
//!
//! Guarantees: the slab test handles rays parallel to a face (IEEE
//! infinities, NaN-safe min/max); a ray starting inside hits the exit face
//! with the outward normal; the hit coordinate on the face's axis is
//! snapped to the slab exactly, so the point error is a few ulps of `|p|`.
//!
//! (u, v): on each face, the two other coordinates (in x, y, z order after
//! the face axis, cyclically) scaled to [0, 1] across the face.

use super::Shape;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::{max_abs, Vec2, Vec3, ERROR_SCALE};

/// A solid axis-aligned box `[min, max]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AaBox {
    /// Smallest corner.
    pub min: Vec3,
    /// Largest corner (each component > the one of `min`).
    pub max: Vec3,
}

impl AaBox {
    /// A box from two opposite corners, in any order.
    pub fn new(a: Vec3, b: Vec3) -> Self {
        Self {
            min: a.min(b),
            max: a.max(b),
        }
    }

    /// Parameter, face axis and whether the ray enters there.
    #[inline]
    fn hit_face(&self, ray: &Ray) -> Option<(f64, usize, bool)> {
        let inv = ray.dir.recip();
        let t0 = (self.min - ray.origin) * inv;
        let t1 = (self.max - ray.origin) * inv;
        let near = t0.min(t1);
        let far = t0.max(t1);
        let (mut t_near, mut near_axis) = (f64::NEG_INFINITY, 0);
        let (mut t_far, mut far_axis) = (f64::INFINITY, 0);
        for a in 0..3 {
            // A parallel ray gives ±inf here, or NaN when it lies in the
            // slab plane; NaN comparisons are false, so it never wins.
            if near[a] > t_near {
                t_near = near[a];
                near_axis = a;
            }
            if far[a] < t_far {
                t_far = far[a];
                far_axis = a;
            }
        }
        if t_near > t_far {
            return None;
        }
        if ray.accepts(t_near) {
            Some((t_near, near_axis, true))
        } else if ray.accepts(t_far) {
            Some((t_far, far_axis, false))
        } else {
            None
        }
    }
}

impl Shape for AaBox {
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let (t, axis, entering) = self.hit_face(ray)?;
        let mut point = ray.at(t).clamp(self.min, self.max);
        let going_up = ray.dir[axis] > 0.0;
        // Entering through the low face when moving up, leaving through the high one.
        let on_max = going_up != entering;
        point[axis] = if on_max { self.max[axis] } else { self.min[axis] };
        let mut normal = Vec3::ZERO;
        normal[axis] = if on_max { 1.0 } else { -1.0 };
        let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
        let ext = self.max - self.min;
        let uv = Vec2::new((point[a] - self.min[a]) / ext[a], (point[b] - self.min[b]) / ext[b]);
        let error = ERROR_SCALE * max_abs(point);
        Some(Hit::new(t, point, error, normal, uv))
    }

    #[inline]
    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.hit_face(ray).map(|f| f.0)
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        self.hit_face(ray).is_some()
    }

    fn bounds(&self) -> Aabb {
        Aabb::new(self.min, self.max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::test_util::*;
    use proptest::prelude::*;

    fn unit() -> AaBox {
        AaBox::new(Vec3::splat(-1.0), Vec3::splat(1.0))
    }

    #[test]
    fn hits_each_face_from_outside() {
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                let mut o = Vec3::ZERO;
                o[axis] = 5.0 * sign;
                let h = unit().intersect(&Ray::new(o, -o.normalize())).unwrap();
                assert_eq!(h.t, 4.0);
                let mut n = Vec3::ZERO;
                n[axis] = sign;
                assert_eq!(h.geometric_normal, n);
                assert_valid_hit(&h);
            }
        }
    }

    #[test]
    fn from_inside_hits_exit_face_outward() {
        let h = unit().intersect(&Ray::new(Vec3::new(0.5, 0.0, 0.0), -Vec3::X)).unwrap();
        assert_eq!(h.t, 1.5);
        assert_eq!(h.geometric_normal, -Vec3::X);
    }

    #[test]
    fn parallel_rays_inside_and_outside_slabs() {
        assert!(unit()
            .intersect(&Ray::new(Vec3::new(0.5, 0.5, -3.0), Vec3::Z))
            .is_some());
        assert!(unit()
            .intersect(&Ray::new(Vec3::new(1.5, 0.5, -3.0), Vec3::Z))
            .is_none());
        // In the plane of a face: lies in the slab boundary; must not produce NaN.
        if let Some(h) = unit().intersect(&Ray::new(Vec3::new(1.0, 0.5, -3.0), Vec3::Z)) {
            assert!(h.point.is_finite());
        }
    }

    #[test]
    fn behind_rejected_and_uv_in_unit_square() {
        assert!(unit().intersect(&Ray::new(Vec3::new(0.0, 0.0, 3.0), Vec3::Z)).is_none());
        let h = unit()
            .intersect(&Ray::new(Vec3::new(0.5, -0.5, 3.0), -Vec3::Z))
            .unwrap();
        assert!((h.uv - Vec2::new(0.75, 0.25)).length() < 1e-12);
    }

    proptest! {
        #[test]
        fn inside_always_hits_and_point_on_surface(x in -0.99..0.99f64, y in -0.99..0.99f64, z in -0.99..0.99f64,
                                                   dx in -1.0..1.0f64, dy in -1.0..1.0f64, dz in -1.0..1.0f64) {
            let d = Vec3::new(dx, dy, dz);
            prop_assume!(d.length() > 1e-3);
            let h = unit().intersect(&Ray::new(Vec3::new(x, y, z), d.normalize()));
            prop_assert!(h.is_some());
            let h = h.unwrap();
            assert_valid_hit(&h);
            prop_assert!((max_abs(h.point) - 1.0).abs() < 1e-12);
            prop_assert!(h.geometric_normal.dot(d) > 0.0);
        }
    }
}
