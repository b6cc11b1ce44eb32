//! The parameter interval over which a ray's line lies inside a closed
//! axis-aligned box (the slab test), shared by the shapes that clip their
//! solve to a box (quadrics, tori).
//!
//! Guarantees: rays parallel to a face are handled through IEEE infinities,
//! and a ray lying in a face's plane counts as inside that slab (its
//! `0 · ∞ = NaN` distances never win a comparison), as in `aabox.rs`. The
//! interval is widened by a few ulps of its ends, so a point the exact slab
//! test puts on the box's boundary is inside the returned interval.

use crate::geometry::{Aabb, Ray};
use crate::math::Vec3;

/// `(t_enter, t_exit)` of the ray's whole line with the closed box, or
/// `None` when the line misses it or the direction is zero. The ray's own
/// `(t_min, t_max)` is not applied.
#[inline(always)]
pub(crate) fn box_interval(bounds: &Aabb, ray: &Ray) -> Option<(f64, f64)> {
    // Often a ray just mapped into object space: see `Ray::read_fields`.
    let ray = &ray.read_fields();
    if ray.dir == Vec3::ZERO {
        return None;
    }
    let inv = ray.dir.recip();
    let (mut t_enter, mut t_exit) = (f64::NEG_INFINITY, f64::INFINITY);
    for a in 0..3 {
        let to_min = (bounds.min[a] - ray.origin[a]) * inv[a];
        let to_max = (bounds.max[a] - ray.origin[a]) * inv[a];
        let (near, far) = if inv[a] < 0.0 {
            (to_max, to_min)
        } else {
            (to_min, to_max)
        };
        // Plain comparisons: a NaN distance never wins (and the ends
        // never become NaN, so no NaN-aware `max`/`min` is needed).
        if near > t_enter {
            t_enter = near;
        }
        if far < t_exit {
            t_exit = far;
        }
    }
    // Each distance is one subtraction and one multiplication off (pbrt-v4
    // widens by 2γ₃): 4ε of each end covers it.
    let slack = 4.0 * f64::EPSILON;
    let (t_enter, t_exit) = (t_enter - slack * t_enter.abs(), t_exit + slack * t_exit.abs());
    (t_enter <= t_exit).then_some((t_enter, t_exit))
}

/// The part of the ray's interval `(t_min, t_max)` inside the box, as the
/// closed interval `[lo, hi]` (roots at `lo == t_min` or `hi == t_max` are
/// then rejected by [`Ray::accepts`]), or `None` when it is empty.
#[inline(always)]
pub(crate) fn clipped_interval(bounds: &Aabb, ray: &Ray) -> Option<(f64, f64)> {
    let (t_enter, t_exit) = box_interval(bounds, ray)?;
    // Neither end is NaN (see above); a NaN `t_min`/`t_max` empties it.
    let lo = if t_enter > ray.t_min { t_enter } else { ray.t_min };
    let hi = if t_exit < ray.t_max { t_exit } else { ray.t_max };
    (lo <= hi).then_some((lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> Aabb {
        Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0))
    }

    #[test]
    fn enters_and_leaves_with_any_direction_length() {
        let ray = Ray::new(Vec3::new(-5.0, 0.2, 0.3), Vec3::new(2.0, 0.0, 0.0));
        let (t0, t1) = box_interval(&unit(), &ray).unwrap();
        assert!((t0 - 2.0).abs() < 1e-14 && (t1 - 3.0).abs() < 1e-14);
        assert_eq!(clipped_interval(&unit(), &Ray::segment(ray.origin, ray.dir, 1.9)), None);
    }

    #[test]
    fn parallel_rays_inside_on_and_outside_a_slab() {
        let inside = Ray::new(Vec3::new(0.5, 0.5, -3.0), Vec3::Z);
        assert!(box_interval(&unit(), &inside).is_some());
        let on_face = Ray::new(Vec3::new(1.0, 0.5, -3.0), Vec3::Z);
        assert!(box_interval(&unit(), &on_face).is_some());
        let outside = Ray::new(Vec3::new(1.0 + 1e-12, 0.5, -3.0), Vec3::Z);
        assert!(box_interval(&unit(), &outside).is_none());
        assert!(box_interval(&unit(), &Ray::new(Vec3::ZERO, Vec3::ZERO)).is_none());
    }
}
