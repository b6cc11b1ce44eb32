//! Torus: the points at distance `minor_radius` (r) from the circle of
//! radius `major_radius` (R) in the XZ plane about the origin (Y is the
//! axis of revolution), the zero set of
//! `f(p) = (|p|² + R² − r²)² − 4R²(x² + z²)`, solid where `f < 0`.
//!
//! Method: a ray from outside the solid that moves away from every point
//! of the core circle (`o·d ≥ R·|d_xz|`, with margins) misses at once
//! (`Torus::moves_away`): most shadow and mirror rays that leave a torus
//! on its outer side. Otherwise the ray is clipped to the bounding box
//! (most rays stop there), then culled when the clipped segment stays
//! outside the cylinder `ρ = R + r` or inside the hole `ρ < R − r` (ρ² is
//! a convex quadratic along the ray; radii widened by 1e-9 of `R + r`, so
//! no segment that reaches the tube is culled). Its origin is moved to
//! where the clipped interval starts (the box entry or `t_min`), its
//! direction normalised and lengths divided by `R + r`, so the quartic's
//! coefficients are of order 1 whatever the torus's size, its distance
//! from the ray origin or the direction's length. In these units a second
//! cull, a quadratic bound below the squared distance to the core circle
//! (the distance from the axis lies below its chord over the segment;
//! `LocalRay::stays_outside_the_tube`), settles most shadow rays that
//! leave their own torus towards the axis, which `moves_away` keeps.
//! `f(origin)`, the constant coefficient, is evaluated factored as
//! `(d₁² − r²)(d₂² − r²)`, `d₁, d₂` the distances to the nearest and
//! farthest points of the core circle, each factor as `(d − r)(d + r)`, so
//! a ray starting on the surface keeps its digits. The quartic is solved
//! only on the clipped interval, by [`first_quartic_root_in`] for the
//! closest hit, [`any_quartic_root_in`] for shadow rays and
//! [`quartic_roots_in`] for crossings (the first root isolated by the
//! Bernstein coefficients' signs where they settle it, else bracketed
//! Newton on the pieces between the derivative's roots; see `math::roots`),
//! each root polished to the last ulps on this shifted quartic.
//!
//! Guarantees (from the solver): every simple crossing whose quartic
//! values on either side clear Horner's rounding bound (about 16ε in
//! these units, i.e. a ray more than a few ulps of `R + r` inside the
//! tube) is found; a tangent ray (double root, e.g. grazing the outer
//! equator or along the top circle) is found at the critical point of the
//! quartic, accurate to a few ulps, and counted twice by `crossings`; a
//! ray that misses the tube by more than about ε·(R + r) misses. The
//! sphere-tracing fallback is not used. A spindle torus (r > R) is the
//! whole zero set: the outer "apple" and the inner "lemon" surface (a
//! cavity, `f > 0` inside it) meeting at the two apexes `(0, ±√(r² − R²),
//! 0)`; a ray along the axis touches the apexes (double roots).
//!
//! The normal is the normalised gradient of `f` (outward from the solid),
//! computed geometrically: on the ring (apple) part `(p − c)/|p − c|` with
//! `c` the nearest core point, on the lemon part `−(p − c′)/|p − c′|` with
//! `c′` the farthest, which is the gradient's direction there; at a
//! spindle apex (zero gradient) it is `±Y`. The hit point is re-projected
//! onto the tube, `c + r·(p − c)/|p − c|`, so its error is a few ulps of
//! `R + r + |p|` independent of `t` and of the root's accuracy:
//! `point_error = ERROR_SCALE · (R + r + max_abs(p))`.
//!
//! (u, v): `u = 0.5 + atan2(x, z)/2π` around Y (as on the sphere) and `v`
//! the angle around the tube, `atan2(y, ρ − R)/2π` with ρ the distance from
//! the axis (0 on the outer equator, 0.25 on the top circle), both in
//! [0, 1).

use super::box_clip::clipped_interval;
use super::{Candidate, Shape, MAX_CROSSINGS};
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::elementary::{atan2, hypot};
use crate::math::roots::{any_quartic_root_in, first_quartic_root_in, quartic_roots_in};
use crate::math::{max_abs, Transform, Vec2, Vec3, ERROR_SCALE};
use std::f64::consts::TAU;

/// A torus about the Y axis, centred at the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Torus {
    /// R: radius of the core circle, > 0.
    major: f64,
    /// r: radius of the tube, > 0 (may exceed R: a spindle torus).
    minor: f64,
    /// `1 / (R + r)`, and R and r in units of `R + r`: what every solve
    /// needs, divided once here rather than per ray (divisions are the
    /// slowest steps of the set-up).
    inv_size: f64,
    unit_major: f64,
    unit_minor: f64,
}

impl Torus {
    /// Centred at the origin, ring in the XZ plane (Y is the axis of revolution).
    /// major_radius > 0 and minor_radius > 0 (the caller checks). minor > major
    /// (spindle torus) is allowed and must render correctly.
    pub fn new(major_radius: f64, minor_radius: f64) -> Torus {
        debug_assert!(major_radius > 0.0 && minor_radius > 0.0);
        let size = major_radius + minor_radius;
        Torus {
            major: major_radius,
            minor: minor_radius,
            inv_size: 1.0 / size,
            unit_major: major_radius / size,
            unit_minor: minor_radius / size,
        }
    }

    /// `R + r`: the unit of length of the solve.
    #[inline]
    fn size(&self) -> f64 {
        self.major + self.minor
    }

    /// The world box of the torus placed by `t`, as tight as it gets: the
    /// torus is the core circle plus a ball of radius r (a Minkowski sum,
    /// which a linear map keeps), so along world axis i it reaches
    /// `R·√(a_x,i² + a_z,i²)` from the circle and `r·|(a_x,i, a_y,i, a_z,i)|`
    /// from the ball (`a_x`, `a_y`, `a_z` the images of the object axes).
    /// A rotated torus's box is then not the box around its rotated box
    /// (up to √2 wider per axis), which keeps it out of many rays' leaves.
    /// Widened by 1e-12 of its size for the rounding.
    pub fn world_bounds(&self, t: &Transform) -> Aabb {
        let m = &t.world_from_object.matrix3;
        let (ax, ay, az) = (m.x_axis, m.y_axis, m.z_axis);
        let sqrt = |v: Vec3| Vec3::new(v.x.sqrt(), v.y.sqrt(), v.z.sqrt());
        let circle = sqrt(ax * ax + az * az) * self.major;
        let ball = sqrt(ax * ax + ay * ay + az * az) * self.minor;
        let center = t.point_to_world(Vec3::ZERO);
        let half = circle + ball;
        let slack = 1e-12 * (half + center.abs());
        Aabb::new(center - half - slack, center + half + slack)
    }

    /// All roots in the clipped interval, as local parameters `u`, ascending.
    #[inline]
    fn roots(&self, ray: &Ray) -> Option<(LocalRay, [f64; 4], usize)> {
        let local = LocalRay::new(self, ray)?;
        let (u, n) = quartic_roots_in(local.quartic(self), 0.0, local.u_end);
        Some((local, u, n))
    }

    /// The nearest root in `(t_min, t_max)`: its `t` and its local
    /// parameter `u` (the quartic's later pieces are not solved).
    #[inline]
    fn closest(&self, ray: &Ray) -> Option<(f64, f64)> {
        if self.moves_away(ray) {
            return None;
        }
        self.closest_solved(ray)
    }

    /// [`Torus::closest`] by the quartic alone.
    #[inline(always)]
    fn closest_solved(&self, ray: &Ray) -> Option<(f64, f64)> {
        let local = LocalRay::new(self, ray)?;
        let accepted = |u: f64| ray.accepts(local.t_at(u));
        let u = first_quartic_root_in(local.quartic(self), 0.0, local.u_end, accepted)?;
        Some((local.t_at(u), u))
    }

    /// Whether [`Torus::closest`] would find a root: the same answer,
    /// without polishing a root that lies between two accepted knots.
    #[inline]
    fn any_root(&self, ray: &Ray) -> bool {
        if self.moves_away(ray) {
            return false;
        }
        let Some(local) = LocalRay::new(self, ray) else {
            return false;
        };
        let accepted = |u: f64| ray.accepts(local.t_at(u));
        any_quartic_root_in(local.quartic(self), 0.0, local.u_end, accepted)
    }

    /// Whether the ray, from an origin outside the solid, moves away from
    /// every point of the core circle: then it meets the torus nowhere at
    /// `t > 0`. The solid is the union of the balls of radius r about the
    /// core points c; along the ray `|o + t·d − c|² = |o − c|² + 2t(o −
    /// c)·d + t²|d|²`, which for `(o − c)·d ≥ 0` stays above `|o − c|² ≥
    /// r²` for every `t > 0`. The largest `c·d` over the circle is
    /// `R·|d_xz|`, so `o·d ≥ R·|d_xz|` is the condition. Most of all a
    /// shadow or mirror ray leaving the torus's own surface on its outer
    /// side passes this test, which spares it the clip, the cull and the
    /// quartic. Both sides are taken with margins above their rounding
    /// (16ε of the terms' sizes); the origin must be outside by as much
    /// (`dist(o, C) − r`, the factored form of `f(o)` the quartic uses too;
    /// a spawned ray's origin is offset by more than 100ε of the scene).
    #[inline]
    fn moves_away(&self, ray: &Ray) -> bool {
        let (o, d) = (ray.origin, ray.dir);
        let along = o.dot(d);
        // (Written so that NaN fails too.)
        let heads_out = along > 0.0 && ray.t_min >= 0.0;
        if !heads_out {
            return false;
        }
        let d_xz = (d.x * d.x + d.z * d.z).sqrt();
        let scale = max_abs(o) + self.size();
        let margin = 16.0 * f64::EPSILON * scale * (d.x.abs() + d.y.abs() + d.z.abs());
        if along - self.major * d_xz <= margin {
            return false;
        }
        let rho = (o.x * o.x + o.z * o.z).sqrt();
        let core_distance = ((rho - self.major).powi(2) + o.y * o.y).sqrt();
        core_distance - self.minor > 16.0 * f64::EPSILON * scale
    }

    /// The hit at the root `u` of [`Torus::closest`] for this ray (whose
    /// `t_max` may have changed since: the local frame depends only on the
    /// start of the clipped interval).
    fn hit_at(&self, ray: &Ray, t: f64, u: f64) -> Option<Hit> {
        let local = Clipped::new(self, ray)?.local(self)?;
        let near = local.point_at(u) * self.size();
        let fallback = -ray.dir.normalize();
        let (point, normal) = self.project(near, fallback);
        let error = ERROR_SCALE * (self.size() + max_abs(point));
        Some(Hit::new(t, point, error, normal, self.uv(point)))
    }

    /// The point `p` (near the surface) moved onto it, and the outward unit
    /// normal there; `fallback` (a unit vector) where the normal is undefined.
    fn project(&self, p: Vec3, fallback: Vec3) -> (Vec3, Vec3) {
        let (big, small) = (self.major, self.minor);
        let rho = hypot(p.x, p.z);
        if rho == 0.0 {
            // On the axis: a spindle torus's apex (zero gradient).
            let height = ((small - big).max(0.0) * (small + big)).sqrt();
            let side = if p.y < 0.0 { -1.0 } else { 1.0 };
            return (Vec3::new(0.0, side * height, 0.0), Vec3::new(0.0, side, 0.0));
        }
        let radial = Vec3::new(p.x / rho, 0.0, p.z / rho);
        let (to_near, to_far) = (p - big * radial, p + big * radial);
        let (d_near, d_far) = (to_near.length(), to_far.length());
        if (d_near - small).abs() <= (d_far - small).abs() {
            if d_near == 0.0 {
                return (p, fallback);
            }
            let n = to_near / d_near;
            (big * radial + small * n, n)
        } else {
            // The lemon of a spindle torus: f's gradient points into it.
            let n = to_far / d_far;
            (small * n - big * radial, -n)
        }
    }

    /// (u, v) of a point on the surface (see the module doc).
    fn uv(&self, p: Vec3) -> Vec2 {
        let u = 0.5 + atan2(p.x, p.z) / TAU;
        let v = atan2(p.y, hypot(p.x, p.z) - self.major) / TAU;
        Vec2::new(unit_interval(u), unit_interval(v))
    }
}

/// `x` wrapped into [0, 1).
#[inline]
fn unit_interval(x: f64) -> f64 {
    let w = x - x.floor();
    if w >= 1.0 {
        0.0
    } else {
        w
    }
}

/// The ray in the solve's frame: origin moved to the start of the clipped
/// interval, unit direction, lengths in units of `R + r`. Local parameters
/// `u` map back as `t = t_start + u · t_per_u`.
#[derive(Clone, Copy, Debug)]
struct LocalRay {
    /// Ray parameter of the local origin.
    t_start: f64,
    /// Ray parameter per unit of `u`: `(R + r) / |dir|`.
    t_per_u: f64,
    /// Local origin over `R + r`.
    origin: Vec3,
    /// Unit direction.
    dir: Vec3,
    /// `u` at the end of the clipped interval.
    u_end: f64,
    /// The local origin's distance from the axis, and from the nearest
    /// point of the core circle (what both the chord cull and the
    /// quartic's factored constant need, found once).
    rho: f64,
    core: f64,
}

/// The ray clipped to the torus's box, in the torus's own units: what the
/// cull needs, before any normalisation (most rays stop here).
#[derive(Clone, Copy, Debug)]
struct Clipped {
    /// Ray parameter where the clipped interval starts.
    t_start: f64,
    /// The ray's point there.
    start: Vec3,
    /// The ray's direction (any length).
    dir: Vec3,
    /// Length of the clipped interval in ray parameter.
    t_len: f64,
}

impl Clipped {
    #[inline(always)]
    fn new(torus: &Torus, ray: &Ray) -> Option<Self> {
        let (lo, hi) = clipped_interval(&torus.bounds(), ray)?;
        Some(Self {
            t_start: lo,
            start: ray.at(lo),
            dir: ray.dir,
            t_len: hi - lo,
        })
    }

    /// True when the segment provably misses the torus because it stays
    /// outside the cylinder `ρ = R + r` or inside the hole `ρ < R − r` (ρ
    /// the distance from the axis): most rays that cross the box but not
    /// the tube, settled without the quartic. `ρ²` is a convex quadratic
    /// along the ray, so its minimum over the segment is at the vertex or
    /// an end and its maximum at an end. The radii are widened by 1e-9 of
    /// `R + r` (a million times the rounding of these few operations on
    /// points of the box), so no segment that touches the tube is rejected.
    #[inline]
    fn misses_between_cylinders(&self, torus: &Torus) -> bool {
        const SLACK: f64 = 1e-9;
        let (o, d, w) = (self.start, self.dir, self.t_len);
        let size = torus.size();
        let a = d.x * d.x + d.z * d.z;
        let b = o.x * d.x + o.z * d.z;
        let rho2 = |u: f64| (o.x + u * d.x).powi(2) + (o.z + u * d.z).powi(2);
        let (at_start, at_end) = (rho2(0.0), rho2(w));
        let hole = (torus.major - torus.minor) - SLACK * size;
        if hole > 0.0 && at_start < hole * hole && at_end < hole * hole {
            return true;
        }
        let vertex = if a > 0.0 { (-b / a).clamp(0.0, w) } else { 0.0 };
        let nearest = at_start.min(at_end).min(rho2(vertex));
        let outer = (1.0 + SLACK) * size;
        nearest > outer * outer
    }

    /// The segment in the solve's units, `None` for a direction of zero or
    /// infinite length.
    #[inline]
    fn local(&self, torus: &Torus) -> Option<LocalRay> {
        let len = self.dir.length();
        if !(len > 0.0 && len.is_finite()) {
            return None;
        }
        let (size, inv_size, inv_len) = (torus.size(), torus.inv_size, 1.0 / len);
        let o = self.start * inv_size;
        // Plain square roots, not `hypot`: these coordinates are of order
        // 1 here (no overflow or underflow), and `hypot` is a libm call.
        let rho = (o.x * o.x + o.z * o.z).sqrt();
        let radial = rho - torus.unit_major;
        Some(LocalRay {
            t_start: self.t_start,
            t_per_u: size * inv_len,
            origin: o,
            dir: self.dir * inv_len,
            u_end: self.t_len * len * inv_size,
            rho,
            core: (radial * radial + o.y * o.y).sqrt(),
        })
    }
}

impl LocalRay {
    /// The ray in the solve's units, or `None` when it misses the box or
    /// is culled by [`Clipped::misses_between_cylinders`] or
    /// [`LocalRay::stays_outside_the_tube`].
    #[inline(always)]
    fn new(torus: &Torus, ray: &Ray) -> Option<Self> {
        let clipped = Clipped::new(torus, ray)?;
        if clipped.misses_between_cylinders(torus) {
            return None;
        }
        let local = clipped.local(torus)?;
        (!local.stays_outside_the_tube(torus)).then_some(local)
    }

    /// True when the segment `[0, u_end]` provably stays outside the solid
    /// (every point farther than r from the core circle), by a convex
    /// bound on the squared distance to the circle less r², in these units
    /// `F(u) = |p(u)|² + R² − r² − 2R·ρ(u)`: the distance from the axis
    /// `ρ(u) = |o_xz + u·d_xz|` is convex in `u` (a norm of an affine
    /// map), so on the segment it lies below its chord, and `F` above the
    /// quadratic `h(u) = |p(u)|² + R² − r² − 2R·chord(u)` (equal at both
    /// ends). `h(u) = C + B·u + A·u²`, `C = F(0)` (evaluated factored, as in
    /// [`LocalRay::quartic`], so that an origin just off the surface keeps
    /// its digits) and `A = |d|²`; it stays positive when `C` clears its
    /// rounding and either `h` rises from 0 (`B` above its rounding) or its
    /// least value on the segment clears a margin of 1e-12 (these units are
    /// of order 1, the rounding of the few operations about 1e-14). Most
    /// rays it settles are shadow rays leaving their own torus towards the
    /// axis, which [`Torus::moves_away`] keeps; their segments are short,
    /// and the chord of a short segment nearly tight. (Counted at 512² on
    /// the tori scene: 573 000 of 1 231 000 segments settled; the shadow
    /// rays' quartic solves fall from 804 000 to 378 000, those from
    /// their own torus from 405 000 to 84 000, which still find all of
    /// their 20 600 roots; 2.7 % fewer instructions.) Outside all the
    /// balls of radius r about the core circle, the ray misses a spindle
    /// torus's lemon too (which lies inside them).
    #[inline]
    fn stays_outside_the_tube(&self, torus: &Torus) -> bool {
        const MARGIN: f64 = 1e-12;
        let (big, small) = (torus.unit_major, torus.unit_minor);
        let (o, d, w) = (self.origin, self.dir, self.u_end);
        let (rho0, core) = (self.rho, self.core);
        // C = F(0) must be positive: the origin outside the solid.
        let outside = core - small > 16.0 * f64::EPSILON * (1.0 + max_abs(o));
        if !outside {
            return false;
        }
        let c = (core - small) * (core + small);
        let (ex, ez) = (o.x + w * d.x, o.z + w * d.z);
        let rho1 = (ex * ex + ez * ez).sqrt();
        // The chord's slope (ρ(w) − ρ(0)) / w, as (ρ(w)² − ρ(0)²) / (w·(ρ(w)
        // + ρ(0))) with no cancellation; not where the segment runs along
        // the axis (its ends' distances from it summing to under 0.1, where
        // the division would magnify the numerator's rounding past MARGIN).
        let sum = rho0 + rho1;
        let off_axis = sum > 0.1;
        if !off_axis {
            return false;
        }
        let slope = (2.0 * (o.x * d.x + o.z * d.z) + w * (d.x * d.x + d.z * d.z)) / sum;
        let b = 2.0 * (o.dot(d) - big * slope);
        if b > MARGIN {
            return true;
        }
        let a = d.dot(d);
        let vertex = -b / (2.0 * a);
        let least = if vertex >= w {
            c + w * (b + w * a)
        } else {
            c + 0.5 * b * vertex
        };
        least > MARGIN
    }

    #[inline]
    fn t_at(&self, u: f64) -> f64 {
        self.t_start + u * self.t_per_u
    }

    /// The local point at `u`, in units of `R + r`.
    #[inline]
    fn point_at(&self, u: f64) -> Vec3 {
        self.origin + u * self.dir
    }

    /// Coefficients (highest first) of `f(origin + u·dir)` in these units.
    ///
    /// With `A(u) = |p|² + R² − r² = |d|²u² + 2k u + e` (`k = o·d`,
    /// `e = |o|² + R² − r²`) and `ρ²(u) = x² + z²`, `f = A² − 4R²ρ²`.
    #[inline]
    fn quartic(&self, torus: &Torus) -> [f64; 5] {
        let (big, small) = (torus.unit_major, torus.unit_minor);
        let (o, d) = (self.origin, self.dir);
        let (dd, k) = (d.dot(d), o.dot(d));
        let e = o.dot(o) + (big - small) * (big + small);
        let four_big2 = 4.0 * big * big;
        let d_xz = d.x * d.x + d.z * d.z;
        let od_xz = o.x * d.x + o.z * d.z;
        // f(o) factored: (d₁ − r)(d₁ + r)(d₂ − r)(d₂ + r), d₁ = `core`.
        let (rho, near) = (self.rho, self.core);
        let far = ((rho + big) * (rho + big) + o.y * o.y).sqrt();
        [
            dd * dd,
            4.0 * k * dd,
            4.0 * k * k + 2.0 * e * dd - four_big2 * d_xz,
            4.0 * k * e - 2.0 * four_big2 * od_xz,
            ((near - small) * (near + small)) * ((far - small) * (far + small)),
        ]
    }
}

impl Shape for Torus {
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let (t, u) = self.closest(ray)?;
        self.hit_at(ray, t, u)
    }

    /// The root's distance, with its local parameter in the first
    /// barycentric slot, so that [`Shape::hit_from`] builds the hit without
    /// solving the quartic again.
    #[inline]
    fn intersect_candidate(&self, ray: &Ray) -> Option<Candidate> {
        let (t, u) = self.closest(ray)?;
        let mut c = Candidate::at(t);
        c.barycentrics[0] = u;
        Some(c)
    }

    fn hit_from(&self, ray: &Ray, candidate: &Candidate) -> Option<Hit> {
        self.hit_at(ray, candidate.t, candidate.barycentrics[0])
    }

    #[inline]
    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.closest(ray).map(|c| c.0)
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        self.any_root(ray)
    }

    /// One solve: the roots in the interval (a tangent ray's double root
    /// counts twice, keeping the parity of inside and outside).
    fn crossings(&self, ray: &Ray) -> u32 {
        let Some((local, u, n)) = self.roots(ray) else {
            return 0;
        };
        let inside = u[..n].iter().filter(|&&u| ray.accepts(local.t_at(u))).count();
        (inside as u32).min(MAX_CROSSINGS)
    }

    fn bounds(&self) -> Aabb {
        let (s, r) = (self.size(), self.minor);
        Aabb::new(Vec3::new(-s, -r, -s), Vec3::new(s, r, s))
    }

    fn is_closed(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::roots::horner;
    use crate::shapes::test_util::*;
    use proptest::prelude::*;

    fn ring() -> Torus {
        Torus::new(2.0, 0.5)
    }

    /// `f` and its gradient, straight from the definition.
    fn f(t: &Torus, p: Vec3) -> f64 {
        let a = p.length_squared() + t.major * t.major - t.minor * t.minor;
        a * a - 4.0 * t.major * t.major * (p.x * p.x + p.z * p.z)
    }

    fn gradient(t: &Torus, p: Vec3) -> Vec3 {
        let a = p.length_squared() + t.major * t.major - t.minor * t.minor;
        4.0 * a * p - 8.0 * t.major * t.major * Vec3::new(p.x, 0.0, p.z)
    }

    /// The hit lies on the surface (|f| small against |∇f|·(R + r)) and its
    /// normal is the normalised gradient.
    fn assert_on_surface(t: &Torus, h: &Hit) {
        assert_valid_hit(h);
        let g = gradient(t, h.point);
        let scale = t.size();
        assert!(
            f(t, h.point).abs() <= 1e-12 * g.length() * scale,
            "{h:?}: f = {}",
            f(t, h.point)
        );
        assert!(close(h.geometric_normal, g.normalize(), 1e-9), "{h:?} vs {g}");
        assert!(h.uv.x >= 0.0 && h.uv.x < 1.0 && h.uv.y >= 0.0 && h.uv.y < 1.0);
    }

    /// Points of the surface, placed by random rotations, scales and
    /// shears, lie in `world_bounds`; the bounds are touched (tight), and
    /// never wider than the box around the placed object box.
    #[test]
    fn world_bounds_are_tight_and_hold_the_surface() {
        let mut rng = crate::render::sampling::PixelRng::from_state(11);
        let mut uniform = |lo: f64, hi: f64| lo + (hi - lo) * rng.next_f64();
        for (big, small) in [(2.0, 0.5), (1.0, 1e-3), (0.5, 2.0)] {
            let torus = Torus::new(big, small);
            for _ in 0..50 {
                let mut m = glam::DMat4::IDENTITY;
                for c in 0..3 {
                    for r in 0..3 {
                        m.col_mut(c)[r] = uniform(-2.0, 2.0);
                    }
                    m.col_mut(3)[c] = uniform(-100.0, 100.0);
                }
                let Some(t) = Transform::from_matrix(m) else { continue };
                let b = torus.world_bounds(&t);
                let loose = crate::shapes::transformed::world_bounds(&t, torus.bounds());
                assert!(b.min.cmpge(loose.min - 1e-9).all() && b.max.cmple(loose.max + 1e-9).all());
                let (mut lo, mut hi) = (Vec3::splat(f64::INFINITY), Vec3::splat(f64::NEG_INFINITY));
                for i in 0..4000 {
                    let (theta, phi) = (TAU * (i as f64 / 4000.0), uniform(0.0, TAU));
                    let radial = Vec3::new(theta.sin(), 0.0, theta.cos());
                    let p = (big + small * phi.cos()) * radial + Vec3::new(0.0, small * phi.sin(), 0.0);
                    let w = t.point_to_world(p);
                    assert!(w.cmpge(b.min).all() && w.cmple(b.max).all(), "{w} outside {b:?}");
                    lo = lo.min(w);
                    hi = hi.max(w);
                }
                let size = (b.max - b.min).max_element();
                assert!((lo - b.min).max_element() < 0.02 * size && (b.max - hi).max_element() < 0.02 * size);
            }
        }
    }

    /// Rays through points of the surface (on the outer and inner
    /// equators, the top circle and anywhere), in random directions, many
    /// of them nearly tangent: the cylinder cull keeps every one, so the
    /// quartic still sees the root.
    #[test]
    fn the_cylinder_cull_keeps_every_ray_through_the_surface() {
        let mut rng = crate::render::sampling::PixelRng::from_state(7);
        let mut uniform = |lo: f64, hi: f64| lo + (hi - lo) * rng.next_f64();
        let mut kept = 0;
        for (big, small) in [(2.0, 0.5), (1.0, 1e-3), (0.5, 2.0), (1.0, 1.0), (1e4, 3e3)] {
            let t = Torus::new(big, small);
            for i in 0..20000 {
                let theta = uniform(0.0, TAU);
                let phi = match i % 4 {
                    0 => 0.0,
                    1 => std::f64::consts::PI,
                    2 => std::f64::consts::FRAC_PI_2,
                    _ => uniform(0.0, TAU),
                };
                let radial = Vec3::new(theta.sin(), 0.0, theta.cos());
                let p = (big + small * phi.cos()) * radial + Vec3::new(0.0, small * phi.sin(), 0.0);
                let dir = Vec3::new(uniform(-1.0, 1.0), uniform(-1.0, 1.0), uniform(-1.0, 1.0));
                if dir.length() < 1e-3 {
                    continue;
                }
                let ray = Ray::new(p - 3.0 * t.size() * dir.normalize(), dir);
                if let Some(clipped) = Clipped::new(&t, &ray) {
                    assert!(!clipped.misses_between_cylinders(&t), "R = {big}, r = {small}, {ray:?}");
                    kept += 1;
                }
            }
        }
        assert!(kept > 90000, "{kept}");
        // And it does cull: a ray down the hole, one past the rim's corner.
        let t = ring();
        let down_the_hole = Clipped::new(&t, &Ray::new(Vec3::new(0.3, 5.0, 0.2), -Vec3::Y)).unwrap();
        assert!(down_the_hole.misses_between_cylinders(&t));
        let corner = Clipped::new(&t, &Ray::new(Vec3::new(2.4, 0.0, -5.0), Vec3::new(0.0, 0.0, 1.0)));
        assert!(corner.is_some_and(|l| !l.misses_between_cylinders(&t)));
        let past_corner = Ray::new(Vec3::new(-2.6, 0.0, 7.4), Vec3::new(1.0, 0.0, -1.0));
        let clipped = Clipped::new(&t, &past_corner).unwrap();
        assert!(clipped.misses_between_cylinders(&t));
    }

    /// The chord cull (`LocalRay::stays_outside_the_tube`) never drops a
    /// ray through a point of the surface, and what it drops has no root:
    /// rays leaving the surface from just outside it (as shadow rays do)
    /// and rays from anywhere, on ring, thin, spindle and huge tori. It
    /// also culls most of the leaving rays that `moves_away` keeps (it
    /// fails if the cull is never taken).
    #[test]
    fn the_chord_cull_keeps_every_ray_through_the_surface_and_drops_only_misses() {
        let mut rng = crate::render::sampling::PixelRng::from_state(13);
        let mut uniform = |lo: f64, hi: f64| lo + (hi - lo) * rng.next_f64();
        let (mut leaving, mut leaving_culled, mut culled_misses) = (0, 0, 0);
        for (big, small) in [(2.0, 0.5), (1.0, 1e-3), (0.5, 2.0), (1.0, 1.0), (1e4, 3e3)] {
            let t = Torus::new(big, small);
            for _ in 0..20000 {
                let (theta, phi) = (uniform(0.0, TAU), uniform(0.0, TAU));
                let radial = Vec3::new(theta.sin(), 0.0, theta.cos());
                let normal = phi.cos() * radial + Vec3::new(0.0, phi.sin(), 0.0);
                let p = big * radial + small * normal;
                let dir = Vec3::new(uniform(-1.0, 1.0), uniform(-1.0, 1.0), uniform(-1.0, 1.0));
                if dir.length() < 1e-3 {
                    continue;
                }
                // Through the surface point, from outside the box: kept.
                let through = Ray::new(p - 3.0 * t.size() * dir.normalize(), dir);
                if Clipped::new(&t, &through).is_some() {
                    assert!(
                        LocalRay::new(&t, &through).is_some(),
                        "R = {big}, r = {small}, {through:?}"
                    );
                }
                // Leaving from just outside the surface, and from anywhere
                // near the torus: what is culled has no root, and stays
                // farther than r from the core circle at every sample.
                let out = if dir.dot(normal) > 0.0 { dir } else { -dir };
                let from_surface = Ray::new(p + 1e-9 * t.size() * normal, out);
                let anywhere = Ray::new(
                    Vec3::new(uniform(-2.0, 2.0), uniform(-2.0, 2.0), uniform(-2.0, 2.0)) * t.size(),
                    dir,
                );
                for (k, ray) in [from_surface, anywhere].into_iter().enumerate() {
                    let Some(clipped) = Clipped::new(&t, &ray) else {
                        continue;
                    };
                    if clipped.misses_between_cylinders(&t) {
                        continue;
                    }
                    let local = clipped.local(&t).unwrap();
                    let away = t.moves_away(&ray);
                    if k == 0 && !away {
                        leaving += 1;
                    }
                    if !local.stays_outside_the_tube(&t) {
                        continue;
                    }
                    if k == 0 && !away {
                        leaving_culled += 1;
                    }
                    culled_misses += 1;
                    let (_, n) = quartic_roots_in(local.quartic(&t), 0.0, local.u_end);
                    assert_eq!(n, 0, "R = {big}, r = {small}, {ray:?}");
                    for i in 0..=64 {
                        let q = local.point_at(local.u_end * i as f64 / 64.0) * t.size();
                        let core = ((q.x * q.x + q.z * q.z).sqrt() - big).hypot(q.y);
                        assert!(core >= small * (1.0 - 1e-9), "R = {big}, r = {small}, {ray:?} at {q}");
                    }
                }
            }
        }
        assert!(culled_misses > 20000, "{culled_misses}");
        assert!(leaving_culled * 2 > leaving, "{leaving_culled} of {leaving}");
    }

    #[test]
    fn head_on_through_the_hole_crosses_four_times() {
        let t = ring();
        let from = Vec3::new(-10.0, 0.0, 0.0);
        let h = t.intersect(&Ray::new(from, Vec3::X)).unwrap();
        assert!((h.t - 7.5).abs() < 1e-13, "{}", h.t);
        assert_eq!(h.geometric_normal, -Vec3::X);
        assert_on_surface(&t, &h);
        assert_eq!(t.crossings(&Ray::new(from, Vec3::X)), 4);
        assert_eq!(t.crossings(&Ray::segment(from, Vec3::X, 10.0)), 2);
        assert_eq!(t.crossings(&Ray::new(from, -Vec3::X)), 0);
        // A scaled direction keeps the parameter's meaning.
        let h2 = t.intersect(&Ray::new(from, 4.0 * Vec3::X)).unwrap();
        assert!((h2.t - 7.5 / 4.0).abs() < 1e-13);
        assert_eq!(t.crossings(&Ray::new(from, 0.25 * Vec3::X)), 4);
        // The secondary ray from the hit, onward into the tube, meets the
        // inner side of the tube, not the surface it starts on.
        let inside = Ray::new(h.spawn_origin(Vec3::X), Vec3::X);
        let next = t.intersect(&inside).unwrap();
        assert!((next.point.x + 1.5).abs() < 1e-12, "{next:?}");
        assert_eq!(next.geometric_normal, Vec3::X);
    }

    #[test]
    fn axis_ray_misses_a_ring_torus_and_touches_a_spindle_torus() {
        let down = Ray::new(Vec3::new(0.0, 10.0, 0.0), -Vec3::Y);
        assert!(ring().intersect(&down).is_none());
        assert_eq!(ring().crossings(&down), 0);
        let spindle = Torus::new(1.0, 1.5);
        let apex = 1.25f64.sqrt();
        let h = spindle.intersect(&down).expect("the axis meets the apexes");
        assert!((h.t - (10.0 - apex)).abs() < 1e-12, "{}", h.t);
        assert_eq!(h.geometric_normal, Vec3::Y);
        assert!(close(h.point, Vec3::new(0.0, apex, 0.0), 1e-15));
        assert_valid_hit(&h);
        // Touching both apexes, twice each.
        assert_eq!(spindle.crossings(&down), 4);
        // Just off the axis: the apple, then the lemon, close to the apex.
        let off = Ray::new(Vec3::new(1e-3, 10.0, 0.0), -Vec3::Y);
        let h = spindle.intersect(&off).unwrap();
        assert!((h.point.y - apex).abs() < 1e-3);
        assert_on_surface(&spindle, &h);
        assert_eq!(spindle.crossings(&off), 4);
    }

    #[test]
    fn spindle_torus_from_the_side_and_from_its_cavity() {
        let spindle = Torus::new(1.0, 1.5);
        let from = Vec3::new(-10.0, 0.0, 0.0);
        let h = spindle.intersect(&Ray::new(from, Vec3::X)).unwrap();
        assert!((h.t - 7.5).abs() < 1e-13);
        assert_eq!(spindle.crossings(&Ray::new(from, Vec3::X)), 4);
        // From the centre (inside the lemon, outside the solid): the lemon
        // wall at x = −0.5, whose outward normal faces the cavity (+X).
        let h = spindle.intersect(&Ray::new(Vec3::ZERO, -Vec3::X)).unwrap();
        assert!((h.t - 0.5).abs() < 1e-14, "{}", h.t);
        assert_eq!(h.geometric_normal, Vec3::X);
        assert_on_surface(&spindle, &h);
    }

    /// A thin torus (R = 1, r = 1e-3) seen from 1e3 away, with rays across
    /// it at offsets in steps far finer than r. Edge-on (in y = 0, along z
    /// at offset x) a ray hits iff |x| ≤ R + r, crossing the tube four times
    /// iff |x| < R − r (twice through the hole side) and twice otherwise;
    /// face-on (along −y at offset x) iff |x| ∈ [R − r, R + r]; edge-on at
    /// x = R and height y iff |y| ≤ r. No misses, no false hits, the
    /// nearest hit at the right t.
    #[test]
    fn thin_torus_from_far_away_has_no_misses() {
        let (big, small) = (1.0, 1e-3);
        let t = Torus::new(big, small);
        let n = 20000;
        let near_edge = |x: f64| (x.abs() - (big - small)).abs().min((x.abs() - (big + small)).abs()) < 1e-10;
        let (mut hits, mut fours, mut checked) = (0, 0, 0);
        for i in 0..=n {
            let x = -1.0015 + 2.003 * (i as f64 + 0.37) / n as f64;
            if near_edge(x) {
                continue;
            }
            checked += 1;
            let edge_on = Ray::new(Vec3::new(x, 0.0, -1e3), Vec3::Z);
            let expected = x.abs() <= big + small;
            let h = t.intersect(&edge_on);
            assert_eq!(h.is_some(), expected, "edge-on, x = {x}");
            let crossings = if !expected {
                0
            } else if x.abs() < big - small {
                4
            } else {
                2
            };
            assert_eq!(t.crossings(&edge_on), crossings, "edge-on, x = {x}");
            if let Some(h) = h {
                hits += 1;
                fours += usize::from(crossings == 4);
                // The outer circle is met first, at z = −√((R + r)² − x²).
                let z = -((big + small) * (big + small) - x * x).sqrt();
                assert!((h.t - (1e3 + z)).abs() < 1e-9, "x = {x}: {} vs {}", h.t, 1e3 + z);
                assert_on_surface(&t, &h);
            }
            let face_on = Ray::new(Vec3::new(x, 1e3, 0.0), -Vec3::Y);
            let expected = x.abs() >= big - small && x.abs() <= big + small;
            let h = t.intersect(&face_on);
            assert_eq!(h.is_some(), expected, "face-on, x = {x}");
            if let Some(h) = h {
                let dy = (small * small - (x.abs() - big).powi(2)).sqrt();
                assert!((h.t - (1e3 - dy)).abs() < 1e-9, "x = {x}: {} vs {}", h.t, 1e3 - dy);
            }
        }
        assert!(
            hits > checked / 2 && fours > checked / 3 && hits < checked,
            "{hits}, {fours} of {checked}"
        );
        for i in 0..=2000 {
            let y = -1.5e-3 + 3e-3 * (i as f64 + 0.41) / 2000.0;
            if (y.abs() - small).abs() < 1e-12 {
                continue;
            }
            let ray = Ray::new(Vec3::new(big, y, -1e3), Vec3::Z);
            assert_eq!(t.intersect(&ray).is_some(), y.abs() <= small, "y = {y}");
        }
    }

    #[test]
    fn torus_far_from_the_ray_origin_keeps_precision() {
        let t = ring();
        let (y, z) = (0.1, 0.2);
        for scale in [1.0, 3.0, 1e-3] {
            let ray = Ray::new(Vec3::new(-1e5, y, z), Vec3::X * scale);
            let h = t.intersect(&ray).unwrap();
            // (ρ − R)² + y² = r² on the outer side, then x = −√(ρ² − z²).
            let rho = t.major + (t.minor * t.minor - y * y).sqrt();
            let x = -(rho * rho - z * z).sqrt();
            assert!((h.t * scale - (1e5 + x)).abs() < 1e-9, "{} vs {}", h.t * scale, 1e5 + x);
            assert!((h.point.x - x).abs() < 1e-12);
            assert_on_surface(&t, &h);
        }
    }

    #[test]
    fn grazing_rays_tangent_to_the_outer_equator_and_top_circle() {
        let t = ring();
        let edge = t.size();
        let touch = t.intersect(&Ray::new(Vec3::new(edge, 0.0, -10.0), Vec3::Z)).unwrap();
        assert!((touch.t - 10.0).abs() < 1e-9, "{}", touch.t);
        assert!(close(touch.geometric_normal, Vec3::X, 1e-12));
        assert_eq!(t.crossings(&Ray::new(Vec3::new(edge, 0.0, -10.0), Vec3::Z)), 2);
        // Diagonal tangent (not along a box face): at the point (R + r)(cos θ, 0, sin θ).
        let theta = 0.7f64;
        let (c, s) = (theta.cos(), theta.sin());
        let p = edge * Vec3::new(c, 0.0, s);
        let along = Vec3::new(-s, 0.0, c);
        let h = t.intersect(&Ray::new(p - 10.0 * along, along)).unwrap();
        assert!((h.t - 10.0).abs() < 1e-7 && close(h.point, p, 1e-7), "{h:?}");
        // Just outside: a miss; just inside: two crossings near z = 0.
        for off in [1e-9, 1e-6, 1e-3] {
            let out = Ray::new(Vec3::new(edge + off, 0.0, -10.0), Vec3::Z);
            assert!(t.intersect(&out).is_none(), "{off}");
            let within = Ray::new(Vec3::new(edge - off, 0.0, -10.0), Vec3::Z);
            let h = t.intersect(&within).unwrap();
            assert_on_surface(&t, &h);
            assert_eq!(t.crossings(&within), 2, "{off}");
            assert!(h.t < 10.0);
        }
        // Along the top circle's tangent (a fourfold root): touches at z = 0.
        let top = t
            .intersect(&Ray::new(Vec3::new(t.major, t.minor, -10.0), Vec3::Z))
            .unwrap();
        assert!((top.t - 10.0).abs() < 1e-3, "{}", top.t);
        assert!(close(top.geometric_normal, Vec3::Y, 1e-3));
        assert!(t
            .intersect(&Ray::new(Vec3::new(t.major, t.minor + 1e-9, -10.0), Vec3::Z))
            .is_none());
    }

    /// Rays that `moves_away` lets skip the quartic have no root there:
    /// from points just outside the tube (as spawned rays start) and
    /// farther, any direction, on thin, fat and spindle tori. And the
    /// skip is taken often for rays leaving the outer side.
    #[test]
    fn rays_moving_away_from_the_core_circle_never_hit() {
        let mut rng = crate::render::sampling::PixelRng::from_state(17);
        let (mut skipped, mut leaving) = (0, 0);
        for (big, small) in [(0.7, 0.05), (0.7, 0.3), (1.0, 1.5)] {
            let t = Torus::new(big, small);
            for _ in 0..100_000 {
                let mut u = || rng.next_f64() * 2.0 - 1.0;
                // A point on the tube, pushed out by up to 1e-12 or far.
                let (theta, phi) = (u() * std::f64::consts::PI, u() * std::f64::consts::PI);
                let radial = Vec3::new(theta.cos(), 0.0, theta.sin());
                let n = radial * phi.cos() + Vec3::Y * phi.sin();
                let push = if u() < 0.0 {
                    1e-12 * (1.0 + u())
                } else {
                    (u() + 1.0) * 2.0
                };
                let origin = radial * big + n * (small + push);
                let dir = Vec3::new(u(), u(), u());
                let ray = Ray::new(origin, dir);
                if dir.dot(n) > 0.0 {
                    leaving += 1;
                }
                if t.moves_away(&ray) {
                    skipped += 1;
                    assert_eq!(t.closest_solved(&ray), None, "{ray:?} on R {big} r {small}");
                }
                // From inside the solid, never skipped.
                let inside = Ray::new(radial * big + n * small * 0.99, dir);
                assert!(!t.moves_away(&inside), "{inside:?}");
            }
        }
        assert!(skipped > leaving / 5, "{skipped} of {leaving} leaving rays skipped");
    }

    /// From a point inside the tube every ray leaves exactly once first: the
    /// nearest hit has the normal along the ray, the segment up to it
    /// crosses once, and the midpoint is inside.
    #[test]
    fn rays_from_inside_the_tube_hit_once_before_leaving() {
        let mut seed = 99u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for (big, small) in [(2.0, 0.5), (1.0, 1e-3), (1.0, 1.5), (1e4, 3.0)] {
            let t = Torus::new(big, small);
            for _ in 0..3000 {
                let angle = rnd() * TAU;
                let radial = Vec3::new(angle.sin(), 0.0, angle.cos());
                let offset = Vec3::new(rnd(), rnd(), rnd()) * small * 1.1;
                let origin = big * radial + offset;
                if f(&t, origin) >= 0.0 || offset.length() > 0.99 * small {
                    continue;
                }
                let dir = Vec3::new(rnd(), rnd(), rnd()) * (0.1 + rnd().abs() * 5.0);
                if dir.length() < 1e-3 {
                    continue;
                }
                let ray = Ray::new(origin, dir);
                let h = t.intersect(&ray).expect("from inside");
                assert!(h.geometric_normal.dot(dir) > 0.0, "{ray:?} {h:?}");
                assert!(f(&t, ray.at(0.5 * h.t)) < 0.0);
                assert_eq!(t.crossings(&Ray::segment(origin, dir, h.t * (1.0 + 1e-9))), 1);
                assert_on_surface(&t, &h);
            }
        }
    }

    #[test]
    fn uv_on_the_equators_and_top() {
        let t = ring();
        let outer = t.intersect(&Ray::new(Vec3::new(0.0, 0.0, 10.0), -Vec3::Z)).unwrap();
        assert!(
            (outer.uv.x - 0.5).abs() < 1e-12 && outer.uv.y.abs() < 1e-12,
            "{:?}",
            outer.uv
        );
        let top = t.intersect(&Ray::new(Vec3::new(0.0, 10.0, 2.0), -Vec3::Y)).unwrap();
        assert!((top.uv.y - 0.25).abs() < 1e-12, "{:?}", top.uv);
        let inner = t.intersect(&Ray::new(Vec3::ZERO, -Vec3::Z)).unwrap();
        assert!((inner.uv.y - 0.5).abs() < 1e-12, "{:?}", inner.uv);
    }

    proptest! {
        /// Random rays against random tori (ring and spindle, at several
        /// scales, rays from up to 1e4 sizes away and from inside): every
        /// returned root satisfies the quartic to its rounding bound (or is
        /// a Newton step from a root), and a dense sampling of the quartic
        /// over the clipped interval finds no sign change the solver missed.
        /// Hits lie on the surface with the gradient's normal.
        #[test]
        fn quartic_roots_are_complete_and_accurate(
            big in 0.05..5.0f64, ratio in 0.01..2.0f64, scale_exp in -3..4i32,
            far in 0.0..4.0f64, aim in prop::array::uniform3(-1.2..1.2f64),
            from in prop::array::uniform3(-1.0..1.0f64), len in 0.1..10.0f64,
        ) {
            let scale = 10f64.powi(scale_exp);
            let t = Torus::new(big * scale, big * ratio * scale);
            let size = t.size();
            let from = Vec3::from_array(from);
            prop_assume!(from.length() > 1e-3);
            let origin = from.normalize() * size * (0.5 + 10f64.powf(far));
            let target = Vec3::from_array(aim) * size;
            let ray = Ray::new(origin, (target - origin).normalize() * len);
            let Some((local, u, n)) = t.roots(&ray) else { return Ok(()); };
            let c = local.quartic(&t);
            for &x in &u[..n] {
                let (p, dp, bound) = horner(&c, x);
                prop_assert!(p.abs() <= bound || (p / dp).abs() <= 1e-14, "root {x}: {p} vs {bound}");
            }
            let samples = 20000;
            let at = |i: usize| local.u_end * i as f64 / samples as f64;
            let mut prev = (0.0, horner(&c, 0.0));
            for i in 1..=samples {
                let x = at(i);
                let h = horner(&c, x);
                let clear = prev.1.0.abs() > prev.1.2 && h.0.abs() > h.2;
                if clear && (prev.1.0 > 0.0) != (h.0 > 0.0) {
                    prop_assert!(u[..n].iter().any(|&r| r >= prev.0 && r <= x),
                        "sign change in [{}, {x}] missed: {:?}", prev.0, &u[..n]);
                }
                prev = (x, h);
            }
            // The early-exit closest hit is the first accepted root of the
            // full list (found on another bracket when the Bernstein signs
            // isolate it: the same root to Newton's last ulps).
            let first = u[..n].iter().map(|&u| local.t_at(u)).find(|&t| ray.accepts(t));
            let same = |a: Option<f64>| match (a, first) {
                (Some(a), Some(b)) => (a - b).abs() <= 1e-12 * b.abs().max(local.t_per_u),
                (a, b) => a.is_none() && b.is_none(),
            };
            prop_assert!(same(t.intersect_t(&ray)), "{:?} vs {first:?}", t.intersect_t(&ray));
            prop_assert_eq!(t.occluded(&ray), first.is_some());
            if let Some(h) = t.intersect(&ray) {
                assert_on_surface(&t, &h);
                prop_assert!(same(Some(h.t)));
            }
        }
    }
}
