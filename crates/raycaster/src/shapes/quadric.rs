//! General quadric `Ax² + By² + Cz² + Dxy + Exz + Fyz + Gx + Hy + Iz + J = 0`
//! clipped to an axis-aligned box (object space): spheres, ellipsoids,
//! cylinders, cones, hyperboloids, paraboloids and planes in one routine.
//!
//! Method: the constructor rewrites the polynomial about the box centre
//! (a Taylor expansion: same quadratic part, new linear and constant
//! terms), so the coordinates it is evaluated at are never larger than the
//! box. The constructor also shrinks the box to the part where the
//! surface can be ([`tight_box`]; the BVH sees that one). Per ray, the ray
//! is clipped to that box (slab test, `[t_enter,
//! t_exit] ∩ (t_min, t_max)`) and its origin moved to the start of that
//! interval, so a ray from far away does not cancel digits in `f(origin)`.
//! Along the ray `f = a u² + b u + c` with `a = Q(dir)` (the quadratic
//! form), `b = ∇f(origin)·dir`, `c = f(origin)`, solved by the
//! cancellation-free [`solve_quadratic`]; when `a` is zero or negligible
//! over the clipped interval (`|a|w² ≤ ε(|b|w + |c|)`: planes, rays
//! parallel to a cylinder's or paraboloid's axis) the linear equation
//! instead. The nearest root inside the clipped interval is taken, so when
//! the near root lies outside the box and the far one inside (a cylinder
//! cut by its box, entered through a cap's plane) the far one is found.
//! "Inside the box" is decided on `t` against the slab interval (widened by
//! a few ulps, see `box_clip`), equivalent to testing the point.
//!
//! Guarantees: a tangent ray hits at its double root; a ray lying in the
//! surface (`a = b = c = 0`, e.g. along a cone's ruling) reports no hit.
//! A shadow ray asks only whether a root lies in the interval
//! ([`Quadric::crosses`]), decided from the signs of `f` at the interval's
//! ends and the vertex's position (no square root, no division); it
//! answers as the closest-hit test but for a root within rounding of the
//! interval's ends (see [`root_within`]). The
//! normal is the normalised gradient `(2Ax+Dy+Ez+G, 2By+Dx+Fz+H,
//! 2Cz+Ex+Fy+I)`, oriented as the gradient (outward where `f > 0` is
//! outside); where it vanishes (a cone's apex) the normal is `−dir`
//! normalised, still unit length.
//!
//! Point error: the hit point is refined by one Newton step along the
//! gradient, `p ← p − f(p)∇f/|∇f|²`, and the residual is then measured:
//! `point_error = ERROR_SCALE·(max_abs(centre) + max_abs(p − centre)) +
//! 2(|f(p)| + δf)/|∇f(p)|`, where `δf` is the rounding bound of evaluating
//! `f` (`16ε` times the sum of the terms' magnitudes). The second term is
//! the distance to the surface to first order (exact for planes, and
//! conservative whenever the residual is small against the curvature).
//! At a zero gradient the root's own uncertainty `√((|f| + δf)/|a|)·|dir|`
//! replaces it.
//!
//! (u, v): the hit point's position within the box, `u = (x − min.x) /
//! extent.x`, `v = (y − min.y) / extent.y`, each clamped to [0, 1] (0 on an
//! axis where the box is flat).

use super::box_clip::clipped_interval;
use super::{Candidate, Shape};
use crate::geometry::cell_search::shrink_to_cells;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::{max_abs, roots::discriminant, roots::solve_quadratic, Vec2, Vec3, ERROR_SCALE};

/// A quadric surface clipped to a box; an open surface.
#[derive(Clone, Debug)]
pub struct Quadric {
    /// `[A..J]` of the polynomial in coordinates relative to `center`.
    local: [f64; 10],
    /// Centre of the clip box: the origin of `local`.
    center: Vec3,
    /// The clip box (object space): what (u, v) measure across.
    clip_box: Aabb,
    /// The part of it where the surface can be ([`tight_box`]): what rays
    /// are clipped to and the BVH sees.
    bounds: Aabb,
}

impl Quadric {
    /// coefficients [A..J] of Ax²+By²+Cz²+Dxy+Exz+Fyz+Gx+Hy+Iz+J = 0, clipped to `bounds`
    /// (object space). The caller guarantees finite coefficients and bounds.min <= max.
    pub fn new(coefficients: [f64; 10], bounds: Aabb) -> Result<Quadric, String> {
        if coefficients[..9].iter().all(|&c| c == 0.0) {
            return Err(format!(
                "quadric {coefficients:?} has no surface: every coefficient A..I is zero, only the constant J is left"
            ));
        }
        let center = bounds.center();
        let local = about(&coefficients, center);
        Ok(Quadric {
            bounds: tight_box(&local, center, bounds),
            local,
            center,
            clip_box: bounds,
        })
    }

    /// The same surface under `x ↦ scale·x + offset` (`scale` > 0 per
    /// axis): `f'(y) = f(y/scale)` about the moved centre, so each
    /// coefficient is divided by the scales of its variables, and the box
    /// scales and moves with it. (u, v) stay the same fractions of the box.
    pub fn scaled_and_moved(&self, scale: Vec3, offset: Vec3) -> Quadric {
        let s = [scale.x, scale.y, scale.z];
        let q = &self.local;
        // Variables of each coefficient: x², y², z², xy, xz, yz, x, y, z, 1.
        let divisor = [
            s[0] * s[0],
            s[1] * s[1],
            s[2] * s[2],
            s[0] * s[1],
            s[0] * s[2],
            s[1] * s[2],
            s[0],
            s[1],
            s[2],
            1.0,
        ];
        let mut local = [0.0; 10];
        for i in 0..10 {
            local[i] = q[i] / divisor[i];
        }
        let clip_box = Aabb::new(self.clip_box.min * scale + offset, self.clip_box.max * scale + offset);
        // The zero set moves with the map, so the tight box does too, up to
        // the map's rounding (4 ulps), and stays inside the clip box.
        let moved = |p: Vec3| p * scale + offset;
        let (lo, hi) = (moved(self.bounds.min), moved(self.bounds.max));
        let slack = 4.0 * f64::EPSILON * (lo.abs().max(hi.abs()));
        Quadric {
            local,
            center: self.center * scale + offset,
            bounds: Aabb::new((lo - slack).max(clip_box.min), (hi + slack).min(clip_box.max)),
            clip_box,
        }
    }

    /// What a [`super::QuadricSet`]'s lanes read: the coefficients about
    /// the centre, the centre, and the box rays are clipped to.
    #[inline]
    pub(super) fn parts(&self) -> (&[f64; 10], Vec3, &Aabb) {
        (&self.local, self.center, &self.bounds)
    }

    /// The nearest root in the ray's interval inside the box (its hit is
    /// [`Quadric::hit_at`]). Where the CPU has FMA the same code is compiled for it, so
    /// that the discriminant's fused multiply-adds are instructions, not
    /// libm calls that spill every live register (the same bits: Rust
    /// never fuses other operations).
    #[inline]
    fn closest(&self, ray: &Ray) -> Option<f64> {
        #[cfg(target_arch = "x86_64")]
        if crate::accel::bvh::has_avx2_fma() {
            // SAFETY: the CPU has AVX2 and FMA.
            return unsafe { self.closest_fma(ray) };
        }
        self.closest_any_cpu(ray)
    }

    /// [`Quadric::closest`] compiled for AVX2 and FMA.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn closest_fma(&self, ray: &Ray) -> Option<f64> {
        self.closest_any_cpu(ray)
    }

    /// The ray clipped to the box, `[lo, hi]`, and `f` along it as
    /// `a u² + b u + c` in `u = t − lo` (the origin moved to `lo`): what
    /// both the closest-hit and the shadow test solve.
    #[inline(always)]
    fn along(&self, ray: &Ray) -> Option<(f64, f64, [f64; 3])> {
        let (lo, hi) = clipped_interval(&self.bounds, ray)?;
        let origin = (ray.origin - self.center) + lo * ray.dir;
        let q = &self.local;
        let a = quadratic_form(q, ray.dir);
        let b = gradient(q, origin).dot(ray.dir);
        let c = value(q, origin);
        Some((lo, hi, [a, b, c]))
    }

    #[inline(always)]
    fn closest_any_cpu(&self, ray: &Ray) -> Option<f64> {
        let (lo, hi, [a, b, c]) = self.along(ray)?;
        let accept = |u: f64| {
            let t = lo + u;
            (t >= lo && t <= hi && ray.accepts(t)).then_some(t)
        };
        if is_linear(a, b, c, hi - lo) {
            // Linear along the ray (a ray lying in the surface has b = 0).
            return if b != 0.0 { accept(-c / b) } else { None };
        }
        let (u0, u1) = solve_quadratic(a, b, c)?;
        accept(u0).or_else(|| accept(u1))
    }
}

impl Quadric {
    /// Whether the surface crosses the ray inside the box: whether there
    /// is a root in the clipped interval, decided by [`root_within`]
    /// without finding it (a shadow ray's test; a [`super::QuadricSet`]'s
    /// lanes decide it bit for bit the same way). Compiled for FMA where
    /// the CPU has it, as [`Quadric::closest`].
    #[inline]
    pub fn crosses(&self, ray: &Ray) -> bool {
        #[cfg(target_arch = "x86_64")]
        if crate::accel::bvh::has_avx2_fma() {
            // SAFETY: the CPU has AVX2 and FMA.
            return unsafe { self.crosses_fma(ray) };
        }
        self.crosses_any_cpu(ray)
    }

    /// [`Quadric::crosses`] compiled for AVX2 and FMA.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn crosses_fma(&self, ray: &Ray) -> bool {
        self.crosses_any_cpu(ray)
    }

    #[inline(always)]
    fn crosses_any_cpu(&self, ray: &Ray) -> bool {
        self.along(ray)
            .is_some_and(|(lo, hi, [a, b, c])| root_within(a, b, c, hi - lo))
    }
}

/// Whether `a u² + b u + c` is solved as linear over `[0, w]`: `a` zero or
/// negligible there (`|a|w² ≤ ε(|b|w + |c|)`: planes, rays along a
/// cylinder's or paraboloid's axis). Both tests, and the lanes, decide so.
#[inline(always)]
fn is_linear(a: f64, b: f64, c: f64, w: f64) -> bool {
    a == 0.0 || a.abs() * w * w <= f64::EPSILON * (b.abs() * w + c.abs())
}

/// Whether `a u² + b u + c` has a root in `[0, w]`, decided by signs: no
/// square root, no division. The cases are [`Quadric::closest`]'s: where
/// `a` is negligible over the interval the equation is linear, and has a
/// root there when `b ≠ 0` and `f(0) = c` and `f(w) = (aw + b)w + c` differ
/// in sign (or one is zero). Else the discriminant (`solve_quadratic`'s,
/// [`discriminant`]) must be real, and either the signs at the ends
/// differ (one root inside), or both ends have the sign of `a` and the
/// vertex `−b/2a` lies inside (both roots inside: `a` and `c` of one sign,
/// `b` of the other, `|b| < 2|a|w`).
///
/// In exact arithmetic this is the closest-hit test's "a root inside"; in
/// `f64` the two can differ only for a root within rounding of an end of
/// the interval, and where the closest-hit test takes the ends as open
/// (`t_min`, `t_max`) this one takes them as closed: a ray that starts or
/// ends exactly on the surface is blocked by it. A tangent ray is blocked
/// exactly when the closest-hit test finds its double root (the same
/// discriminant).
#[inline(always)]
fn root_within(a: f64, b: f64, c: f64, w: f64) -> bool {
    let fw = a.mul_add(w, b).mul_add(w, c);
    let change = (c <= 0.0 && fw >= 0.0) || (c >= 0.0 && fw <= 0.0);
    if is_linear(a, b, c, w) {
        return change && b != 0.0;
    }
    let disc = discriminant(a, b, c);
    if !(0.0..f64::INFINITY).contains(&disc) {
        return false;
    }
    let same_ac = (a > 0.0 && c > 0.0) || (a < 0.0 && c < 0.0);
    let opposite_ab = (a > 0.0 && b < 0.0) || (a < 0.0 && b > 0.0);
    change || (same_ac && opposite_ab && b.abs() < 2.0 * a.abs() * w)
}

/// Halvings per axis of [`tight_box`]: cells of 1/32 of the clip box.
const TIGHT_DEPTH: u32 = 5;

/// The part of the clip box `b` where the quadric (`q` about `center`, the
/// box's centre) can be ([`shrink_to_cells`]): a cell is ruled out when
/// `f` keeps one sign on it, from `f(c + y) = f(c) + ∇f(c)·y + Q(y)` over
/// `|yᵢ| ≤ hᵢ` (c the cell's centre, h its half-size): the square terms of
/// `Q` lie between 0 and `A h_x²` (and so on), the cross terms within
/// `±|D| h_x h_y`, the linear ones within `±|∇f| · h`; widened by 16ε of
/// the terms for their rounding. A paraboloid that fills half its box, or
/// an ellipsoid inside it, then shows the BVH its own extent.
fn tight_box(q: &[f64; 10], center: Vec3, b: Aabb) -> Aabb {
    if !b.is_finite() {
        return b;
    }
    shrink_to_cells(b, TIGHT_DEPTH, |min, max, _| {
        let (c, h) = (0.5 * (min + max) - center, 0.5 * (max - min));
        let (v, g) = (value(q, c), gradient(q, c));
        let square = |k: f64, h: f64| k * h * h;
        let (sx, sy, sz) = (square(q[0], h.x), square(q[1], h.y), square(q[2], h.z));
        let low_squares = sx.min(0.0) + sy.min(0.0) + sz.min(0.0);
        let high_squares = sx.max(0.0) + sy.max(0.0) + sz.max(0.0);
        let spread = q[3].abs() * h.x * h.y + q[4].abs() * h.x * h.z + q[5].abs() * h.y * h.z + g.abs().dot(h);
        let noise = value_error(q, c) + 16.0 * f64::EPSILON * (spread + high_squares - low_squares);
        let (lo, hi) = (v + low_squares - spread - noise, v + high_squares + spread + noise);
        if !(lo.is_finite() && hi.is_finite()) {
            return None;
        }
        Some(lo <= 0.0 && hi >= 0.0)
    })
}

/// The coefficients of `f(center + y)` as a polynomial in `y`.
fn about(q: &[f64; 10], c: Vec3) -> [f64; 10] {
    let g = gradient(q, c);
    let mut out = *q;
    out[6] = g.x;
    out[7] = g.y;
    out[8] = g.z;
    out[9] = value(q, c);
    out
}

/// The quadratic part `Ax² + By² + Cz² + Dxy + Exz + Fyz` at `d`.
#[inline(always)]
fn quadratic_form(q: &[f64; 10], d: Vec3) -> f64 {
    q[0] * d.x * d.x + q[1] * d.y * d.y + q[2] * d.z * d.z + q[3] * d.x * d.y + q[4] * d.x * d.z + q[5] * d.y * d.z
}

/// `f(p)`.
#[inline(always)]
fn value(q: &[f64; 10], p: Vec3) -> f64 {
    quadratic_form(q, p) + q[6] * p.x + q[7] * p.y + q[8] * p.z + q[9]
}

/// A bound on the rounding error of [`value`] at `p`: 16ε times the sum of
/// the magnitudes of its terms (each term has at most 3 roundings and the
/// sum 9 more, so the textbook bound is about 6ε of that sum).
fn value_error(q: &[f64; 10], p: Vec3) -> f64 {
    let a = p.abs();
    let terms =
        quadratic_form(&q.map(f64::abs), a) + q[6].abs() * a.x + q[7].abs() * a.y + q[8].abs() * a.z + q[9].abs();
    16.0 * f64::EPSILON * terms
}

/// `∇f(p)`.
#[inline(always)]
fn gradient(q: &[f64; 10], p: Vec3) -> Vec3 {
    Vec3::new(
        2.0 * q[0] * p.x + q[3] * p.y + q[4] * p.z + q[6],
        2.0 * q[1] * p.y + q[3] * p.x + q[5] * p.z + q[7],
        2.0 * q[2] * p.z + q[4] * p.x + q[5] * p.y + q[8],
    )
}

/// `(x − lo) / (hi − lo)` clamped to [0, 1]; 0 when the box is flat there.
#[inline]
fn fraction(x: f64, lo: f64, hi: f64) -> f64 {
    let extent = hi - lo;
    if extent > 0.0 {
        ((x - lo) / extent).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

impl Quadric {
    /// The hit at `t`, a root that [`Quadric::closest`] found along this
    /// ray (its `t_max` may have changed since: the frame depends only on
    /// where the clipped interval starts), without solving again: the
    /// local origin and `a` are recomputed as the solve made them, and the
    /// root's offset `u` as `t − lo` (within an ulp of the solve's; the
    /// hit point is then moved onto the surface by a Newton step anyway).
    pub fn hit_at(&self, ray: &Ray, t: f64) -> Option<Hit> {
        Some(self.hit_from_start(ray, t, self.interval_start(ray)?))
    }

    /// Where the solve's clipped interval starts along `ray` (whatever its
    /// `t_max`): the local frame's origin.
    pub fn interval_start(&self, ray: &Ray) -> Option<f64> {
        let whole = Ray {
            t_max: f64::INFINITY,
            ..*ray
        };
        clipped_interval(&self.bounds, &whole).map(|(lo, _)| lo)
    }

    /// [`Quadric::hit_at`] given the start of the clipped interval, as
    /// [`Quadric::interval_start`] finds it (a set's lanes kept it).
    pub fn hit_from_start(&self, ray: &Ray, t: f64, lo: f64) -> Hit {
        let origin = (ray.origin - self.center) + lo * ray.dir;
        let a = quadratic_form(&self.local, ray.dir);
        self.hit_from_root(ray, t, t - lo, origin, a)
    }

    /// The hit of a root: `t`, its offset `u` from the local `origin`,
    /// and the quadratic's `a`.
    fn hit_from_root(&self, ray: &Ray, t: f64, u: f64, origin: Vec3, a: f64) -> Hit {
        let q = &self.local;
        let mut p = origin + u * ray.dir;
        let g = gradient(q, p);
        let g2 = g.length_squared();
        let (normal, off_surface) = if g2 > 0.0 && g2.is_finite() {
            // One Newton step onto the surface, then the residual's distance.
            p -= (value(q, p) / g2) * g;
            let g = gradient(q, p);
            let len = g.length();
            let n = if len > 0.0 && len.is_finite() {
                g / len
            } else {
                ray.dir.normalize() * -1.0
            };
            let residual = value(q, p).abs() + value_error(q, p);
            (n, if len > 0.0 { 2.0 * residual / len } else { 0.0 })
        } else {
            // Zero gradient (a cone's apex): the double root's uncertainty.
            let residual = value(q, p).abs() + value_error(q, p);
            let spread = if a != 0.0 {
                (residual / a.abs()).sqrt() * max_abs(ray.dir)
            } else {
                0.0
            };
            (-ray.dir.normalize(), spread)
        };
        let point = self.center + p;
        let error = ERROR_SCALE * (max_abs(self.center) + max_abs(p)) + off_surface;
        let (lo, hi) = (self.clip_box.min, self.clip_box.max);
        let uv = Vec2::new(fraction(point.x, lo.x, hi.x), fraction(point.y, lo.y, hi.y));
        Hit::new(t, point, error, normal, uv)
    }
}

impl Shape for Quadric {
    /// The hit is built from the root's `t` alone ([`Quadric::hit_at`]),
    /// so that a hit found by a [`super::QuadricSet`]'s walk is this one.
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.hit_at(ray, self.closest(ray)?)
    }

    #[inline]
    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.closest(ray)
    }

    fn hit_from(&self, ray: &Ray, candidate: &Candidate) -> Option<Hit> {
        self.hit_at(ray, candidate.t)
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        self.crosses(ray)
    }

    fn bounds(&self) -> Aabb {
        self.bounds
    }

    fn is_closed(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::test_util::*;
    use crate::shapes::Sphere;
    use proptest::prelude::*;

    fn cube(h: f64) -> Aabb {
        Aabb::new(Vec3::splat(-h), Vec3::splat(h))
    }

    fn sphere(r: f64) -> Quadric {
        Quadric::new([1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -r * r], cube(2.0 * r)).unwrap()
    }

    /// x² + z² = 1 for |y| ≤ 1, |x|, |z| ≤ 2.
    fn cylinder() -> Quadric {
        let b = Aabb::new(Vec3::new(-2.0, -1.0, -2.0), Vec3::new(2.0, 1.0, 2.0));
        Quadric::new([1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0], b).unwrap()
    }

    /// x² + z² = y² (double cone, apex at the origin) in [−1, 1]³.
    fn cone() -> Quadric {
        Quadric::new([1.0, -1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], cube(1.0)).unwrap()
    }

    /// x² + z² − y² = 1 in [−2, 2]³.
    fn hyperboloid() -> Quadric {
        Quadric::new([1.0, -1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0], cube(2.0)).unwrap()
    }

    /// y = x² + z² for y ∈ [0, 1].
    fn paraboloid() -> Quadric {
        let b = Aabb::new(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 1.0, 1.0));
        Quadric::new([1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0], b).unwrap()
    }

    /// x + y + z = 1 in [−2, 2]³.
    fn plane() -> Quadric {
        Quadric::new([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, -1.0], cube(2.0)).unwrap()
    }

    /// The original polynomial's value and gradient at a world point.
    fn f_and_gradient(q: &Quadric, p: Vec3) -> (f64, Vec3) {
        let y = p - q.center;
        (value(&q.local, y), gradient(&q.local, y))
    }

    /// On the surface to rounding, inside the box, normal = normalised
    /// gradient, and the point within its error bound of where the ray is.
    fn assert_on_surface(q: &Quadric, ray: &Ray, h: &Hit) {
        assert_valid_hit(h);
        let (f, g) = f_and_gradient(q, h.point);
        let scale = 1.0 + max_abs(h.point - q.center);
        assert!(f.abs() <= 1e-12 * g.length() * scale, "{h:?}: f = {f}");
        assert!(close(h.geometric_normal, g.normalize(), 1e-9), "{h:?} vs {g}");
        let slack = 1e-9 * scale;
        assert!(h.point.cmpge(q.clip_box.min - slack).all() && h.point.cmple(q.clip_box.max + slack).all());
        assert!((ray.at(h.t) - h.point).length() < 1e-7 * scale * (1.0 + h.t * ray.dir.length()));
        assert_eq!(q.intersect_t(ray), Some(h.t));
    }

    /// The tight box holds the surface, comes within a cell of its
    /// extent, stays in the clip box, and moves with `scaled_and_moved`.
    #[test]
    fn tight_box_holds_the_surface_and_little_else() {
        let cell = 2.0 / 32.0;
        // y = x² + z² in [−1, 1]³: y from 0 (the apex) up; |x|, |z| ≤ 1.
        let p = Quadric::new([1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0], cube(1.0)).unwrap();
        let b = p.bounds();
        assert!(b.min.y <= 0.0 && b.min.y >= -cell, "{b:?}");
        assert_eq!((b.max.y, b.min.x, b.max.z), (1.0, -1.0, 1.0));
        // An ellipsoid x² + 2y² + z² = 0.5 well inside [−1, 1]³.
        let e = Quadric::new([1.0, 2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.5], cube(1.0)).unwrap();
        let b = e.bounds();
        let reach = [0.5f64.sqrt(), 0.5, 0.5f64.sqrt()];
        for (k, &r) in reach.iter().enumerate() {
            assert!(b.max[k] >= r && b.max[k] <= r + cell, "{b:?}");
            assert!(b.min[k] <= -r && b.min[k] >= -r - cell, "{b:?}");
        }
        // Points of both surfaces lie in their boxes, also once moved.
        let (scale, offset) = (Vec3::new(0.3, 2.0, 0.7), Vec3::new(10.0, -3.0, 1e3));
        let (pm, em) = (p.scaled_and_moved(scale, offset), e.scaled_and_moved(scale, offset));
        for i in 0..2000 {
            let (a, r) = (i as f64 * 0.61, (i % 97) as f64 / 96.0);
            let on_p = Vec3::new(r * a.cos(), r * r, r * a.sin());
            let (phi, theta) = (a, (i % 89) as f64 / 88.0 * std::f64::consts::PI);
            let on_e = Vec3::new(
                reach[0] * theta.sin() * phi.cos(),
                reach[1] * theta.cos(),
                reach[2] * theta.sin() * phi.sin(),
            );
            for (q, moved, x) in [(&p, &pm, on_p), (&e, &em, on_e)] {
                let (b, bm) = (q.bounds(), moved.bounds());
                assert!(x.cmpge(b.min).all() && x.cmple(b.max).all(), "{x} outside {b:?}");
                let y = x * scale + offset;
                assert!(y.cmpge(bm.min).all() && y.cmple(bm.max).all(), "{y} outside {bm:?}");
                assert!(bm.min.cmpge(moved.clip_box.min).all() && bm.max.cmple(moved.clip_box.max).all());
            }
        }
        // The unit cylinder in a box twice as wide: its own width, its
        // box's height.
        let b = cylinder().bounds();
        assert!(
            b.max.x >= 1.0 && b.max.x <= 1.125 && b.min.z <= -1.0 && b.min.z >= -1.125,
            "{b:?}"
        );
        assert_eq!((b.min.y, b.max.y), (-1.0, 1.0));
    }

    #[test]
    fn no_surface_is_an_error() {
        let err = Quadric::new([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0], cube(1.0)).unwrap_err();
        assert!(err.contains("no surface"), "{err}");
        assert!(Quadric::new([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1e-300, 5.0], cube(1.0)).is_ok());
    }

    #[test]
    fn sphere_from_outside_and_inside() {
        let s = sphere(1.0);
        let ray = Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z);
        let h = s.intersect(&ray).unwrap();
        assert_eq!(h.t, 4.0);
        assert_eq!(h.geometric_normal, -Vec3::Z);
        assert_on_surface(&s, &ray, &h);
        let inside = Ray::new(Vec3::new(0.1, 0.2, 0.0), Vec3::X * 2.0);
        let h = s.intersect(&inside).unwrap();
        assert!(h.geometric_normal.x > 0.9 && h.t > 0.0);
        assert_on_surface(&s, &inside, &h);
        assert_eq!(s.crossings(&Ray::new(Vec3::new(-5.0, 0.0, 0.0), Vec3::X)), 2);
    }

    #[test]
    fn cylinder_side_and_the_far_root_inside_the_box() {
        let c = cylinder();
        let ray = Ray::new(Vec3::new(-5.0, 0.5, 0.0), Vec3::X);
        let h = c.intersect(&ray).unwrap();
        assert_eq!(h.t, 4.0);
        assert_eq!(h.geometric_normal, -Vec3::X);
        assert_on_surface(&c, &ray, &h);
        // From above the box: the infinite cylinder is entered at y = 2
        // (outside the box); the ray enters the box through y = 1 inside
        // the tube and meets the wall at its far root, x = 1, y = 0.
        let ray = Ray::new(Vec3::new(-3.0, 4.0, 0.0), Vec3::new(1.0, -1.0, 0.0));
        let h = c.intersect(&ray).unwrap();
        assert!((h.t - 4.0).abs() < 1e-14, "{}", h.t);
        assert!(close(h.point, Vec3::new(1.0, 0.0, 0.0), 1e-14));
        assert_eq!(h.geometric_normal, Vec3::X);
        assert_on_surface(&c, &ray, &h);
        assert_eq!(c.crossings(&ray), 1);
        // Both roots outside the box: a miss.
        assert!(c.intersect(&Ray::new(Vec3::new(-5.0, 1.5, 0.0), Vec3::X)).is_none());
    }

    #[test]
    fn rays_parallel_to_the_cylinder_axis() {
        let c = cylinder();
        for x in [0.5, 1.0, 1.5] {
            for dir in [Vec3::Y, -Vec3::Y * 3.0] {
                let ray = Ray::new(Vec3::new(x, -5.0 * dir.y.signum(), 0.0), dir);
                assert!(c.intersect(&ray).is_none(), "x = {x}, {dir}");
            }
        }
        // Almost parallel (a ≈ 1e-20): leaves through the cap, no false root.
        let ray = Ray::new(Vec3::new(0.5, 5.0, 0.0), Vec3::new(1e-10, -1.0, 0.0));
        assert!(c.intersect(&ray).is_none());
        // Tilted enough to reach the wall inside the box.
        let ray = Ray::new(Vec3::new(0.5, 1.0, 0.0), Vec3::new(0.25, -1.0, 0.0));
        let h = c.intersect(&ray).unwrap();
        assert!((h.t - 2.0).abs() < 1e-14);
        assert_on_surface(&c, &ray, &h);
    }

    #[test]
    fn cone_side_and_apex() {
        let k = cone();
        let ray = Ray::new(Vec3::new(-5.0, 0.5, 0.0), Vec3::X);
        let h = k.intersect(&ray).unwrap();
        assert!((h.t - 4.5).abs() < 1e-14);
        assert!(close(h.geometric_normal, Vec3::new(-1.0, -1.0, 0.0).normalize(), 1e-14));
        assert_on_surface(&k, &ray, &h);
        // Through the apex along z: a double root at t = 5, zero gradient,
        // a unit fallback normal.
        let apex = Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z);
        let h = k.intersect(&apex).unwrap();
        assert!((h.t - 5.0).abs() < 1e-7, "{}", h.t);
        assert_valid_hit(&h);
        assert_eq!(h.geometric_normal, -Vec3::Z);
        assert!(h.point.length() <= 1e-7 && h.point_error > 0.0);
        // Along a ruling through the apex: lies in the surface, no hit.
        let ruling = Ray::new(Vec3::new(-0.9, -0.9, 0.0), Vec3::new(1.0, 1.0, 0.0));
        assert!(k.intersect(&ruling).is_none());
    }

    #[test]
    fn hyperboloid_of_one_sheet() {
        let h1 = hyperboloid();
        let ray = Ray::new(Vec3::new(-5.0, 1.5, 0.0), Vec3::X);
        let h = h1.intersect(&ray).unwrap();
        assert!((h.point.x + 3.25f64.sqrt()).abs() < 1e-14);
        assert_on_surface(&h1, &ray, &h);
        // Inside the throat, outward: the wall at x = 1 with normal +X.
        let out = Ray::new(Vec3::ZERO, Vec3::X);
        let h = h1.intersect(&out).unwrap();
        assert_eq!((h.t, h.geometric_normal), (1.0, Vec3::X));
        // Along the axis: never meets the sheet.
        assert!(h1.intersect(&Ray::new(Vec3::new(0.0, 5.0, 0.0), -Vec3::Y)).is_none());
        // Steep ray from above inside the neck's radius at the top (√5):
        // near root outside the box (y > 2), far root inside.
        let steep = Ray::new(Vec3::new(0.0, 3.0, 0.0), Vec3::new(0.5, -1.0, 0.0));
        let h = h1.intersect(&steep).unwrap();
        assert!(h.point.y <= 2.0 && h.point.y >= -2.0);
        assert_on_surface(&h1, &steep, &h);
    }

    #[test]
    fn paraboloid_along_and_across_its_axis() {
        let p = paraboloid();
        let down = Ray::new(Vec3::new(0.5, 5.0, 0.0), -Vec3::Y);
        let h = p.intersect(&down).unwrap();
        assert!((h.t - 4.75).abs() < 1e-14);
        assert!(close(h.geometric_normal, Vec3::new(1.0, -1.0, 0.0).normalize(), 1e-14));
        assert_on_surface(&p, &down, &h);
        let up = Ray::new(Vec3::new(0.5, -5.0, 0.0), Vec3::Y * 2.0);
        let h = p.intersect(&up).unwrap();
        assert!((h.t - 5.25 / 2.0).abs() < 1e-14);
        let across = Ray::new(Vec3::new(-5.0, 0.25, 0.0), Vec3::X);
        assert_eq!(p.crossings(&across), 2);
    }

    #[test]
    fn plane_only_quadric() {
        let q = plane();
        let d = Vec3::ONE.normalize();
        let ray = Ray::new(Vec3::ZERO, d);
        let h = q.intersect(&ray).unwrap();
        assert!((h.t - 1.0 / 3f64.sqrt()).abs() < 1e-15);
        assert!(close(h.geometric_normal, d, 1e-15));
        assert_on_surface(&q, &ray, &h);
        let parallel = Ray::new(Vec3::ZERO, Vec3::new(1.0, -1.0, 0.0));
        assert!(q.intersect(&parallel).is_none());
        // Outside the box the plane is not there.
        assert!(q.intersect(&Ray::new(Vec3::new(5.0, 5.0, -3.0), Vec3::Z)).is_none());
    }

    #[test]
    fn sphere_far_from_the_origin_keeps_precision() {
        let c = 1e6;
        let coefficients = [1.0, 1.0, 1.0, 0.0, 0.0, 0.0, -2.0 * c, 0.0, 0.0, c * c - 1.0];
        let b = Aabb::new(Vec3::new(c - 1.5, -1.5, -1.5), Vec3::new(c + 1.5, 1.5, 1.5));
        let q = Quadric::new(coefficients, b).unwrap();
        let ray = Ray::new(Vec3::new(c + 0.3, 0.4, -5.0), Vec3::Z);
        let h = q.intersect(&ray).unwrap();
        // The offset as stored (c + 0.3 is rounded to ulps of 1e6).
        let dx = ray.origin.x - c;
        assert!((h.t - (5.0 - (1.0 - dx * dx - 0.16).sqrt())).abs() < 1e-14, "{}", h.t);
        assert_on_surface(&q, &ray, &h);
        // From the world origin, 1e6 away.
        let ray = Ray::new(Vec3::new(0.0, 0.2, 0.1), Vec3::X);
        let h = q.intersect(&ray).unwrap();
        assert!((h.t - (c - 0.95f64.sqrt())).abs() < 1e-9, "{}", h.t);
        assert!(((h.point - Vec3::new(c, 0.0, 0.0)).length() - 1.0).abs() <= 4.0 * h.point_error);
    }

    #[test]
    fn grazing_tangent_rays() {
        let s = sphere(1.0);
        let touch = Ray::new(Vec3::new(0.0, 1.0, -5.0), Vec3::Z);
        let h = s.intersect(&touch).unwrap();
        assert!((h.t - 5.0).abs() < 1e-7);
        assert!(close(h.geometric_normal, Vec3::Y, 1e-7));
        assert!(s
            .intersect(&Ray::new(Vec3::new(0.0, 1.0 + 1e-9, -5.0), Vec3::Z))
            .is_none());
        // Tangent to the cylinder's side.
        let c = cylinder();
        let h = c.intersect(&Ray::new(Vec3::new(1.0, 0.3, -5.0), Vec3::Z)).unwrap();
        assert!((h.t - 5.0).abs() < 1e-7);
        assert!(c
            .intersect(&Ray::new(Vec3::new(1.0 + 1e-9, 0.3, -5.0), Vec3::Z))
            .is_none());
    }

    #[test]
    fn uv_is_the_position_in_the_box() {
        let p = paraboloid();
        let h = p.intersect(&Ray::new(Vec3::new(0.5, 5.0, 0.0), -Vec3::Y)).unwrap();
        assert!(
            (h.uv.x - 0.75).abs() < 1e-14 && (h.uv.y - 0.25).abs() < 1e-14,
            "{:?}",
            h.uv
        );
    }

    /// Whether `solve_quadratic` (or the linear root) puts a root in
    /// `[0, w]`, and how near an end the nearest root is (relative to `w`).
    fn roots_within(a: f64, b: f64, c: f64, w: f64) -> (bool, f64) {
        let roots: Vec<f64> = if is_linear(a, b, c, w) {
            if b != 0.0 {
                vec![-c / b]
            } else {
                vec![]
            }
        } else {
            solve_quadratic(a, b, c).map_or(vec![], |(u0, u1)| vec![u0, u1])
        };
        let inside = roots.iter().any(|&u| (0.0..=w).contains(&u));
        let near = roots
            .iter()
            .map(|&u| u.abs().min((u - w).abs()) / w)
            .fold(f64::INFINITY, f64::min);
        (inside, near)
    }

    /// The sign test finds a root in `[0, w]` exactly when solving does,
    /// but for roots within rounding of an end: random quadratics with
    /// both roots inside, one, none, tangents and the linear case, over
    /// scales from 1e-100 to 1e100 (where `b²` and `4ac` neither overflow
    /// nor underflow: there solving goes wrong, not the signs).
    #[test]
    fn root_within_answers_as_solving_does() {
        let mut rng = crate::render::sampling::PixelRng::from_state(3);
        let (mut cases, mut inside, mut both, mut tangent) = (0, 0, 0, 0);
        for _ in 0..200_000 {
            let mut u = || rng.next_f64();
            let w = 10f64.powf(u() * 4.0 - 2.0);
            // Roots placed around the interval, or none (a pair moved off
            // the axis), or one double root, or a linear equation.
            let (r0, r1) = ((u() * 3.0 - 1.0) * w, (u() * 3.0 - 1.0) * w);
            let scale = 10f64.powf(u() * 200.0 - 100.0) * if u() < 0.5 { -1.0 } else { 1.0 };
            let (a, b, c) = match (u() * 10.0) as u32 {
                0 => (scale, -2.0 * scale * r0, scale * r0 * r0),
                1 => (0.0, scale, -scale * r0),
                2 => {
                    let (m, h) = (0.5 * (r0 + r1), (r1 - r0).abs() * 0.5 + 1e-3 * w);
                    (scale, -2.0 * scale * m, scale * (m * m + h * h))
                }
                _ => (scale, -scale * (r0 + r1), scale * r0 * r1),
            };
            let (expected, near) = roots_within(a, b, c, w);
            let got = root_within(a, b, c, w);
            if got != expected {
                assert!(
                    near < 1e-12,
                    "a {a} b {b} c {c} w {w}: {got} vs {expected}, nearest end {near}"
                );
            }
            cases += 1;
            inside += usize::from(expected);
            both += usize::from(expected && (0.0..=w).contains(&r0) && (0.0..=w).contains(&r1) && r0 != r1);
            tangent += usize::from(b * b == 4.0 * a * c && a != 0.0);
        }
        assert!(
            inside > cases / 4 && both > cases / 20 && tangent > 100,
            "{inside} {both} {tangent}"
        );
    }

    /// A shadow ray's test and the closest-hit test agree on every kind,
    /// from outside and inside the box, for rays that end inside it too.
    #[test]
    fn crosses_agrees_with_the_closest_hit() {
        let kinds = [sphere(1.0), cylinder(), cone(), hyperboloid(), paraboloid(), plane()];
        let mut rng = crate::render::sampling::PixelRng::from_state(9);
        let mut hits = 0;
        for _ in 0..100_000 {
            let mut u = || rng.next_f64() * 2.0 - 1.0;
            let q = &kinds[((u() + 1.0) * 3.0) as usize % kinds.len()];
            let origin = Vec3::new(u(), u(), u()) * 4.0;
            let dir = Vec3::new(u(), u(), u()) * 1.5 - origin;
            let mut ray = Ray::new(origin, dir);
            if u() < 0.0 {
                ray.t_max = (u() + 1.0) * 4.0;
            }
            let closest = q.intersect_t(&ray);
            assert_eq!(q.crosses(&ray), closest.is_some(), "{ray:?}");
            hits += usize::from(closest.is_some());
        }
        assert!(hits > 20_000, "{hits}");
    }

    proptest! {
        /// The quadric sphere and `Sphere` agree on t for random rays
        /// (aimed near the sphere, from near and far, any direction length).
        #[test]
        fn quadric_sphere_agrees_with_sphere(
            r in 0.01..100.0f64, from in prop::array::uniform3(-1.0..1.0f64), far in 0.0..3.0f64,
            aim in prop::array::uniform3(-1.3..1.3f64), len in 0.1..10.0f64,
        ) {
            let from = Vec3::from_array(from);
            prop_assume!(from.length() > 1e-3);
            let origin = from.normalize() * r * (0.3 + 10f64.powf(far));
            let ray = Ray::new(origin, (Vec3::from_array(aim) * r - origin).normalize() * len);
            let expected = Sphere::new(Vec3::ZERO, r).intersect_t(&ray);
            let got = sphere(r).intersect_t(&ray);
            match (expected, got) {
                (Some(e), Some(g)) => prop_assert!((e - g).abs() <= 1e-9 * e.abs().max(r / len), "{e} vs {g}"),
                (None, None) => {}
                // Only within rounding of tangency may they disagree.
                (e, g) => {
                    let oc = ray.origin;
                    let d = ray.dir.normalize();
                    let miss = (oc - oc.dot(d) * d).length() - r;
                    prop_assert!(miss.abs() < 1e-9 * r, "{e:?} vs {g:?}, miss {miss}");
                }
            }
        }

        /// Hits on every kind lie on the surface, inside the box, with the
        /// gradient's normal.
        #[test]
        fn hits_lie_on_the_surface(
            kind in 0..6usize, origin in prop::array::uniform3(-4.0..4.0f64),
            aim in prop::array::uniform3(-1.0..1.0f64), len in 0.1..10.0f64,
        ) {
            let q = [sphere(1.0), cylinder(), cone(), hyperboloid(), paraboloid(), plane()][kind].clone();
            let origin = Vec3::from_array(origin);
            let dir = (Vec3::from_array(aim) - origin) * len;
            prop_assume!(dir.length() > 1e-6);
            let ray = Ray::new(origin, dir);
            if let Some(h) = q.intersect(&ray) {
                // Away from the cone's apex the gradient is not zero.
                if kind != 2 || h.point.length() > 1e-6 {
                    assert_on_surface(&q, &ray, &h);
                }
            }
        }
    }
}
