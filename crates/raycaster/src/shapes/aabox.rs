//! Axis-aligned box (before any transform).
//!
//! Guarantees: the slab test handles rays parallel to a face (IEEE
//! infinities); a ray starting inside hits the exit face with the outward
//! normal; the hit coordinate on the face's axis is snapped to the slab
//! exactly, so the point error is a few ulps of `|p|`.
//!
//! The box is closed: a ray lying exactly in a face's plane (parallel to
//! it) counts as inside that face's slab, so it hits the box, on the
//! boundary, whenever it meets the other two slabs — for the min and the
//! max face alike, and for either sign of the zero direction component.
//! (Its distance to the plane is `0 · ∞ = NaN`; the near and far planes
//! are picked by the direction's sign and every comparison lets a NaN
//! lose, so that axis simply does not restrict the interval. Choosing
//! them with `min`/`max` of the two distances instead made the outcome
//! depend on which of the two was the NaN.) A flat box (zero thickness
//! on an axis) is a rectangle, hit through its face or, in its plane,
//! on its edges.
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
    /// Largest corner (each component ≥ the one of `min`; equal for a
    /// flat box).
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
        let (mut t_near, mut near_axis) = (f64::NEG_INFINITY, 0);
        let (mut t_far, mut far_axis) = (f64::INFINITY, 0);
        for a in 0..3 {
            // Near and far planes by the sign of 1/d (−0 gives −∞), not by
            // comparing the two distances, which may be NaN.
            let (lo, hi) = if inv[a] < 0.0 {
                (self.max[a], self.min[a])
            } else {
                (self.min[a], self.max[a])
            };
            let near = (lo - ray.origin[a]) * inv[a];
            let far = (hi - ray.origin[a]) * inv[a];
            // A parallel ray gives ±∞ here, or NaN in the slab's plane;
            // comparisons with NaN are false, so a NaN never wins.
            if near > t_near {
                t_near = near;
                near_axis = a;
            }
            if far < t_far {
                t_far = far;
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
        // A flat box's edge faces have no extent across: u or v is 0 there.
        let across = |k: usize| {
            if ext[k] > 0.0 {
                (point[k] - self.min[k]) / ext[k]
            } else {
                0.0
            }
        };
        let uv = Vec2::new(across(a), across(b));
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
        // In the plane of a face: inside that (closed) slab, so it meets the
        // z = -1 face on its edge x = 1, with a finite point.
        let h = unit()
            .intersect(&Ray::new(Vec3::new(1.0, 0.5, -3.0), Vec3::Z))
            .expect("a ray in a face plane hits the closed box");
        assert_eq!(h.t, 2.0);
        assert_eq!(h.point, Vec3::new(1.0, 0.5, -1.0));
        assert_eq!(h.geometric_normal, -Vec3::Z);
        assert_valid_hit(&h);
    }

    /// A ray lying in a face's plane, parallel to the face and over it, is
    /// inside that slab (the box is closed): it hits, from outside and from
    /// over the face, alike for the min and the max face of every axis and
    /// for either sign of the zero direction component.
    #[test]
    fn rays_in_a_face_plane_hit_alike_for_min_and_max_faces() {
        let b = unit();
        for face in 0..3 {
            for side in [-1.0, 1.0] {
                for along in (0..3).filter(|&a| a != face) {
                    let other = 3 - face - along;
                    for zero in [0.0, -0.0] {
                        for sense in [-1.0, 1.0] {
                            // Start 3 before the box (hits at t = 2, entering) or
                            // over the face's middle (hits at t = 1, leaving).
                            for (start, t, entering) in [(-3.0, 2.0, true), (0.0, 1.0, false)] {
                                let mut o = Vec3::ZERO;
                                o[face] = side;
                                o[along] = start * sense;
                                o[other] = 0.25;
                                let mut d = Vec3::ZERO;
                                d[face] = zero;
                                d[along] = sense;
                                let ray = Ray::new(o, d);
                                let what = format!(
                                    "face {face} side {side} along {along} zero {zero:?} sense {sense} from {o}"
                                );
                                let h = b.intersect(&ray).unwrap_or_else(|| panic!("{what}: missed"));
                                assert_eq!(h.t, t, "{what}");
                                assert_eq!(h.point[face], side, "{what}");
                                let mut n = Vec3::ZERO;
                                n[along] = if entering { -sense } else { sense };
                                assert_eq!(h.geometric_normal, n, "{what}");
                                assert_valid_hit(&h);
                                assert!(h.uv.is_finite(), "{what}");
                                assert_eq!(b.intersect_t(&ray), Some(t), "{what}");
                                assert!(b.occluded(&ray), "{what}");
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn flat_box_is_hit_through_its_face_and_in_its_plane() {
        // Zero thickness in z: a square.
        let b = AaBox::new(Vec3::new(-1.0, -1.0, 2.0), Vec3::new(1.0, 1.0, 2.0));
        let h = b.intersect(&Ray::new(Vec3::new(0.5, 0.5, 0.0), Vec3::Z)).unwrap();
        assert_eq!(h.t, 2.0);
        assert_eq!(h.geometric_normal, -Vec3::Z);
        // In its plane: it meets the square's edge, with finite (u, v).
        let h = b.intersect(&Ray::new(Vec3::new(-3.0, 0.5, 2.0), Vec3::X)).unwrap();
        assert_eq!(h.t, 2.0);
        assert_eq!(h.geometric_normal, -Vec3::X);
        assert!(h.uv.is_finite(), "{:?}", h.uv);
        assert_valid_hit(&h);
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
