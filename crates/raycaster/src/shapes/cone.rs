//! Truncated circular cone: radius `base_radius` at `base`, changing linearly
//! along the axis to `apex_radius` at `apex` (either end may be the wider,
//! and either radius may be 0 for a pointed cone), as an open surface or a
//! closed solid with disc caps.
//!
//! Guarantees: the ray is taken into the cone's frame relative to `base`
//! (axial coordinate `z` along the unit axis, radial coordinates in a
//! precomputed orthonormal basis), so a cone far from the world origin keeps
//! its precision, and the local origin is moved along the ray to its point
//! nearest `base`, so a small cone seen from far away keeps it too. With
//! slope `k = (apex_radius − base_radius) / length`, the
//! side is `ρ² = (base_radius + k·z)²`; its roots come from the
//! cancellation-free quadratic ([`solve_quadratic`]) with `a` and `c`
//! written as products of sums and differences, and a root counts only when
//! its `z` lies in `[0, length]` (which also discards the mirrored nappe
//! beyond the tip). A ray parallel to a generating line (`a == 0`) has the
//! one root of the linear equation. Caps of radius 0 are skipped. An open
//! cone shows its inside through the open ends; a ray starting inside hits
//! the far side. A tangent ray hits at its double root.
//!
//! The normal is the outward unit normal, `(radial − k·axis) / √(1 + k²)` on
//! the side (at the very tip, where the radial direction is undefined, the
//! basis's first vector stands in), `±axis` on the caps; it is never flipped
//! toward the ray. The hit point is re-projected onto the surface (the
//! side's radial part rescaled to the exact radius at its height, a cap's
//! point snapped onto its plane), so its error bound,
//! `ERROR_SCALE · (max_abs(base) + max_abs(point − base) + max radius)`, does
//! not grow with `t`.
//!
//! (u, v): as for [`Cylinder`](super::Cylinder): on the side `u` is the angle
//! around the axis over 2π in [0, 1) and `v` runs from 0 at `base` to 1 at
//! `apex`; on a cap (u, v) are the planar coordinates in the same basis
//! mapped from [−r, r] to [0, 1].

use super::cylinder::{angle_fraction, cap_uv, disc_bounds, LocalRay, Part};
use super::Shape;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::{max_abs, orthonormal_basis, roots::solve_quadratic, Vec2, Vec3, ERROR_SCALE};

/// A truncated cone from `base` (radius `base_radius`) to `apex` (radius
/// `apex_radius`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cone {
    /// Centre of the base end; the origin of the axial coordinate.
    pub base: Vec3,
    /// Radius at `base`, ≥ 0.
    pub base_radius: f64,
    /// Centre of the other end.
    pub apex: Vec3,
    /// Radius at `apex`, ≥ 0 (0 for a pointed cone).
    pub apex_radius: f64,
    /// Whether the ends with non-zero radius are closed by discs.
    pub capped: bool,
    /// Unit vector from `base` to `apex`.
    axis: Vec3,
    /// `|apex − base|`.
    length: f64,
    /// First vector of an orthonormal basis across `axis`; `u = 0` here.
    e1: Vec3,
    /// Second basis vector, a quarter turn on (`u = 0.25`).
    e2: Vec3,
    /// Change of radius per unit of axial distance.
    slope: f64,
}

impl Cone {
    /// A cone with end centres `base` and `apex` (distinct) and end radii
    /// `base_radius`, `apex_radius` (both ≥ 0, not both 0); `capped` closes
    /// the ends whose radius is positive.
    pub fn new(base: Vec3, base_radius: f64, apex: Vec3, apex_radius: f64, capped: bool) -> Self {
        debug_assert!(base_radius >= 0.0 && apex_radius >= 0.0);
        debug_assert!(base_radius > 0.0 || apex_radius > 0.0);
        let delta = apex - base;
        let length = delta.length();
        debug_assert!(length > 0.0);
        let axis = delta / length;
        let (e1, e2) = orthonormal_basis(axis);
        let slope = (apex_radius - base_radius) / length;
        Self {
            base,
            base_radius,
            apex,
            apex_radius,
            capped,
            axis,
            length,
            e1,
            e2,
            slope,
        }
    }

    /// Radius at axial coordinate `z` in [0, length]; exact at both ends.
    #[inline]
    fn radius_at(&self, z: f64) -> f64 {
        let f = z / self.length;
        (1.0 - f) * self.base_radius + f * self.apex_radius
    }

    /// The ray in this cone's frame.
    #[inline]
    fn local(&self, ray: &Ray) -> LocalRay {
        LocalRay::new(ray, self.base, self.axis, self.e1, self.e2)
    }

    /// The closest accepted hit as (ray parameter, local parameter, part).
    #[inline]
    fn closest(&self, ray: &Ray, l: &LocalRay) -> Option<(f64, f64, Part)> {
        let side = |s: f64| {
            l.side_candidate(ray, s, self.length, f64::INFINITY)
                .map(|(t, s)| (t, s, Part::Side))
        };
        let mut best = None;
        // Side: |o + s·d|² = (w0 + s·wd)², with w0 the (signed) cone radius
        // at the origin's height and wd its rate of change along the ray.
        let w0 = self.base_radius + self.slope * l.oz;
        let wd = self.slope * l.dz;
        let dl = l.d.length();
        let rho = l.o.length();
        // a = |d|² − wd² and c = ρ² − w0² as products: no cancellation for
        // rays nearly parallel to the slant or origins near the surface.
        let a = (dl - wd.abs()) * (dl + wd.abs());
        let b = 2.0 * (l.o.dot(l.d) - w0 * wd);
        let c = (rho - w0) * (rho + w0);
        if a == 0.0 {
            // Parallel to a generating line: the other root is at infinity.
            if b != 0.0 {
                best = side(-c / b);
            }
        } else if let Some((s0, s1)) = solve_quadratic(a, b, c) {
            best = side(s0).or_else(|| side(s1));
        }
        if self.capped {
            for (z, r, part) in [
                (0.0, self.base_radius, Part::BaseCap),
                (self.length, self.apex_radius, Part::ApexCap),
            ] {
                let bound = best.map_or(f64::INFINITY, |(t, _, _)| t);
                // Caps of radius 0 are never hit.
                if let Some((t, s)) = l.cap_candidate(ray, z, r, bound) {
                    best = Some((t, s, part));
                }
            }
        }
        best
    }
}

impl Shape for Cone {
    fn is_closed(&self) -> bool {
        self.capped
    }

    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let l = self.local(ray);
        let (t, s, part) = self.closest(ray, &l)?;
        let p = l.radial_at(s);
        let (z, radial, normal, uv) = match part {
            Part::Side => {
                let z = l.axial_at(s).clamp(0.0, self.length);
                let rz = self.radius_at(z);
                let rho = p.length();
                // ρ = 0 only at a pointed tip, where any radial will do.
                let unit = if rho > 0.0 { p / rho } else { Vec2::X };
                let outward = self.e1 * unit.x + self.e2 * unit.y;
                let n = (outward - self.axis * self.slope).normalize();
                let uv = Vec2::new(angle_fraction(unit), z / self.length);
                (z, unit * rz, n, uv)
            }
            Part::BaseCap => (0.0, p, -self.axis, cap_uv(p, self.base_radius)),
            Part::ApexCap => (self.length, p, self.axis, cap_uv(p, self.apex_radius)),
        };
        // Re-project: exact axial coordinate on caps, exact radius on the side.
        let rel = self.axis * z + self.e1 * radial.x + self.e2 * radial.y;
        let point = self.base + rel;
        let r_max = self.base_radius.max(self.apex_radius);
        let error = ERROR_SCALE * (max_abs(self.base) + max_abs(rel) + r_max);
        Some(Hit::new(t, point, error, normal, uv))
    }

    #[inline]
    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.closest(ray, &self.local(ray)).map(|c| c.0)
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        self.closest(ray, &self.local(ray)).is_some()
    }

    fn bounds(&self) -> Aabb {
        disc_bounds(self.base, self.axis, self.base_radius).union(disc_bounds(self.apex, self.axis, self.apex_radius))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::test_util::*;
    use proptest::prelude::*;
    use std::f64::consts::TAU;

    /// Radius 1 at the origin narrowing to a point at (0, 1, 0): 45° slant.
    fn pointed(capped: bool) -> Cone {
        Cone::new(Vec3::ZERO, 1.0, Vec3::Y, 0.0, capped)
    }

    /// Axial coordinate, distance from the axis and radius at that height
    /// of `p`, from the public fields.
    fn measure(c: &Cone, p: Vec3) -> (f64, f64, f64) {
        let axis = (c.apex - c.base).normalize();
        let len = (c.apex - c.base).length();
        let rel = p - c.base;
        let z = rel.dot(axis);
        let f = z / len;
        (
            z,
            (rel - z * axis).length(),
            (1.0 - f) * c.base_radius + f * c.apex_radius,
        )
    }

    #[test]
    fn pointed_cone_head_on_hit() {
        for capped in [false, true] {
            let c = pointed(capped);
            let h = c.intersect(&Ray::new(Vec3::new(0.0, 0.5, -5.0), Vec3::Z)).unwrap();
            assert!((h.t - 4.5).abs() < 1e-15);
            assert!(close(h.point, Vec3::new(0.0, 0.5, -0.5), 1e-15));
            assert!(close(h.geometric_normal, Vec3::new(0.0, 1.0, -1.0).normalize(), 1e-15));
            assert!((h.uv.y - 0.5).abs() < 1e-15);
            assert_valid_hit(&h);
        }
    }

    #[test]
    fn base_smaller_than_apex() {
        let c = Cone::new(Vec3::ZERO, 0.5, Vec3::Y, 1.0, false);
        let h = c.intersect(&Ray::new(Vec3::new(0.0, 0.5, -5.0), Vec3::Z)).unwrap();
        assert!((h.t - 4.25).abs() < 1e-15);
        assert!(close(h.point, Vec3::new(0.0, 0.5, -0.75), 1e-15));
        // Outward and downward: the surface widens upward.
        let n = Vec3::new(0.0, -0.5, -1.0).normalize();
        assert!(close(h.geometric_normal, n, 1e-15));
    }

    #[test]
    fn misses() {
        for capped in [false, true] {
            let c = pointed(capped);
            // Beside the base, above the tip, and beside the slant.
            assert!(c.intersect(&Ray::new(Vec3::new(1.1, 0.01, -5.0), Vec3::Z)).is_none());
            assert!(c.intersect(&Ray::new(Vec3::new(0.0, 1.01, -5.0), Vec3::Z)).is_none());
            assert!(c.intersect(&Ray::new(Vec3::new(0.0, 0.5, -5.0), Vec3::X)).is_none());
            assert!(c.intersect(&Ray::new(Vec3::new(0.51, 0.5, -5.0), Vec3::Z)).is_none());
        }
    }

    #[test]
    fn ray_from_inside_hits_far_side_with_outward_normal() {
        let h = pointed(false)
            .intersect(&Ray::new(Vec3::new(0.0, 0.5, 0.0), Vec3::X))
            .unwrap();
        assert!((h.t - 0.5).abs() < 1e-15);
        assert!(close(h.geometric_normal, Vec3::new(1.0, 1.0, 0.0).normalize(), 1e-15));
    }

    #[test]
    fn caps_and_the_skipped_tip_cap() {
        // From below, off-axis, into the base: the cap only when capped.
        let o = Vec3::new(0.2, -1.0, 0.1);
        let h = pointed(true).intersect(&Ray::new(o, Vec3::Y)).unwrap();
        assert_eq!(h.t, 1.0);
        assert!(close(h.geometric_normal, -Vec3::Y, 1e-15));
        assert!(h.uv.cmpge(Vec2::ZERO).all() && h.uv.cmple(Vec2::ONE).all());
        // Uncapped it shows the inside of the slant.
        let h = pointed(false).intersect(&Ray::new(o, Vec3::Y)).unwrap();
        let y = 1.0 - 0.05f64.sqrt();
        assert!((h.t - (1.0 + y)).abs() < 1e-12);
        // From above the pointed end there is no cap to hit: the slant,
        // capped or not.
        for capped in [false, true] {
            let h = pointed(capped)
                .intersect(&Ray::new(Vec3::new(0.2, 5.0, 0.1), -Vec3::Y))
                .unwrap();
            assert!((h.t - (5.0 - y)).abs() < 1e-12);
            assert!(h.geometric_normal.y > 0.0);
        }
        // A truncated cone's narrow end has a cap.
        let c = Cone::new(Vec3::ZERO, 1.0, Vec3::Y, 0.5, true);
        let h = c.intersect(&Ray::new(Vec3::new(0.2, 5.0, 0.1), -Vec3::Y)).unwrap();
        assert_eq!(h.t, 4.0);
        assert!(close(h.geometric_normal, Vec3::Y, 1e-15));
    }

    #[test]
    fn ray_along_axis_through_the_tip() {
        let h = pointed(false)
            .intersect(&Ray::new(Vec3::new(0.0, 5.0, 0.0), -Vec3::Y))
            .unwrap();
        assert!((h.t - 4.0).abs() < 1e-7);
        assert!(close(h.point, Vec3::Y, 1e-7));
        assert_valid_hit(&h);
        // Along the axis, a truncated open cone is missed entirely.
        let c = Cone::new(Vec3::ZERO, 1.0, Vec3::Y, 0.5, false);
        assert!(c.intersect(&Ray::new(Vec3::new(0.1, 5.0, 0.0), -Vec3::Y)).is_none());
    }

    #[test]
    fn ray_parallel_to_slant_has_one_root() {
        // Direction parallel to the generating line x = 1 − y: a == 0.
        let d = Vec3::new(1.0, -1.0, 0.0).normalize();
        let ray = Ray::new(Vec3::new(-1.0, 1.5, 0.0), d);
        let h = pointed(false).intersect(&ray).unwrap();
        assert!((h.t - 0.75 * 2f64.sqrt()).abs() < 1e-12, "{}", h.t);
        assert!(close(h.point, Vec3::new(-0.25, 0.75, 0.0), 1e-12));
        assert!(close(h.geometric_normal, Vec3::new(-1.0, 1.0, 0.0).normalize(), 1e-12));
        // Capped, it leaves through the base disc, behind the slant hit.
        assert_eq!(pointed(true).intersect(&ray).unwrap().t, h.t);
    }

    #[test]
    fn tangent_ray_touches_once() {
        // At height 0.5 the pointed cone's section is the circle of radius
        // 0.5; the line x = 0.5 in that plane touches it at z = 0.
        let c = pointed(false);
        let h = c.intersect(&Ray::new(Vec3::new(0.5, 0.5, -5.0), Vec3::Z)).unwrap();
        assert!((h.t - 5.0).abs() < 1e-6, "{}", h.t);
        assert!(c
            .intersect(&Ray::new(Vec3::new(0.5 + 1e-9, 0.5, -5.0), Vec3::Z))
            .is_none());
    }

    #[test]
    fn hits_behind_origin_and_past_t_max_are_rejected() {
        let c = pointed(true);
        assert!(c.intersect(&Ray::new(Vec3::new(0.0, 0.5, 5.0), Vec3::Z)).is_none());
        let o = Vec3::new(0.0, 0.5, -5.0);
        assert!(c.intersect(&Ray::segment(o, Vec3::Z, 4.4)).is_none());
        assert!(!c.occluded(&Ray::segment(o, Vec3::Z, 4.4)));
        assert!(c.occluded(&Ray::segment(o, Vec3::Z, 4.6)));
    }

    #[test]
    fn far_from_origin_keeps_precision() {
        let base = Vec3::new(-1e6, 1e6, 1e6);
        let axis = Vec3::new(2.0, 1.0, 2.0) / 3.0;
        let c = Cone::new(base, 2.0, base + 4.0 * axis, 1.0, true);
        let across = Vec3::new(1.0, -2.0, 0.0) / 5f64.sqrt(); // ⟂ axis, unit
        let mid = base + 2.0 * axis; // radius 1.5 here
        let h = c.intersect(&Ray::new(mid - 10.0 * across, across)).unwrap();
        assert!((h.t - 8.5).abs() < 1e-9, "{}", h.t);
        let (z, rho, rz) = measure(&c, h.point);
        assert!((z - 2.0).abs() < 1e-9);
        assert!((rho - rz).abs() <= 4.0 * h.point_error, "{rho} {rz}");
    }

    #[test]
    fn tiny_cone() {
        let base = Vec3::new(0.3, 0.2, 0.1);
        let c = Cone::new(base, 1e-4, base + Vec3::new(0.0, 0.0, 2e-4), 0.0, true);
        // At half height the radius is 5e-5.
        let o = base + Vec3::new(-1.0, 0.0, 1e-4);
        let h = c.intersect(&Ray::new(o, Vec3::X)).unwrap();
        assert!((h.t - (1.0 - 5e-5)).abs() < 1e-12, "{}", h.t);
        let (_, rho, rz) = measure(&c, h.point);
        assert!((rho - rz).abs() < 1e-15);
        let o = base + Vec3::new(-1.0, 6e-5, 1e-4);
        assert!(c.intersect(&Ray::new(o, Vec3::X)).is_none());
    }

    #[test]
    fn bounds_are_tight() {
        let b = pointed(false).bounds();
        assert!(close(b.min, Vec3::new(-1.0, 0.0, -1.0), 1e-15));
        assert!(close(b.max, Vec3::new(1.0, 1.0, 1.0), 1e-15));
        let b = Cone::new(Vec3::ZERO, 0.5, Vec3::new(0.0, 0.0, 3.0), 2.0, false).bounds();
        assert!(close(b.min, Vec3::new(-2.0, -2.0, 0.0), 1e-15));
        assert!(close(b.max, Vec3::new(2.0, 2.0, 3.0), 1e-15));
    }

    /// A cone with awkward orientation and the given end radii.
    fn oblique(r0: f64, r1: f64, capped: bool) -> Cone {
        Cone::new(Vec3::new(1.0, -2.0, 0.5), r0, Vec3::new(-1.0, 2.0, 3.0), r1, capped)
    }

    /// A point strictly inside `c` from fractions of its height, angle and
    /// local radius.
    fn interior(c: &Cone, ta: f64, ang: f64, tr: f64) -> Vec3 {
        let axis = (c.apex - c.base).normalize();
        let len = (c.apex - c.base).length();
        let (e1, e2) = orthonormal_basis(axis);
        let rz = (1.0 - ta) * c.base_radius + ta * c.apex_radius;
        c.base + ta * len * axis + tr * rz * (ang.cos() * e1 + ang.sin() * e2)
    }

    proptest! {
        #[test]
        fn hit_lies_on_surface(ox in -10.0..10.0f64, oy in -10.0..10.0f64, oz in -10.0..10.0f64,
                               ta in 0.01..0.99f64, ang in 0.0..TAU, tr in 0.0..0.99f64,
                               r0 in 0.0..3.0f64, r1 in 0.0..3.0f64, capped in any::<bool>()) {
            prop_assume!(r0.max(r1) > 0.01);
            let c = oblique(r0, r1, capped);
            let len = (c.apex - c.base).length();
            let target = interior(&c, ta, ang, tr);
            let o = Vec3::new(ox, oy, oz);
            prop_assume!((target - o).length() > 1e-3);
            let ray = Ray::new(o, (target - o).normalize());
            let hit = c.intersect(&ray);
            prop_assert_eq!(hit.is_some(), c.occluded(&ray));
            // Aimed at an interior point, a closed solid is always hit.
            prop_assert!(hit.is_some() || !capped);
            if let Some(h) = hit {
                assert_valid_hit(&h);
                let tol = 1e-9 * (1.0 + r0.max(r1));
                let (z, rho, rz) = measure(&c, h.point);
                prop_assert!(z > -tol && z < len + tol, "{z}");
                let on_side = (rho - rz).abs() < tol;
                let on_cap = capped && rho < rz + tol && (z.abs() < tol || (z - len).abs() < tol);
                prop_assert!(on_side || on_cap, "z {z}, rho {rho}, r(z) {rz}");
                prop_assert!((ray.at(h.t) - h.point).length() < 1e-7);
            }
        }

        #[test]
        fn ray_from_inside_capped_always_hits(ta in 0.001..0.999f64, ang in 0.0..TAU, tr in 0.0..0.999f64,
                                              dx in -1.0..1.0f64, dy in -1.0..1.0f64, dz in -1.0..1.0f64,
                                              r0 in 0.0..3.0f64, r1 in 0.0..3.0f64, scale in 0.1..10.0f64) {
            prop_assume!(r0.max(r1) > 0.01);
            let c = oblique(r0, r1, true);
            let p = interior(&c, ta, ang, tr);
            let d = Vec3::new(dx, dy, dz);
            prop_assume!(d.length() > 1e-3);
            // Non-unit direction, as instancing produces.
            let ray = Ray::new(p, d.normalize() * scale);
            let h = c.intersect(&ray);
            prop_assert!(h.is_some());
            prop_assert!(c.occluded(&ray));
            let h = h.unwrap();
            assert_valid_hit(&h);
            prop_assert!(h.geometric_normal.dot(d) > 0.0);
        }

        #[test]
        fn occluded_matches_intersect(ox in -4.0..4.0f64, oy in -4.0..4.0f64, oz in -4.0..4.0f64,
                                      dx in -1.0..1.0f64, dy in -1.0..1.0f64, dz in -1.0..1.0f64,
                                      r0 in 0.0..2.0f64, r1 in 0.0..2.0f64,
                                      t_max in 0.1..20.0f64, capped in any::<bool>()) {
            prop_assume!(r0.max(r1) > 0.01);
            let c = Cone::new(Vec3::new(0.0, -1.0, 0.0), r0, Vec3::new(0.5, 1.0, 0.0), r1, capped);
            let ray = Ray::segment(Vec3::new(ox, oy, oz), Vec3::new(dx, dy, dz), t_max);
            let h = c.intersect(&ray);
            prop_assert_eq!(h.is_some(), c.occluded(&ray));
            if let Some(h) = h {
                prop_assert!(ray.accepts(h.t));
                assert_valid_hit(&h);
            }
        }
    }
}
