//! Finite circular cylinder: the points at distance `radius` from the axis
//! segment `base → apex`, either an open tube or a closed solid with two
//! disc caps.
//!
//! Guarantees: the ray is taken into the cylinder's own frame relative to
//! `base` (axial coordinate along the unit axis, radial coordinates in a
//! precomputed orthonormal basis), so a cylinder far from the world origin
//! keeps its precision, and the local origin is moved along the ray to its
//! point nearest `base`, so a small cylinder seen from far away keeps it
//! too (the quadratic's coefficients are of the order of the cylinder's
//! size; see `LocalRay`). The side's roots come from the cancellation-free
//! quadratic ([`solve_quadratic`]) with `c = (ρ − r)(ρ + r)`; a root counts
//! only when its axial coordinate lies in `[0, length]`. A ray parallel to
//! the axis (`a == 0`) can only meet the caps. An open tube (`capped ==
//! false`, as NFF `c` primitives are) shows its inside through the open
//! ends; a ray starting inside either kind hits the far side. A tangent ray
//! hits at its double root.
//!
//! The normal is the outward unit normal (radial on the side, `±axis` on
//! the caps), never flipped toward the ray. The hit point is re-projected
//! onto the surface (the side's radial part rescaled to exactly `radius`,
//! a cap's point snapped onto its plane), so its error bound,
//! `ERROR_SCALE · (max_abs(base) + max_abs(point − base) + radius)`, does not
//! grow with `t`.
//!
//! (u, v): on the side, `u` is the angle around the axis over 2π in [0, 1),
//! measured from the first vector of the basis toward the second, and `v`
//! runs from 0 at `base` to 1 at `apex`. On a cap, (u, v) are the hit's
//! planar coordinates in the same basis mapped from [−r, r] to [0, 1], so
//! the cap's centre is (0.5, 0.5).

use super::Shape;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::elementary::atan2;
use crate::math::{max_abs, orthonormal_basis, roots::solve_quadratic, Vec2, Vec3, ERROR_SCALE};
use std::f64::consts::TAU;

/// A finite circular cylinder from `base` to `apex` with radius `radius`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cylinder {
    /// Centre of the base end; the origin of the axial coordinate.
    pub base: Vec3,
    /// Centre of the other end.
    pub apex: Vec3,
    /// Radius, > 0.
    pub radius: f64,
    /// Whether both ends are closed by discs (a solid) or open (a tube).
    pub capped: bool,
    /// Unit vector from `base` to `apex`.
    axis: Vec3,
    /// `|apex − base|`.
    length: f64,
    /// First vector of an orthonormal basis across `axis`; `u = 0` here.
    e1: Vec3,
    /// Second basis vector, a quarter turn on (`u = 0.25`).
    e2: Vec3,
}

/// Which part of a cylinder or cone a hit lies on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Part {
    /// The curved surface.
    Side,
    /// The disc at `base` (normal `−axis`).
    BaseCap,
    /// The disc at `apex` (normal `+axis`).
    ApexCap,
}

/// A ray in an axial frame: origin relative to the base centre, split into
/// the coordinate along the axis and 2-D coordinates in the basis across it.
///
/// The local origin is the point of the ray nearest the base centre, at ray
/// parameter `shift`; local parameters `s` map back as `t = shift + s`.
/// When the ray passes near the shape every local coordinate is then of the
/// order of the shape's size, so a small shape seen from far away loses no
/// digits in the quadratic's discriminant (as in pbrt-v4's sphere).
#[derive(Clone, Copy, Debug)]
pub(super) struct LocalRay {
    /// Ray parameter of the local origin.
    pub shift: f64,
    /// Axial coordinate of the origin.
    pub oz: f64,
    /// Axial component of the direction.
    pub dz: f64,
    /// Radial coordinates of the origin.
    pub o: Vec2,
    /// Radial components of the direction.
    pub d: Vec2,
}

impl LocalRay {
    /// `ray` in the frame with origin `base`, unit `axis` and basis (e1, e2).
    #[inline]
    pub fn new(ray: &Ray, base: Vec3, axis: Vec3, e1: Vec3, e2: Vec3) -> Self {
        // Relative origin first: the subtraction is the only step that sees
        // the (possibly huge) absolute coordinates.
        let rel = ray.origin - base;
        let shift = -rel.dot(ray.dir) / ray.dir.length_squared();
        let shift = if shift.is_finite() { shift } else { 0.0 };
        let o = rel + shift * ray.dir;
        Self {
            shift,
            oz: o.dot(axis),
            dz: ray.dir.dot(axis),
            o: Vec2::new(o.dot(e1), o.dot(e2)),
            d: Vec2::new(ray.dir.dot(e1), ray.dir.dot(e2)),
        }
    }

    /// Radial coordinates of the point at local parameter `s`.
    #[inline]
    pub fn radial_at(&self, s: f64) -> Vec2 {
        self.o + s * self.d
    }

    /// Axial coordinate of the point at local parameter `s`.
    #[inline]
    pub fn axial_at(&self, s: f64) -> f64 {
        self.oz + s * self.dz
    }

    /// The candidate at local parameter `s`, as `(t, s)`, when its ray
    /// parameter is accepted, it is closer than `best`, and its axial
    /// coordinate lies in `[0, length]`.
    #[inline]
    pub fn side_candidate(&self, ray: &Ray, s: f64, length: f64, best: f64) -> Option<(f64, f64)> {
        let t = self.shift + s;
        (t < best && ray.accepts(t) && (0.0..=length).contains(&self.axial_at(s))).then_some((t, s))
    }

    /// Where the ray crosses the plane at axial coordinate `z` within radial
    /// distance `r`, as `(t, s)`, if `t` is accepted and smaller than `best`.
    /// A disc of radius 0 is never hit.
    #[inline]
    pub fn cap_candidate(&self, ray: &Ray, z: f64, r: f64, best: f64) -> Option<(f64, f64)> {
        if self.dz == 0.0 || r <= 0.0 {
            return None;
        }
        let s = (z - self.oz) / self.dz;
        let t = self.shift + s;
        let inside = self.radial_at(s).length_squared() <= r * r;
        (t < best && ray.accepts(t) && inside).then_some((t, s))
    }
}

/// The tight box of a disc with centre `center`, unit normal `axis` and
/// radius `r`: along world axis i it extends `r·√(1 − axisᵢ²)`.
#[inline]
pub(super) fn disc_bounds(center: Vec3, axis: Vec3, r: f64) -> Aabb {
    let e = (Vec3::ONE - axis * axis).max(Vec3::ZERO).map(f64::sqrt) * r;
    Aabb::new(center - e, center + e)
}

/// The angle of the radial vector `p` around the axis over 2π, in [0, 1).
#[inline]
pub(super) fn angle_fraction(p: Vec2) -> f64 {
    let u = atan2(p.y, p.x) / TAU;
    let u = if u < 0.0 { u + 1.0 } else { u };
    // −tiny + 1 rounds to 1; keep the half-open range.
    if u >= 1.0 {
        0.0
    } else {
        u
    }
}

/// (u, v) of a cap point with radial coordinates `p` on a cap of radius `r`.
#[inline]
pub(super) fn cap_uv(p: Vec2, r: f64) -> Vec2 {
    (Vec2::splat(0.5) + p / (2.0 * r)).clamp(Vec2::ZERO, Vec2::ONE)
}

impl Cylinder {
    /// A cylinder with end centres `base` and `apex` (distinct) and positive
    /// `radius`; `capped` closes both ends with discs.
    pub fn new(base: Vec3, apex: Vec3, radius: f64, capped: bool) -> Self {
        debug_assert!(radius > 0.0);
        let delta = apex - base;
        let length = delta.length();
        debug_assert!(length > 0.0);
        let axis = delta / length;
        let (e1, e2) = orthonormal_basis(axis);
        Self {
            base,
            apex,
            radius,
            capped,
            axis,
            length,
            e1,
            e2,
        }
    }

    /// The ray in this cylinder's frame.
    #[inline]
    fn local(&self, ray: &Ray) -> LocalRay {
        LocalRay::new(ray, self.base, self.axis, self.e1, self.e2)
    }

    /// The closest accepted hit as (ray parameter, local parameter, part).
    #[inline]
    fn closest(&self, ray: &Ray, l: &LocalRay) -> Option<(f64, f64, Part)> {
        if self.line_passes_wide(l) {
            return None;
        }
        self.closest_uncull(ray, l)
    }

    /// Whether the ray's line passes so far from the axis that it meets
    /// neither the side nor the caps (which lie within r of the axis): a
    /// rejection before any square root.
    ///
    /// The squared distance `|o|² − b²/4a` cancels when the line passes near
    /// the axis from far along it, and `closest_uncull` decides on
    /// `b² − 4ac` (or a cap point's `|p|² ≤ r²`), which cancels alike. Their
    /// rounding errors are each at most a few u·(|o|² + b²/4a + r²), so the
    /// line is rejected only when it passes farther than r by 8ε times that
    /// (a bound derived from the operations, relative to the quantities
    /// that cancel, not a fixed epsilon): it never rejects what
    /// `closest_uncull` would hit.
    #[inline]
    fn line_passes_wide(&self, l: &LocalRay) -> bool {
        let a = l.d.length_squared();
        if a == 0.0 {
            // Parallel to the axis: the caps decide.
            return false;
        }
        let b = 2.0 * l.o.dot(l.d);
        let (o2, along2, r2) = (l.o.length_squared(), 0.25 * b * b / a, self.radius * self.radius);
        let error = 8.0 * f64::EPSILON * (o2 + along2 + r2);
        o2 - along2 - error > r2
    }

    /// [`Self::closest`] without the early rejection.
    #[inline]
    fn closest_uncull(&self, ray: &Ray, l: &LocalRay) -> Option<(f64, f64, Part)> {
        let r = self.radius;
        let mut best: Option<(f64, f64, Part)> = None;
        // Side: |o + s·d|² = r² in the radial plane. With the axial part
        // dropped, a == 0 exactly when the ray is parallel to the axis, and
        // solve_quadratic then reports no root: only the caps can be hit.
        let a = l.d.length_squared();
        let b = 2.0 * l.o.dot(l.d);
        let rho = l.o.length();
        // (ρ − r)(ρ + r) rather than ρ² − r²: no cancellation near the wall.
        let c = (rho - r) * (rho + r);
        if let Some((s0, s1)) = solve_quadratic(a, b, c) {
            // Smaller root first; the larger one is the inside of the far
            // wall, seen from inside or through an open end.
            best = [s0, s1]
                .into_iter()
                .find_map(|s| l.side_candidate(ray, s, self.length, f64::INFINITY))
                .map(|(t, s)| (t, s, Part::Side));
        }
        if self.capped {
            for (z, part) in [(0.0, Part::BaseCap), (self.length, Part::ApexCap)] {
                let bound = best.map_or(f64::INFINITY, |(t, _, _)| t);
                if let Some((t, s)) = l.cap_candidate(ray, z, r, bound) {
                    best = Some((t, s, part));
                }
            }
        }
        best
    }
}

impl Shape for Cylinder {
    fn is_closed(&self) -> bool {
        self.capped
    }

    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let l = self.local(ray);
        let (t, s, part) = self.closest(ray, &l)?;
        let p = l.radial_at(s);
        let r = self.radius;
        let (z, radial, normal, uv) = match part {
            Part::Side => {
                let z = l.axial_at(s).clamp(0.0, self.length);
                let rho = p.length();
                // ρ = r up to rounding on an accepted root, so ρ > 0.
                let unit = if rho > 0.0 { p / rho } else { Vec2::X };
                let n = (self.e1 * unit.x + self.e2 * unit.y).normalize();
                let uv = Vec2::new(angle_fraction(unit), z / self.length);
                (z, unit * r, n, uv)
            }
            Part::BaseCap => (0.0, p, -self.axis, cap_uv(p, r)),
            Part::ApexCap => (self.length, p, self.axis, cap_uv(p, r)),
        };
        // Re-project: exact axial coordinate on caps, exact radius on the side.
        let rel = self.axis * z + self.e1 * radial.x + self.e2 * radial.y;
        let point = self.base + rel;
        let error = ERROR_SCALE * (max_abs(self.base) + max_abs(rel) + r);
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
        disc_bounds(self.base, self.axis, self.radius).union(disc_bounds(self.apex, self.axis, self.radius))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::test_util::*;
    use proptest::prelude::*;

    /// Radius 1 around the y axis from y = 0 to y = 2.
    fn upright(capped: bool) -> Cylinder {
        Cylinder::new(Vec3::ZERO, Vec3::new(0.0, 2.0, 0.0), 1.0, capped)
    }

    /// Axial coordinate and distance from the axis of `p`, from the public fields.
    fn axial_radial(c: &Cylinder, p: Vec3) -> (f64, f64) {
        let axis = (c.apex - c.base).normalize();
        let rel = p - c.base;
        let z = rel.dot(axis);
        (z, (rel - z * axis).length())
    }

    #[test]
    fn head_on_side_hit() {
        for capped in [false, true] {
            let h = upright(capped)
                .intersect(&Ray::new(Vec3::new(0.0, 1.0, -5.0), Vec3::Z))
                .unwrap();
            assert_eq!(h.t, 4.0);
            assert!(close(h.point, Vec3::new(0.0, 1.0, -1.0), 1e-15));
            assert!(close(h.geometric_normal, -Vec3::Z, 1e-15));
            assert!((h.uv.y - 0.5).abs() < 1e-15);
            assert!((0.0..1.0).contains(&h.uv.x));
            assert_eq!(h.barycentrics, h.uv);
            assert_valid_hit(&h);
        }
    }

    #[test]
    fn misses_beside_above_and_below() {
        for capped in [false, true] {
            let c = upright(capped);
            assert!(c.intersect(&Ray::new(Vec3::new(1.5, 1.0, -5.0), Vec3::Z)).is_none());
            assert!(c.intersect(&Ray::new(Vec3::new(0.0, 2.5, -5.0), Vec3::Z)).is_none());
            assert!(c.intersect(&Ray::new(Vec3::new(0.0, -0.5, -5.0), Vec3::Z)).is_none());
        }
    }

    #[test]
    fn ray_from_inside_hits_far_side_with_outward_normal() {
        for capped in [false, true] {
            let h = upright(capped)
                .intersect(&Ray::new(Vec3::new(0.0, 1.0, 0.0), Vec3::X))
                .unwrap();
            assert_eq!(h.t, 1.0);
            assert!(close(h.point, Vec3::new(1.0, 1.0, 0.0), 1e-15));
            // Outward, not flipped toward the ray.
            assert!(close(h.geometric_normal, Vec3::X, 1e-15));
        }
    }

    #[test]
    fn ray_along_axis_misses_open_tube_but_hits_caps() {
        let o = Vec3::new(0.5, -1.0, 0.0);
        assert!(upright(false).intersect(&Ray::new(o, Vec3::Y)).is_none());
        assert!(!upright(false).occluded(&Ray::new(o, Vec3::Y)));
        let h = upright(true).intersect(&Ray::new(o, Vec3::Y)).unwrap();
        assert_eq!(h.t, 1.0);
        assert!(close(h.point, Vec3::new(0.5, 0.0, 0.0), 1e-15));
        assert!(close(h.geometric_normal, -Vec3::Y, 1e-15));
        assert!(h.uv.cmpge(Vec2::ZERO).all() && h.uv.cmple(Vec2::ONE).all());
        assert_valid_hit(&h);
        // From inside the solid along the axis: the apex cap.
        let h = upright(true)
            .intersect(&Ray::new(Vec3::new(0.0, 1.0, 0.0), Vec3::Y))
            .unwrap();
        assert_eq!(h.t, 1.0);
        assert!(close(h.geometric_normal, Vec3::Y, 1e-15));
        assert!((h.uv - Vec2::splat(0.5)).length() < 1e-15);
    }

    #[test]
    fn ray_through_open_end_hits_inside_of_far_wall() {
        // Enters the infinite cylinder at y = 3 (above the top, so no hit),
        // leaves it at (1, 1, 0) through the wall.
        let d = Vec3::new(1.0, -1.0, 0.0).normalize();
        let ray = Ray::new(Vec3::new(-2.0, 4.0, 0.0), d);
        let h = upright(false).intersect(&ray).unwrap();
        assert!((h.t - 3.0 * 2f64.sqrt()).abs() < 1e-12);
        assert!(close(h.point, Vec3::new(1.0, 1.0, 0.0), 1e-12));
        assert!(close(h.geometric_normal, Vec3::X, 1e-12));
        // Capped, the same ray meets the apex cap first.
        let h = upright(true).intersect(&ray).unwrap();
        assert!((h.t - 2.0 * 2f64.sqrt()).abs() < 1e-12);
        assert!(close(h.point, Vec3::new(0.0, 2.0, 0.0), 1e-12));
        assert!(close(h.geometric_normal, Vec3::Y, 1e-15));
    }

    #[test]
    fn tangent_ray_touches_once() {
        let c = upright(false);
        let h = c.intersect(&Ray::new(Vec3::new(1.0, 1.0, -5.0), Vec3::Z)).unwrap();
        assert!((h.t - 5.0).abs() < 1e-7);
        assert!(close(h.geometric_normal, Vec3::X, 1e-6));
        assert!(c
            .intersect(&Ray::new(Vec3::new(1.0 + 1e-9, 1.0, -5.0), Vec3::Z))
            .is_none());
    }

    #[test]
    fn hits_behind_origin_and_past_t_max_are_rejected() {
        let c = upright(true);
        assert!(c.intersect(&Ray::new(Vec3::new(0.0, 1.0, 5.0), Vec3::Z)).is_none());
        let o = Vec3::new(0.0, 1.0, -5.0);
        assert!(c.intersect(&Ray::segment(o, Vec3::Z, 3.9)).is_none());
        assert!(!c.occluded(&Ray::segment(o, Vec3::Z, 3.9)));
        // t_max between the two walls: the near one only.
        assert_eq!(c.intersect(&Ray::segment(o, Vec3::Z, 5.0)).unwrap().t, 4.0);
        // t_min past the near wall: the far one.
        let ray = Ray {
            t_min: 4.5,
            ..Ray::new(o, Vec3::Z)
        };
        assert_eq!(c.intersect(&ray).unwrap().t, 6.0);
    }

    #[test]
    fn scaled_direction_keeps_parameter_meaning() {
        // Instancing passes non-unit directions: t scales inversely.
        let h = upright(false)
            .intersect(&Ray::new(Vec3::new(0.0, 1.0, -5.0), Vec3::new(0.0, 0.0, 4.0)))
            .unwrap();
        assert_eq!(h.t, 1.0);
        assert!(close(h.point, Vec3::new(0.0, 1.0, -1.0), 1e-15));
    }

    #[test]
    fn far_from_origin_keeps_precision() {
        let base = Vec3::new(1e6, -1e6, 1e6);
        let axis = Vec3::new(1.0, 2.0, -2.0) / 3.0;
        let c = Cylinder::new(base, base + 4.0 * axis, 0.25, true);
        // Perpendicular to the axis through its middle.
        let across = Vec3::new(2.0, -2.0, -1.0) / 3.0; // ⟂ axis, unit
        let mid = base + 2.0 * axis;
        let ray = Ray::new(mid - 10.0 * across, across);
        let h = c.intersect(&ray).unwrap();
        assert!((h.t - 9.75).abs() < 1e-9, "{}", h.t);
        let (z, rho) = axial_radial(&c, h.point);
        assert!((rho - 0.25).abs() <= 4.0 * h.point_error, "{rho}");
        assert!((z - 2.0).abs() < 1e-9);
        assert!(close(h.geometric_normal, -across, 1e-9));
        assert!(h.point_error < 1e-7);
    }

    #[test]
    fn tiny_cylinder() {
        let c = Cylinder::new(Vec3::new(0.3, 0.2, 0.1), Vec3::new(0.3, 0.2, 0.1 + 1e-4), 1e-4, true);
        let o = Vec3::new(0.3 - 1.0, 0.2, 0.1 + 5e-5);
        let h = c.intersect(&Ray::new(o, Vec3::X)).unwrap();
        assert!((h.t - (1.0 - 1e-4)).abs() < 1e-12, "{}", h.t);
        let (_, rho) = axial_radial(&c, h.point);
        assert!((rho - 1e-4).abs() < 1e-15);
        assert!(close(h.geometric_normal, -Vec3::X, 1e-9));
        // Just beside it.
        let o = Vec3::new(0.3 - 1.0, 0.2 + 1.1e-4, 0.1 + 5e-5);
        assert!(c.intersect(&Ray::new(o, Vec3::X)).is_none());
    }

    #[test]
    fn uv_on_the_side() {
        let c = upright(false);
        for (o, d) in [
            (Vec3::new(-5.0, 0.0, 0.0), Vec3::X),
            (Vec3::new(0.0, 2.0 - 1e-12, 5.0), -Vec3::Z),
        ] {
            let h = c.intersect(&Ray::new(o, d)).unwrap();
            assert!((0.0..1.0).contains(&h.uv.x));
            assert!((h.uv.y - o.y / 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn bounds_are_tight() {
        let b = upright(false).bounds();
        assert!(close(b.min, Vec3::new(-1.0, 0.0, -1.0), 1e-15));
        assert!(close(b.max, Vec3::new(1.0, 2.0, 1.0), 1e-15));
        // Oblique: contains rim points, and touches the extreme one.
        let c = Cylinder::new(Vec3::new(1.0, 2.0, 3.0), Vec3::new(2.0, 4.0, 1.0), 0.5, false);
        let b = c.bounds();
        let axis = (c.apex - c.base).normalize();
        let (e1, e2) = orthonormal_basis(axis);
        let mut hi = Vec3::splat(f64::NEG_INFINITY);
        for i in 0..3600 {
            let a = i as f64 / 3600.0 * TAU;
            for centre in [c.base, c.apex] {
                let p = centre + 0.5 * (a.cos() * e1 + a.sin() * e2);
                assert!(p.cmpge(b.min - 1e-12).all() && p.cmple(b.max + 1e-12).all());
                hi = hi.max(p);
            }
        }
        assert!(close(hi, b.max, 1e-6));
    }

    /// A long thin cylinder (1e3 by 1e-3), lines passing within 1e-4 of r
    /// from the axis at a slant near its middle, where the early rejection's
    /// squared distance cancels most: it rejects only what the full test
    /// misses too.
    #[test]
    fn early_rejection_never_drops_a_hit_of_a_long_thin_cylinder() {
        let mut seed = 4242u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut hits, mut misses) = (0, 0);
        for k in 0..4000 {
            let base = Vec3::new(0.3, -0.2, 0.1);
            let axis = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize();
            let (length, r) = (1e3, 1e-3);
            let c = Cylinder::new(base, base + length * axis, r, k % 2 == 0);
            let (e1, e2) = orthonormal_basis(axis);
            let phi = rnd() * TAU;
            let across = phi.cos() * e1 + phi.sin() * e2;
            // The line passes `f` from the axis at `closest`, slanted by θ.
            let f = r * (1.0 + (rnd() - 0.5) * 2e-4);
            let closest = base + axis * length * (0.3 + 0.4 * rnd()) + across * f;
            let theta = 0.3 + rnd() * 1.2;
            let dir = theta.cos() * axis + theta.sin() * axis.cross(across);
            let ray = Ray::new(closest - dir * (5.0 + 50.0 * rnd()), dir);
            let l = c.local(&ray);
            let expected = c.closest_uncull(&ray, &l).map(|b| b.0);
            assert_eq!(c.intersect_t(&ray), expected, "cylinder {k}: {ray:?}");
            assert_eq!(c.occluded(&ray), expected.is_some(), "cylinder {k}");
            if expected.is_some() {
                hits += 1;
            } else {
                misses += 1;
            }
        }
        assert!(hits > 1000 && misses > 1000, "{hits} hits, {misses} misses");
    }

    proptest! {
        #[test]
        fn hit_lies_on_surface(ox in -10.0..10.0f64, oy in -10.0..10.0f64, oz in -10.0..10.0f64,
                               ta in 0.01..0.99f64, tang in 0.0..TAU, tr in 0.0..0.99f64,
                               r in 0.01..3.0f64, capped in any::<bool>()) {
            let c = Cylinder::new(Vec3::new(1.0, -2.0, 0.5), Vec3::new(-1.0, 2.0, 3.0), r, capped);
            let axis = (c.apex - c.base).normalize();
            let len = (c.apex - c.base).length();
            let (e1, e2) = orthonormal_basis(axis);
            let target = c.base + ta * len * axis + tr * r * (tang.cos() * e1 + tang.sin() * e2);
            let o = Vec3::new(ox, oy, oz);
            prop_assume!((target - o).length() > 1e-3);
            let ray = Ray::new(o, (target - o).normalize());
            let hit = c.intersect(&ray);
            prop_assert_eq!(hit.is_some(), c.occluded(&ray));
            // Aimed at an interior point, a closed solid is always hit.
            prop_assert!(hit.is_some() || !capped);
            if let Some(h) = hit {
                assert_valid_hit(&h);
                let tol = 1e-9 * (1.0 + r);
                let (z, rho) = axial_radial(&c, h.point);
                prop_assert!(z > -tol && z < len + tol, "{z}");
                let on_side = (rho - r).abs() < tol;
                let on_cap = capped && rho < r + tol && (z.abs() < tol || (z - len).abs() < tol);
                prop_assert!(on_side || on_cap, "z {z}, rho {rho}");
                prop_assert!((ray.at(h.t) - h.point).length() < 1e-7);
            }
        }

        #[test]
        fn ray_from_inside_capped_always_hits(ta in 0.001..0.999f64, tang in 0.0..TAU, tr in 0.0..0.999f64,
                                              dx in -1.0..1.0f64, dy in -1.0..1.0f64, dz in -1.0..1.0f64,
                                              scale in 0.1..10.0f64) {
            let c = Cylinder::new(Vec3::new(3.0, 1.0, -2.0), Vec3::new(3.5, -1.0, -1.0), 0.7, true);
            let axis = (c.apex - c.base).normalize();
            let len = (c.apex - c.base).length();
            let (e1, e2) = orthonormal_basis(axis);
            let p = c.base + ta * len * axis + tr * 0.7 * (tang.cos() * e1 + tang.sin() * e2);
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
                                      t_max in 0.1..20.0f64, capped in any::<bool>()) {
            let c = Cylinder::new(Vec3::new(0.0, -1.0, 0.0), Vec3::new(0.5, 1.0, 0.0), 1.2, capped);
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
