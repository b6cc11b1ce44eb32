//! Superquadric (Barr's superellipsoid) around the origin, +Y polar axis:
//! `(|x/a|^(2/e2) + |z/c|^(2/e2))^(e2/e1) + |y/b|^(2/e1) = 1`.
//!
//! Well-scaled form: with `u, v, w = x/a, z/c, y/b`, `p = 2/e2`, `q = 2/e1`
//! and the "p-norm" `N_p(s, t) = (|s|^p + |t|^p)^(1/p)`, the surface is
//! `G = N_q(N_p(u, v), w) = 1`, where `G` is the inside–outside function
//! raised to `e1/2`. `G` is homogeneous of degree 1 (`G(λp) = λ G(p)`), so
//! it grows like a distance along a ray; the inside–outside function itself
//! raises coordinates to powers up to 2/0.1 = 20, which makes Newton
//! steps on it useless and its values span hundreds of binades. The scalar
//! `G` is computed as `m (1 + (s/m)^p)^(1/p)` with `m` the larger of the two
//! magnitudes, so no power overflows or loses the larger term.
//!
//! Root finding, on the ray in scaled space (`t` unchanged), clipped to
//! the bounding box widened by 1e-6 of the radii so that its exit is surely
//! outside (the surface touches the box at the face centres, and nearly
//! everywhere for small exponents), then culled when the clipped segment
//! stays outside a ball that holds the shape (`G ≥ c_p c_q |(u, v, w)|`,
//! [`outer_ball`]; tighter than the box's corners unless both exponents
//! are small). A shadow ray whose segment starts outside the shape (beyond
//! that ball) and reaches a ball inside it (`G ≤ C_p C_q |(u, v, w)|`,
//! [`inner_ball`]) is blocked without a search. No interval arithmetic: shape
//! arguments make a few point evaluations of `G` and its slope along the
//! ray (4 `exp` and 5 `ln`, three of them side by side, no `powf`) prove
//! where the roots can be.
//!
//! - Both exponents ≤ 2 (`p, q ≥ 1`): `N_p` is a norm and `N_q` a monotone
//!   norm, so `G` is a norm and `G − 1` convex along the whole ray.
//!   [`first_root_convex`]: tangents lie below the function, so Newton
//!   from a point outside never overshoots the first root and converges
//!   to it; a tangent with the wrong slope, or two end tangents crossing
//!   above 0, rule the rest out (a miss costs the two end evaluations).
//! - Both ≥ 2 (`p, q ≤ 1`): on the positive orthant `N_p` is concave
//!   (reverse Minkowski: superadditive and homogeneous) and `N_q` concave
//!   and non-decreasing, so `G` is concave on each piece of the ray
//!   between the planes x, y, z = 0 (≤ 4 pieces, where `|u|, |v|, |w|` are
//!   affine): the same search on `1 − G`.
//! - Mixed (`p > 1 > q` or `p < 1 < q`): neither; on each piece the test
//!   `F = r − R(W)` (`r = N_p(|u|, |v|)`, profile `R(W) = (1 − W^q)^(1/q)`,
//!   inside iff `F ≤ 0`) is a difference of convex functions `g − h`
//!   ([`Scaled::dc`]): tangents of `g` less the chord of `h` bound it below,
//!   the chord of `g` less tangents of `h` above, and monotone slopes bound
//!   `F'`; a subdivision rules pieces out or proves `F` monotone
//!   ([`Scaled::first_root_mixed`]), and the crossing is bracketed and
//!   refined on `G − 1`, which stays well scaled where `F` is not (near
//!   `W = 1` for `q > 1`, `R` is steep in `W`: its rounding there amounts
//!   to moving the point by a few ulps).
//! - A piece on which `|u|, |v|, |w|` all grow or all shrink has `G`
//!   monotone: settled by its end values.
//!
//! Soundness: in exact arithmetic no first crossing is skipped, for any
//! exponents (the arguments need only the sign of `p − 1` and `q − 1`);
//! in floating point, a root is ruled out only by a bound exceeding the
//! rounding margin, so what can be lost is a pair of crossings within
//! about 1e-14 (in `G`) of a tangency. Slopes that are infinite at the
//! piece ends (`|s|^p` with `p < 1` at `s = 0`) are one-sided and treated
//! as carrying no information. Crossings are refined by safeguarded Newton
//! on `G` to a bracket of a few ulps whose far end is reported (so that a
//! search from just past it finds the next root); shadow rays stop at the
//! first bracket. A ray that only touches within rounding is reported as
//! touching; one the bounds cannot settle after 2⁻³⁰ of a mixed piece
//! likewise (as the interval search did at 2⁻²⁴), and an exact touch
//! in the convex search after [`MAX_CONVEX_STEPS`] probes as unresolved.
//! The previous interval search ([`interval_search`](crate::math::interval_search))
//! is kept as the tests' reference.
//!
//! Normal: the analytic gradient of `G`, with `∂N_p/∂s = sign(s) (|s|/N)^(p−1)`
//! (ratios at most 1, so no overflow away from the creases). At creases
//! (a coordinate 0 with an exponent above 2, where the power is singular,
//! and the poles) the infinite or 0/0 components are resolved by
//! [`unit_or`]: the normal is always finite and unit.
//!
//! (u, v): of the direction from the centre, as the sphere: `u` around +Y
//! from atan2(x, z), `v` from 0 at the −Y pole to 1 at the +Y pole.

use super::implicit::unit_or;
use super::{Candidate, Shape};
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::elementary::atan2;
#[cfg(test)]
use crate::math::expr::{Number, Slope};
use crate::math::interval_search::{bracket_tol, refine_bracket, Root, RootKind};
#[cfg(test)]
use crate::math::interval_search::{first_root, AlongRay, Enclosure};
#[cfg(test)]
use crate::math::Interval;
use crate::math::{max_abs, Vec2, Vec3, ERROR_SCALE};
use std::f64::consts::PI;

/// Relative widening of the box the ray is clipped to.
const CLIP_PAD: f64 = 1e-6;

/// Relative widening (narrowing) of the squared radii of the outer (inner)
/// ball: twice the box's pad in radius, far above the rounding of a point
/// on the ray (a few ulps of its distance, in these units) for rays from up
/// to about 1e9 radii away.
const BALL_PAD: f64 = 4e-6;

/// A superellipsoid with radii `a, b, c` along x, y, z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Superquadric {
    radii: Vec3,
    /// `1 / radii`: the scaling of every ray, by multiplications.
    inv_radii: Vec3,
    /// `p = 2/e2`, the power across x and z, and `q = 2/e1`, the power
    /// between the xz "radius" and y.
    powers: [NormPower; 2],
    /// The squared radius of a ball (in scaled space) holding the shape,
    /// widened for rounding, when it is smaller than the box's corners
    /// (see [`outer_ball`]); infinite otherwise.
    ball2: f64,
    /// The squared radius of a ball inside the shape ([`inner_ball`]).
    core2: f64,
}

/// The squared radius of a ball about the centre, in scaled space, inside
/// the shape: `N_p(s, t) ≤ C_p·|(s, t)|` with `C_p = 2^(1/p − 1/2)` for
/// `p < 2` and 1 for `p ≥ 2` (the largest ratio of a p-norm to the
/// Euclidean one in the plane), so `G ≤ C_p·C_q·|(u, v, w)|` and the ball of
/// radius `1/(C_p C_q)` lies in `G ≤ 1`. Narrowed by [`BALL_PAD`].
fn inner_ball(p: f64, q: f64) -> f64 {
    let c = |x: f64| if x < 2.0 { (1.0 / x - 0.5).exp2() } else { 1.0 };
    (1.0 / (c(p) * c(q))).powi(2) * (1.0 - BALL_PAD)
}

/// The squared radius of a ball about the centre, in scaled space, that
/// holds the shape: `N_p(s, t) ≥ c_p·|(s, t)|` with `c_p = 1` for `p ≤ 2`
/// and `2^(1/p − 1/2)` for `p > 2` (the least ratio of a p-norm to the
/// Euclidean one in the plane), and `N_q` grows with each argument, so
/// `G ≥ c_p·c_q·|(u, v, w)|` and `G ≤ 1` lies within `1/(c_p c_q)`. Widened
/// by [`BALL_PAD`]; infinite when the ball reaches past the box's corners
/// (√3).
fn outer_ball(p: f64, q: f64) -> f64 {
    let c = |x: f64| if x > 2.0 { (1.0 / x - 0.5).exp2() } else { 1.0 };
    let r2 = (1.0 / (c(p) * c(q))).powi(2) * (1.0 + BALL_PAD);
    if r2 < 3.0 {
        r2
    } else {
        f64::INFINITY
    }
}

impl Superquadric {
    /// Barr's superellipsoid, +Y polar axis:
    /// (|x/a|^(2/e2) + |z/c|^(2/e2))^(e2/e1) + |y/b|^(2/e1) = 1.
    /// radii > 0, exponents in (0, 4] (the caller checks > 0; document behaviour above 4)
    ///
    /// Above 4 the shape is ever more star-like and the method stays sound
    /// (nothing in it depends on the exponent's range); the powers `2/e`
    /// approach 0 and the arms become needles thinner than the search's
    /// resolution (2⁻²⁴ of the ray's path through the box) near their tips,
    /// where hits may then be reported as touching or missed.
    pub fn new(radii: Vec3, exponents: [f64; 2]) -> Superquadric {
        debug_assert!(radii.cmpgt(Vec3::ZERO).all() && exponents.iter().all(|&e| e > 0.0));
        let (p, q) = (2.0 / exponents[1], 2.0 / exponents[0]);
        Superquadric {
            radii,
            inv_radii: radii.recip(),
            powers: [NormPower::new(p), NormPower::new(q)],
            ball2: outer_ball(p, q),
            core2: inner_ball(p, q),
        }
    }

    /// `(p, q)`.
    fn exponent_powers(&self) -> (f64, f64) {
        (self.powers[0].p, self.powers[1].p)
    }

    /// `G` at `pos` (1 on the surface, < 1 inside).
    #[cfg(test)]
    fn level(&self, pos: Vec3) -> f64 {
        let s = pos / self.radii;
        let (p, q) = self.exponent_powers();
        norm(norm(s.x, s.z, p), s.y, q)
    }

    /// `G` and its gradient at `pos`.
    fn level_and_gradient(&self, pos: Vec3) -> (f64, Vec3) {
        let s = pos / self.radii;
        let (p, q) = self.exponent_powers();
        let r = norm(s.x, s.z, p);
        let g = norm(r, s.y, q);
        let dg_dr = partial(r, g, q);
        let d = Vec3::new(
            dg_dr * partial(s.x, r, p),
            partial(s.y, g, q),
            dg_dr * partial(s.z, r, p),
        );
        (g, d / self.radii)
    }

    fn clip(&self, ray: &Ray) -> Option<(f64, f64)> {
        let half = self.radii * (1.0 + CLIP_PAD);
        let inv = ray.dir.recip();
        let (mut ta, mut tb) = (ray.t_min, ray.t_max);
        for k in 0..3 {
            let (lo, hi) = if inv[k] < 0.0 {
                (half[k], -half[k])
            } else {
                (-half[k], half[k])
            };
            let near = (lo - ray.origin[k]) * inv[k];
            let far = (hi - ray.origin[k]) * inv[k];
            if near > ta {
                ta = near;
            }
            if far < tb {
                tb = far;
            }
        }
        (ta < tb && tb.is_finite()).then_some((ta, tb))
    }

    /// The first root on the ray; with `any`, only whether there is one:
    /// a crossing is then reported at the middle of its first bracket,
    /// unrefined (shadow rays need no more).
    fn closest_root(&self, ray: &Ray, any: bool) -> Option<Root> {
        // Often a ray just mapped into object space: see `Ray::read_fields`.
        let ray = &ray.read_fields();
        let (ta, tb) = self.clip(ray)?;
        let s = Scaled::new(self, ray.origin * self.inv_radii, ray.dir * self.inv_radii, any);
        if s.misses_ball(ta, tb, self.ball2) {
            return None;
        }
        if any && s.enters_core(ta, tb, self.ball2.min(3.0), self.core2) {
            return Some(Root {
                t: ta + 0.5 * (tb - ta),
                width: tb - ta,
                kind: RootKind::Crossing,
            });
        }
        let (p, q) = self.exponent_powers();
        let root = if p >= 1.0 && q >= 1.0 {
            let h = LevelAlong {
                s: &s,
                sign: None,
                flip: false,
            };
            first_root_convex(&h, ta, tb, ray.t_min, any)
        } else {
            self.first_root_by_octant(&s, ray, ta, tb)
        };
        root.filter(|r| ray.accepts(r.t))
    }

    /// Exponents not both ≤ 2: the segment split where it crosses the
    /// coordinate planes, each piece searched in order.
    fn first_root_by_octant(&self, s: &Scaled, ray: &Ray, ta: f64, tb: f64) -> Option<Root> {
        // The crossings, sorted in place: a fixed array, no allocation.
        let mut cuts = [ta, tb, tb, tb, tb];
        let mut n = 1;
        for k in 0..3 {
            if s.d[k] != 0.0 {
                let t = -s.o[k] / s.d[k];
                if t > ta && t < tb {
                    cuts[n] = t;
                    n += 1;
                }
            }
        }
        cuts[1..n].sort_unstable_by(f64::total_cmp);
        cuts[n] = tb;
        let (p, q) = self.exponent_powers();
        let concave = p <= 1.0 && q <= 1.0;
        for i in 0..n {
            let (a, b) = (cuts[i], cuts[i + 1]);
            if a >= b {
                continue;
            }
            let mid = s.o + (a + 0.5 * (b - a)) * s.d;
            let sign = Vec3::select(mid.cmpge(Vec3::ZERO), Vec3::ONE, -Vec3::ONE);
            let rate = s.d * sign;
            let found = if !(rate.cmpgt(Vec3::ZERO).any() && rate.cmplt(Vec3::ZERO).any()) {
                // |u|, |v|, |w| all grow or all shrink: G is monotone.
                let f = LevelAlong {
                    s,
                    sign: Some(sign),
                    flip: false,
                };
                resolve_monotone(&f, a, b, ray.t_min, s.any)
            } else if concave {
                let h = LevelAlong {
                    s,
                    sign: Some(sign),
                    flip: true,
                };
                first_root_convex(&h, a, b, ray.t_min, s.any)
            } else {
                s.first_root_mixed(a, b, sign, ray.t_min)
            };
            if found.is_some() {
                return found;
            }
        }
        None
    }
}

/// `(|s|^p + |t|^p)^(1/p)`, as `m (1 + (n/m)^p)^(1/p)` with `m = max(|s|,
/// |t|)`, `n = min`: the larger term is 1, so nothing overflows and the
/// result keeps the larger magnitude's precision.
#[inline]
fn norm(s: f64, t: f64, p: f64) -> f64 {
    let (a, b) = (s.abs(), t.abs());
    let (m, n) = if a >= b { (a, b) } else { (b, a) };
    if m == 0.0 {
        return 0.0;
    }
    // (`pow_pos` of `n/m = 0` is 0: `exp(−∞)`.)
    m * pow_pos(1.0 + pow_pos(n / m, p), 1.0 / p)
}

/// `∂N_p/∂s = sign(s) (|s|/N)^(p−1)` for `N = N_p(s, ·)`; the ratio is
/// taken as 0 where `N = 0`.
#[inline]
fn partial(s: f64, n: f64, p: f64) -> f64 {
    let ratio = if n > 0.0 { s.abs() / n } else { 0.0 };
    let e = p - 1.0;
    // `ratio^e` as `powf` has it at 0 and for `e = 0`.
    let power = if e == 0.0 {
        1.0
    } else if ratio == 0.0 {
        if e > 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    } else {
        pow_pos(ratio, e)
    };
    power.copysign(s)
}

/// Most probes of the convex search on one segment (each one evaluation of
/// `G` and its slope); far more than a hit or a near miss needs (Newton's
/// quadratic convergence, or a tangent bound), so only an exact touch runs
/// into it, and is then reported as unresolved at the nearest point in doubt.
const MAX_CONVEX_STEPS: u32 = 96;

/// A tangent lower bound must exceed this to rule out a root: `G` near 1 is
/// computed to a few ulps, so smaller bounds are rounding noise.
const BOUND_MARGIN: f64 = 64.0 * f64::EPSILON;

/// `x^y` for `x > 0` as `exp(y ln x)`: half the cost of `powf`. The
/// relative error is `|y ln x|` ulps of the logarithm's, so a few ulps
/// where the result matters (`(n/m)^p` next to 1 in [`norm`], and `|p ln|`
/// of order 1), and `(1 + ρ)^(1/p)` has `|ln| < 0.7`.
#[inline]
fn pow_pos(x: f64, y: f64) -> f64 {
    (y * x.ln()).exp()
}

/// The power of a p-norm and what [`norm_slope`] needs of it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct NormPower {
    p: f64,
    /// `1/p`, kept: a division less per evaluation.
    inv: f64,
    /// [`negligible_ratio`] of `p`.
    tiny: f64,
}

impl NormPower {
    fn new(p: f64) -> NormPower {
        NormPower {
            p,
            inv: 1.0 / p,
            tiny: negligible_ratio(p),
        }
    }
}

/// A magnitude `≥ 0` along the ray: its value, its logarithm (`−∞` at 0)
/// and its derivative (one-sided at 0, see [`norm_slope`]).
type Magnitude = (f64, f64, f64);

/// `N_p(a, b)` for magnitudes `a, b ≥ 0`, as a [`Magnitude`]: the value, its
/// logarithm and its derivative along the ray from the magnitudes'
/// derivatives, one-sided where a magnitude is 0: the caller makes `a`'s
/// derivative the one on the side it looks at (≥ 0 on the side where `a`
/// grows from 0, ≤ 0 where it shrinks to 0), and the result is the
/// derivative on that side (±∞ for `p < 1`, whose power has a vertical
/// tangent at 0). Scalars only: no allocation.
///
/// The ratio's logarithm is `ln n − ln m`, from logarithms the caller takes
/// of all three coordinates side by side, and `ln N = ln m + ln(1 + ρ)/p`
/// comes without a further call: a chain of three calls (`exp`, `ln`,
/// `exp`) per norm where `ln(n/m)` made it four, after a division. The
/// difference of logarithms is off by a few ulps of the larger `|ln|`, and
/// enters `ln N` damped by `ρ/(1 + ρ) ≤ 1/2`; where a magnitude is small
/// enough for its `|ln|` to matter, `ρ` is small with it (or the norm's
/// share of `G` is): `G` stays within a few ulps, as before.
#[inline]
fn norm_slope(a: Magnitude, b: Magnitude, power: NormPower) -> Magnitude {
    let (m, n) = if a.0 >= b.0 { (a, b) } else { (b, a) };
    match norm_slope_without_powers(a.0, a.2, b.0, b.2, power.p, power.tiny) {
        // The result is `m` (0 when `m` is, with `ln m = −∞`).
        Ok((v, s)) => (v, m.1, s),
        Err(parts) => {
            let rho = (power.p * (n.1 - m.1)).exp();
            let ln_k = power.inv * (1.0 + rho).ln();
            let (v, s) = parts.finish(rho, ln_k.exp());
            (v, m.1 + ln_k, s)
        }
    }
}

/// The larger magnitude `m` and the smaller `n` of [`norm_slope`], with
/// their derivatives, where the powers are needed.
#[derive(Clone, Copy)]
struct NormParts {
    m: f64,
    dm: f64,
    n: f64,
    dn: f64,
}

impl NormParts {
    /// `N = m k` with `k = (1 + ρ)^(1/p)`, `ρ = (n/m)^p ≤ 1`; then
    /// `∂N/∂m = (m/N)^(p−1) = k/(1 + ρ)`, `∂N/∂n = (n/N)^(p−1) = ρ k m/(n (1 + ρ))`:
    /// no further powers.
    #[inline]
    fn finish(self, rho: f64, k: f64) -> (f64, f64) {
        let dk = k / (1.0 + rho);
        (self.m * k, dk * self.dm + dk * rho * (self.m / self.n) * self.dn)
    }
}

/// [`norm_slope`] where no power is needed (a magnitude 0, or the smaller
/// negligible), else the parts the powers need.
#[inline]
fn norm_slope_without_powers(a: f64, da: f64, b: f64, db: f64, p: f64, tiny: f64) -> Result<(f64, f64), NormParts> {
    let (m, dm, n, dn) = if a >= b { (a, da, b, db) } else { (b, db, a, da) };
    if m == 0.0 {
        // Both zero: N grows like |t| N_p(da, db) (homogeneity).
        let s = norm(da, db, p);
        return Ok((0.0, if da + db < 0.0 { -s } else { s }));
    }
    if n == 0.0 {
        // ∂N/∂n = (n/N)^(p−1): 0 for p > 1, 1 for p = 1, ∞ for p < 1.
        let dn_term = if dn == 0.0 || p > 1.0 {
            0.0
        } else if p == 1.0 {
            dn
        } else {
            f64::INFINITY.copysign(dn)
        };
        return Ok((m, dm + dn_term));
    }
    if n < tiny * m {
        // ρ and ∂N/∂n ≤ (n/m)^(p−1) below 2⁻⁵⁴: N = m to rounding.
        return Ok((m, dm));
    }
    Err(NormParts { m, dm, n, dn })
}

/// The ratio `n/m` below which `(n/m)^(p−1) < 2⁻⁵⁴` (and so `(n/m)^p`):
/// then `N_p(m, n) = m` in doubles, and its slope in `n` is negligible
/// (for `p > 1`; 0 otherwise): large exponents (near-box shapes) skip most
/// powers.
fn negligible_ratio(p: f64) -> f64 {
    if p > 1.0 {
        (-54.0 * std::f64::consts::LN_2 / (p - 1.0)).exp()
    } else {
        0.0
    }
}

/// The ray in the superquadric's scaled space (unit radii; `t` unchanged),
/// with `G` and its derivative along it.
struct Scaled {
    o: Vec3,
    d: Vec3,
    /// The powers across x and z (`p`) and between their norm and y (`q`).
    xz: NormPower,
    y: NormPower,
    /// Only whether there is a root (see [`Superquadric::closest_root`]).
    any: bool,
}

impl Scaled {
    /// The ray `(o, d)`, already in scaled space, for `shape`.
    fn new(shape: &Superquadric, o: Vec3, d: Vec3, any: bool) -> Scaled {
        Scaled {
            o,
            d,
            xz: shape.powers[0],
            y: shape.powers[1],
            any,
        }
    }

    /// Whether the segment `[ta, tb]` stays outside the ball `|x|² ≤ r2`
    /// (in scaled space): its nearest point to the centre, at the clamped
    /// vertex of the convex `|o + t·d|²`, is outside by more than the
    /// rounding of these few operations (covered by `r2`'s widening).
    #[inline]
    fn misses_ball(&self, ta: f64, tb: f64, r2: f64) -> bool {
        r2.is_finite() && self.nearest_to_centre(ta, tb) > r2
    }

    /// The least `|o + t·d|²` over `[ta, tb]`: at the clamped vertex of
    /// the convex quadratic.
    #[inline]
    fn nearest_to_centre(&self, ta: f64, tb: f64) -> f64 {
        let dd = self.d.dot(self.d);
        let t = if dd > 0.0 {
            (-self.o.dot(self.d) / dd).clamp(ta, tb)
        } else {
            ta
        };
        (self.o + t * self.d).length_squared()
    }

    /// Whether the segment `[ta, tb]` starts outside the shape (beyond
    /// `outer2`, the outer ball or the box's corner sphere) and reaches the
    /// ball `|x|² < core2` inside it: then it crosses the surface between,
    /// strictly after `ta` and before `tb`. What a shadow ray needs to know.
    #[inline]
    fn enters_core(&self, ta: f64, tb: f64, outer2: f64, core2: f64) -> bool {
        (self.o + ta * self.d).length_squared() > outer2 * (1.0 + BALL_PAD) && self.nearest_to_centre(ta, tb) < core2
    }

    /// `G` and its derivative at `t`, the magnitudes `|u|, |v|, |w|` taken
    /// as `sign · coordinate` (clamped at 0), so the derivative is the
    /// one-sided one on the side where the coordinates have these signs.
    #[inline]
    fn eval(&self, t: f64, sign: Vec3) -> (f64, f64) {
        let c = ((self.o + t * self.d) * sign).max(Vec3::ZERO);
        let dc = self.d * sign;
        let (lx, lz, ly) = (c.x.ln(), c.z.ln(), c.y.ln());
        let r = norm_slope((c.x, lx, dc.x), (c.z, lz, dc.z), self.xz);
        let (g, _, dg) = norm_slope(r, (c.y, ly, dc.y), self.y);
        (g, dg)
    }

    /// [`Scaled::eval`] at two points at once, each step for both before
    /// the next, so that the two chains of calls overlap: the same values.
    /// (One generic body for both, over `[f64; N]`, was 8 % slower on the
    /// superquadrics scene.)
    #[inline]
    fn eval2(&self, t: [f64; 2], sign: [Vec3; 2]) -> [(f64, f64); 2] {
        let c = [0, 1].map(|i| ((self.o + t[i] * self.d) * sign[i]).max(Vec3::ZERO));
        let dc = [0, 1].map(|i| self.d * sign[i]);
        let ln = c.map(|c| (c.x.ln(), c.z.ln(), c.y.ln()));
        let r = [0, 1].map(|i| norm_slope((c[i].x, ln[i].0, dc[i].x), (c[i].z, ln[i].1, dc[i].z), self.xz));
        [0, 1].map(|i| {
            let (g, _, dg) = norm_slope(r[i], (c[i].y, ln[i].2, dc[i].y), self.y);
            (g, dg)
        })
    }

    /// The magnitudes' signs at `t` for the right derivative: from the
    /// point, or from the direction where a coordinate is 0.
    #[inline]
    fn right_sign(&self, t: f64) -> Vec3 {
        let c = self.o + t * self.d;
        let side = |c: f64, d: f64| if c > 0.0 || (c == 0.0 && d >= 0.0) { 1.0 } else { -1.0 };
        Vec3::new(side(c.x, self.d.x), side(c.y, self.d.y), side(c.z, self.d.z))
    }

    /// `G` and its right derivative at `t` (the magnitudes' signs from
    /// [`Scaled::right_sign`]): a subgradient where `G` is convex.
    #[inline]
    fn eval_right(&self, t: f64) -> (f64, f64) {
        self.eval(t, self.right_sign(t))
    }
}

/// A function along the ray and its slope, at one point or at two at
/// once (where that saves time, as [`Scaled::eval2`]; the same values).
trait AlongFn {
    fn at(&self, t: f64) -> (f64, f64);

    #[inline]
    fn at2(&self, a: f64, b: f64) -> [(f64, f64); 2] {
        [self.at(a), self.at(b)]
    }
}

impl<F: Fn(f64) -> (f64, f64)> AlongFn for F {
    #[inline]
    fn at(&self, t: f64) -> (f64, f64) {
        self(t)
    }
}

/// `G − 1` along the ray (`1 − G` when `flip`: concave pieces), with the
/// magnitudes' signs `sign`, or for `None` the right derivative's.
struct LevelAlong<'a> {
    s: &'a Scaled,
    sign: Option<Vec3>,
    flip: bool,
}

impl LevelAlong<'_> {
    #[inline]
    fn shift(&self, (g, dg): (f64, f64)) -> (f64, f64) {
        if self.flip {
            (1.0 - g, -dg)
        } else {
            (g - 1.0, dg)
        }
    }
}

impl AlongFn for LevelAlong<'_> {
    #[inline]
    fn at(&self, t: f64) -> (f64, f64) {
        self.shift(match self.sign {
            Some(sign) => self.s.eval(t, sign),
            None => self.s.eval_right(t),
        })
    }

    #[inline]
    fn at2(&self, a: f64, b: f64) -> [(f64, f64); 2] {
        let sign = match self.sign {
            Some(sign) => [sign; 2],
            None => [self.s.right_sign(a), self.s.right_sign(b)],
        };
        self.s.eval2([a, b], sign).map(|v| self.shift(v))
    }
}

/// The first root in `[a, b]` (a zero at `a` only when `a > t_min`) of a
/// function `h` that is convex on `[a, b]`; `h(t)` returns its value and a
/// slope that is a subgradient there (at `a` and `b`, the one-sided
/// derivatives from inside; `−∞` at `a` or `+∞` at `b` are allowed and
/// mean "no information").
///
/// Why no root is skipped: every tangent `h(x) + s (t − x)` lies below `h`.
/// With `h(a) < 0` the sublevel set `{h ≤ 0}` is an interval holding `a`,
/// so a root exists iff `h(b) > 0` and is bracketed by `[a, b]`; likewise
/// with `h(a) > 0 ≥ h(b)`. With both ends positive the roots are zero or
/// two, and the search keeps `[l, r]` such that none lies before `l` or
/// (for the first) after `r`: a probe `x` with `h(x) > 0` and slope `< 0`
/// has its tangent positive on `[l, x]`, so `l = x`; with slope `≥ 0`,
/// positive on `[x, r]`, so `r = x`; `h(x) ≤ 0` brackets the first root
/// in `(l, x]`. The probe is the Newton point from `l` (the tangent's
/// zero: no root before it, so it never overshoots the first root, and
/// converges to it quadratically), or the midpoint when the slope at `l`
/// is infinite. The segment is ruled out when the tangents at `l` and `r`
/// stay above [`BOUND_MARGIN`] (their crossing is a lower bound of `h`).
fn first_root_convex<H: AlongFn>(h: &H, a: f64, b: f64, t_min: f64, any: bool) -> Option<Root> {
    let [(mut ha, sa), (hb, sb)] = h.at2(a, b);
    if ha == 0.0 {
        if a > t_min {
            return Some(Root::exact(a));
        }
        // The surface the ray leaves: the next root is the other crossing,
        // if `h` goes negative right after `a`.
        if sa >= 0.0 || sa.is_nan() {
            return None;
        }
        ha = -f64::MIN_POSITIVE;
    }
    if ha < 0.0 || hb < 0.0 {
        return if ha < 0.0 && hb < 0.0 {
            None
        } else if hb == 0.0 {
            Some(Root::exact(b))
        } else {
            Some(refine(h, (a, ha, sa), (b, hb, sb), any))
        };
    }
    // Both ends positive (`h(b)` maybe 0: then `b` is a root after all
    // unless an earlier one is found).
    let at_b = || (hb == 0.0).then(|| Root::exact(b));
    let (mut l, mut hl, mut sl) = (a, ha, sa);
    let (mut r, mut hr, mut sr) = (b, hb, sb);
    for _ in 0..MAX_CONVEX_STEPS {
        // A NaN slope (which the evaluation does not return: G > 0 inside a
        // segment) would carry no information, as an infinite one.
        if sl.is_nan() {
            sl = f64::NEG_INFINITY;
        }
        if sr.is_nan() {
            sr = f64::INFINITY;
        }
        if sl >= 0.0 || sr <= 0.0 || tangent_bound(l, hl, sl, r, hr, sr) > BOUND_MARGIN {
            return if r == b { at_b() } else { None };
        }
        let tol = bracket_tol(l, r);
        if r - l <= 4.0 * tol {
            // A touch (or a miss by less than rounding) within a few ulps.
            return (l > t_min).then_some(Root {
                t: l + 0.5 * (r - l),
                width: r - l,
                kind: RootKind::Touching,
            });
        }
        let newton = l - hl / sl;
        if newton >= r {
            // The tangent at l is positive on [l, r).
            return if r == b { at_b() } else { None };
        }
        // Any probe inside (l, r) keeps the invariant; Newton's point (at
        // least a couple of ulps on, so that a simple root is stepped across
        // rather than crept up to) converges fastest, the midpoint serves
        // when the slope at l is infinite.
        let x = if newton > l {
            newton.max(l + tol)
        } else {
            l + 0.5 * (r - l)
        };
        let (hx, sx) = h.at(x);
        if hx <= 0.0 {
            if hx == 0.0 {
                return Some(Root::exact(x));
            }
            if x - l <= 4.0 * tol {
                return Some(Root {
                    t: x,
                    width: x - l,
                    kind: RootKind::Crossing,
                });
            }
            return Some(refine(h, (l, hl, sl), (x, hx, sx), any));
        }
        if sx < 0.0 {
            (l, hl, sl) = (x, hx, sx);
        } else if sx >= 0.0 {
            (r, hr, sr) = (x, hx, sx);
        } else {
            return Some(Root {
                t: x,
                width: r - l,
                kind: RootKind::Unresolved,
            });
        }
    }
    Some(Root {
        t: l,
        width: r - l,
        kind: RootKind::Unresolved,
    })
}

/// A lower bound of a convex function on `[l, r]` from its tangents at the
/// ends (`sl < 0 < sr`; an infinite one is vertical and says nothing).
#[inline]
fn tangent_bound(l: f64, hl: f64, sl: f64, r: f64, hr: f64, sr: f64) -> f64 {
    match (sl.is_finite(), sr.is_finite()) {
        (true, true) => {
            // Where the two tangents cross (inside [l, r] since sl < 0 < sr
            // and both ends positive), less a rounding slack.
            let x = ((hr - hl + sl * l - sr * r) / (sl - sr)).clamp(l, r);
            (hl + sl * (x - l)).max(hr + sr * (x - r))
        }
        (true, false) => hl + sl * (r - l),
        (false, true) => hr + sr * (l - r),
        (false, false) => f64::NEG_INFINITY,
    }
}

/// Shrinks the bracket `[lo, hi]` (`f(lo)`, `f(hi)` of opposite signs,
/// with the slopes there) to a few ulps by [`refine_bracket`]; the root is
/// the bracket's far end. Shadow rays (`any`) take the bracket as it is.
///
/// The first probe is Newton's point from an end whose value is nearly 0
/// next to the other's (a crossing within rounding of an end: one probe
/// a couple of ulps inside settles it), else the clamped secant point,
/// which also serves where a Newton step leaves the bracket.
fn refine<H: AlongFn>(f: &H, (lo, f_lo, s_lo): (f64, f64, f64), (hi, f_hi, s_hi): (f64, f64, f64), any: bool) -> Root {
    if any {
        return Root {
            t: lo + 0.5 * (hi - lo),
            width: hi - lo,
            kind: RootKind::Crossing,
        };
    }
    // The secant point of the bracket, kept off its ends by 1/16 of its
    // width so that a bracket shrinks by at least that much per step even
    // where false position would stall (on a convex stretch).
    let inside = |lo: f64, f_lo: f64, hi: f64, f_hi: f64| {
        let w = hi - lo;
        let s = lo - f_lo * w / (f_hi - f_lo);
        if s.is_finite() {
            s.clamp(lo + w / 16.0, hi - w / 16.0)
        } else {
            lo + 0.5 * w
        }
    };
    let (end, f_end, s_end, f_other) = if f_lo.abs() <= f_hi.abs() {
        (lo, f_lo, s_lo, f_hi)
    } else {
        (hi, f_hi, s_hi, f_lo)
    };
    // A slope that is large at the end and falls off (a rounded edge) makes
    // Newton's point from there creep; only a value already next to 0 is
    // trusted to mean the crossing is that close.
    let start = if f_end.abs() < 1e-6 * f_other.abs() {
        let newton = end - f_end / s_end;
        let tol = bracket_tol(lo, hi);
        let newton = if (newton - end).abs() >= tol {
            newton
        } else if end == lo {
            lo + tol
        } else {
            hi - tol
        };
        if newton > lo && newton < hi {
            newton
        } else {
            inside(lo, f_lo, hi, f_hi)
        }
    } else {
        inside(lo, f_lo, hi, f_hi)
    };
    refine_bracket(|t| f.at(t), lo, f_lo, hi, f_hi, start, inside)
}

/// Most halvings of a mixed piece (as the interval search's 2⁻²⁴ of the
/// segment, a little deeper since a piece is shorter).
const MAX_MIXED_DEPTH: usize = 30;

/// The inside–outside test split as a difference of convex functions of
/// `t`, `F = g − h` (`F ≤ 0` inside, with `G`'s sign for `W ≤ 1`), and
/// their slopes; `err` bounds the rounding of `g` and `h`.
#[derive(Clone, Copy, Debug)]
struct Dc {
    t: f64,
    g: f64,
    dg: f64,
    h: f64,
    dh: f64,
    err: f64,
}

impl Scaled {
    /// The DC split on a piece of mixed exponents, with the magnitudes'
    /// signs of the piece: `r = N_p(|u|, |v|)`, `R(W) = (1 − W^q)^(1/q)`
    /// (the profile: inside iff `r ≤ R(W)`), `F = r − R(W)`.
    /// For `p > 1 > q`, `r` is convex (a norm of an affine function) and
    /// `R` convex and decreasing (the q-"ball" bows in), so `g = r`,
    /// `h = R(W)`; for `p < 1 < q`, `r` is concave (reverse Minkowski) and
    /// `R` concave, so `g = −R(W)`, `h = −r`.
    fn dc(&self, t: f64, sign: Vec3) -> Dc {
        let c = ((self.o + t * self.d) * sign).max(Vec3::ZERO);
        let dc = self.d * sign;
        let (w, dw, q) = (c.y.min(1.0), dc.y, self.y.p);
        // The three logarithms side by side, then two independent chains.
        let (lx, lz, lw) = (c.x.ln(), c.z.ln(), w.ln());
        let (r, _, dr) = norm_slope((c.x, lx, dc.x), (c.z, lz, dc.z), self.xz);
        let wq = if w > 0.0 { (q * lw).exp() } else { 0.0 };
        let rest = 1.0 - wq;
        let big_r = if rest > 0.0 { pow_pos(rest, self.y.inv) } else { 0.0 };
        // dR/dW = −(W/R)^(q−1) = −(W^q/W)(R/R^q): no further power; at the
        // ends of the profile 0 or −∞ (one-sided, as in `norm_slope`).
        let steep = if w > 0.0 && big_r > 0.0 {
            (wq / w) * (big_r / rest)
        } else if (w == 0.0) == (q < 1.0) {
            f64::INFINITY
        } else {
            0.0
        };
        let dbig_r = if dw == 0.0 { 0.0 } else { -steep * dw };
        // Rounding: a few ulps of each. Where the profile is flat in r (near
        // W = 1 for q > 1, R' → −∞) the cancellation in 1 − W^q makes R's
        // forward error large, but it is that of moving W by a few ulps:
        // the data is exact for a point within a few ulps of t, so it is
        // left out (a forward bound is infinite at W = 1, where every piece
        // through a flat face's edge starts, and nothing could be ruled out).
        let err = 16.0 * f64::EPSILON * (1.0 + r + big_r);
        if self.xz.p > 1.0 {
            Dc {
                t,
                g: r,
                dg: dr,
                h: big_r,
                dh: dbig_r,
                err,
            }
        } else {
            Dc {
                t,
                g: -big_r,
                dg: -dbig_r,
                h: -r,
                dh: -dr,
                err,
            }
        }
    }

    /// The first root on a piece `[a, b]` inside one octant (magnitudes'
    /// signs `sign`) for mixed exponents, by subdivision on the DC split:
    /// over `[l, r]`, `g` lies above its tangents at both ends and `h`
    /// below its chord, so `F ≥ max(tangents of g) − chord of h`, a convex
    /// broken line whose minimum is at an end or where the tangents cross;
    /// likewise `F ≤ chord of g − max(tangents of h)`. A piece is ruled
    /// out when the lower bound is positive or the upper one negative (by
    /// more than the rounding), settled by its ends when `F' = g' − h'`,
    /// with `g'` and `h'` non-decreasing, is bounded away from 0 by
    /// `g'(l) − h'(r)` or `g'(r) − h'(l)`, else halved, nearest half first.
    /// The bounds are second order in the width, so a crossing is isolated
    /// in a few halvings; the crossing itself is bracketed and refined on
    /// `G − 1` (well scaled, unlike `F` near the flat faces).
    fn first_root_mixed(&self, a: f64, b: f64, sign: Vec3, t_min: f64) -> Option<Root> {
        let gm1 = LevelAlong {
            s: self,
            sign: Some(sign),
            flip: false,
        };
        // Beyond W = 1 the ray is outside (G ≥ W): clip there, so that the
        // profile R is defined. The cut is rounded and a crossing may lie
        // within rounding of it, in the part cut off (an edge of a flat
        // face): the signs of G − 1 at the ends of that part tell.
        let (a0, b0) = (a, b);
        let (mut a, mut b) = (a, b);
        let rate = self.d.y * sign.y;
        if rate != 0.0 {
            let t1 = (sign.y - self.o.y) / self.d.y;
            if rate > 0.0 {
                b = b.min(t1);
            } else {
                a = a.max(t1);
            }
            if a >= b {
                return resolve_monotone(&gm1, a0, b0, t_min, self.any);
            }
        }
        if a > a0 {
            if let Some(root) = resolve_monotone(&gm1, a0, a, t_min, self.any) {
                return Some(root);
            }
        }
        self.search_mixed(a, b, sign, t_min, &gm1).or_else(|| {
            if b < b0 {
                resolve_monotone(&gm1, b, b0, t_min, self.any)
            } else {
                None
            }
        })
    }

    /// The subdivision of [`first_root_mixed`](Self::first_root_mixed) on
    /// `[a, b]` where `W ≤ 1`.
    fn search_mixed<H: AlongFn>(&self, a: f64, b: f64, sign: Vec3, t_min: f64, gm1: &H) -> Option<Root> {
        // Pending far halves: one per level at most, on a fixed array.
        let mut stack = [(self.dc(a, sign), self.dc(b, sign), 0usize); MAX_MIXED_DEPTH + 2];
        let mut len = 1;
        while len > 0 {
            len -= 1;
            let (l, r, depth) = stack[len];
            // Slopes enter the bounds times the width; an infinite one is
            // left out of them (a vertical tangent) and so of the slack.
            let slopes = [l.dg, l.dh, r.dg, r.dh]
                .iter()
                .map(|s| if s.is_finite() { s.abs() } else { 0.0 })
                .sum::<f64>();
            let margin = 4.0 * (l.err + r.err) + 16.0 * f64::EPSILON * (r.t - l.t) * slopes;
            if dc_lower(&l, &r) > margin || dc_upper(&l, &r) < -margin {
                continue;
            }
            // F' lies in [g'(l) − h'(r), g'(r) − h'(l)].
            let (lo, hi) = (l.dg - r.dh, r.dg - l.dh);
            let slack = 64.0 * f64::EPSILON * slopes;
            let m = l.t + 0.5 * (r.t - l.t);
            let found = if lo > slack || hi < -slack {
                resolve_monotone(gm1, l.t, r.t, t_min, self.any)
            } else if depth >= MAX_MIXED_DEPTH || m <= l.t || m >= r.t {
                resolve_bottom(gm1, l.t, r.t, t_min, self.any)
            } else {
                let mid = self.dc(m, sign);
                stack[len] = (mid, r, depth + 1);
                stack[len + 1] = (l, mid, depth + 1);
                len += 2;
                continue;
            };
            if found.is_some() {
                return found;
            }
        }
        None
    }
}

/// A lower bound of `F = g − h` on `[l, r]` (`g`, `h` convex): the
/// tangents of `g` at the ends (an infinite one is vertical: left out)
/// less the chord of `h`, at the ends and where the tangents cross.
fn dc_lower(l: &Dc, r: &Dc) -> f64 {
    let w = r.t - l.t;
    let chord = |x: f64| l.h + (r.h - l.h) * ((x - l.t) / w);
    let tl = |x: f64| {
        if l.dg.is_finite() {
            l.g + l.dg * (x - l.t)
        } else {
            f64::NEG_INFINITY
        }
    };
    let tr = |x: f64| {
        if r.dg.is_finite() {
            r.g + r.dg * (x - r.t)
        } else {
            f64::NEG_INFINITY
        }
    };
    let at = |x: f64| tl(x).max(tr(x)) - chord(x);
    let mut low = at(l.t).min(at(r.t));
    if l.dg.is_finite() && r.dg.is_finite() && l.dg < r.dg {
        let x = ((r.g - l.g + l.dg * l.t - r.dg * r.t) / (l.dg - r.dg)).clamp(l.t, r.t);
        low = low.min(at(x));
    }
    low
}

/// An upper bound of `F = g − h` on `[l, r]`: the chord of `g` less the
/// tangents of `h`, at the ends and where those cross.
fn dc_upper(l: &Dc, r: &Dc) -> f64 {
    let w = r.t - l.t;
    let chord = |x: f64| l.g + (r.g - l.g) * ((x - l.t) / w);
    let tl = |x: f64| {
        if l.dh.is_finite() {
            l.h + l.dh * (x - l.t)
        } else {
            f64::NEG_INFINITY
        }
    };
    let tr = |x: f64| {
        if r.dh.is_finite() {
            r.h + r.dh * (x - r.t)
        } else {
            f64::NEG_INFINITY
        }
    };
    let at = |x: f64| chord(x) - tl(x).max(tr(x));
    let mut high = at(l.t).max(at(r.t));
    if l.dh.is_finite() && r.dh.is_finite() && l.dh < r.dh {
        let x = ((r.h - l.h + l.dh * l.t - r.dh * r.t) / (l.dh - r.dh)).clamp(l.t, r.t);
        high = high.max(at(x));
    }
    high
}

/// A bottom piece the bounds could not settle: a crossing of `G − 1` at
/// its ends or midpoint, else a touch (as the interval search does).
fn resolve_bottom<H: AlongFn>(f: &H, a: f64, b: f64, t_min: f64, any: bool) -> Option<Root> {
    if let Some(root) = resolve_monotone(f, a, b, t_min, any) {
        return Some(root);
    }
    let m = a + 0.5 * (b - a);
    if let Some(root) = resolve_monotone(f, a, m, t_min, any) {
        return Some(root);
    }
    (a > t_min).then_some(Root {
        t: m,
        width: b - a,
        kind: RootKind::Touching,
    })
}

/// A segment on which `f` is monotone: a root only where the ends' signs
/// differ (or an end is a zero, at `a` only past `t_min`).
fn resolve_monotone<H: AlongFn>(f: &H, a: f64, b: f64, t_min: f64, any: bool) -> Option<Root> {
    let [(fa, sa), (fb, sb)] = f.at2(a, b);
    if fa == 0.0 {
        return (a > t_min).then(|| Root::exact(a));
    }
    if fb == 0.0 {
        return Some(Root::exact(b));
    }
    ((fa < 0.0) != (fb < 0.0)).then(|| refine(f, (a, fa, sa), (b, fb, sb), any))
}

/// `G − 1` along one ray, for the interval search: the previous method,
/// kept as the tests' reference.
#[cfg(test)]
struct Along<'a> {
    shape: &'a Superquadric,
    ray: &'a Ray,
}

#[cfg(test)]
impl AlongRay for Along<'_> {
    fn enclose(&self, ta: f64, tb: f64) -> Enclosure {
        let t = Interval::new(ta, tb);
        let (o, d, r) = (self.ray.origin, self.ray.dir, self.shape.radii);
        let coord = |k: usize| Slope {
            v: Interval::point(o[k]) + t * Interval::point(d[k]),
            d: Interval::point(d[k]),
        };
        let (x, y, z) = (coord(0), coord(1), coord(2));
        let scaled = |c: Slope, k: usize| c.div(Slope::constant(r[k])).abs();
        let (p, q) = self.shape.exponent_powers();
        let xz = scaled(x, 0).powf(p).add(scaled(z, 2).powf(p)).powf(1.0 / p);
        let g = xz.powf(q).add(scaled(y, 1).powf(q)).powf(1.0 / q);
        let slope_sign_known = g.d.lo >= 0.0 || g.d.hi <= 0.0;
        Enclosure {
            value: g.v - Interval::point(1.0),
            monotone: slope_sign_known || magnitudes_move_together([(x.v, d.x), (y.v, d.y), (z.v, d.z)]),
        }
    }

    fn value(&self, t: f64) -> f64 {
        self.shape.level(self.ray.at(t)) - 1.0
    }

    fn value_and_slope(&self, t: f64) -> (f64, f64) {
        let (g, grad) = self.shape.level_and_gradient(self.ray.at(t));
        (g - 1.0, grad.dot(self.ray.dir))
    }
}

#[cfg(test)]
/// True when, over the piece, each coordinate keeps its sign and the
/// magnitudes `|x|, |y|, |z|` all grow or all shrink (a constant one goes
/// either way): then `G`, increasing in each magnitude, is monotone.
fn magnitudes_move_together(axes: [(Interval, f64); 3]) -> bool {
    let (mut grows, mut shrinks) = (false, false);
    for (c, d) in axes {
        if d == 0.0 {
            continue;
        }
        let sign = if c.lo >= 0.0 {
            1.0
        } else if c.hi <= 0.0 {
            -1.0
        } else {
            return false;
        };
        if sign * d > 0.0 {
            grows = true;
        } else {
            shrinks = true;
        }
    }
    !(grows && shrinks)
}

impl Superquadric {
    /// The hit for a root of this ray.
    fn hit_at(&self, ray: &Ray, root: Root) -> Hit {
        let point = ray.at(root.t);
        let (_, gradient) = self.level_and_gradient(point);
        let outward = unit_or(point, Vec3::Y);
        let normal = unit_or(gradient, outward);
        let along = max_abs(ray.dir);
        // Rounding of ray.at(t), and G's few ulps of noise near 1 turned
        // into a distance (|∇G| ≥ 1/|p| by homogeneity: ≤ |radii| per ulp).
        let rounding =
            ERROR_SCALE * (max_abs(ray.origin) + root.t.abs() * along + max_abs(point) + max_abs(self.radii));
        let error = root.width * along + rounding;
        let u = 0.5 + atan2(outward.x, outward.z) / (2.0 * PI);
        let v = 1.0 - outward.y.clamp(-1.0, 1.0).acos() / PI;
        Hit::new(root.t, point, error, normal, Vec2::new(u, v))
    }
}

impl Shape for Superquadric {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.closest_root(ray, false).map(|root| self.hit_at(ray, root))
    }

    /// See [`Candidate::of_root`] (the search costs a hit about ten
    /// thousand instructions: it is not run again for the hit).
    fn intersect_candidate(&self, ray: &Ray) -> Option<Candidate> {
        self.closest_root(ray, false).map(Candidate::of_root)
    }

    fn hit_from(&self, ray: &Ray, candidate: &Candidate) -> Option<Hit> {
        Some(self.hit_at(ray, candidate.root()))
    }

    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.closest_root(ray, false).map(|r| r.t)
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.closest_root(ray, true).is_some()
    }

    fn bounds(&self) -> Aabb {
        Aabb::new(-self.radii, self.radii)
    }

    fn is_closed(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The outer ball holds the shape and the inner ball lies in it (the
    /// surface along 2000 directions per exponent pair lies between them);
    /// culling by the outer ball drops no hit, and the inner ball's
    /// shortcut finds no shadow the search would not: random rays find the
    /// same answers with and without them, closest hits and shadow rays
    /// alike, also from a million radii away. Both settle many rays.
    #[test]
    fn outer_and_inner_balls_change_no_answer() {
        let mut rng = Rng(17);
        let exponents = [0.1, 0.3, 0.5, 0.9, 1.0, 1.5, 2.0, 3.0, 4.0];
        let (mut culled, mut cored) = (0, 0);
        for &e1 in &exponents {
            for &e2 in &exponents {
                let shape = Superquadric::new(Vec3::new(1.0, 2.0, 0.5), [e1, e2]);
                let plain = Superquadric {
                    ball2: f64::INFINITY,
                    core2: 0.0,
                    ..shape
                };
                for i in 0..2000 {
                    // The surface along a direction: G is 1-homogeneous.
                    let dir = rng.vec(Vec3::ONE);
                    let g = shape.level(dir * shape.radii);
                    if g > 0.0 && g.is_finite() {
                        let r2 = (dir / g).length_squared();
                        assert!(r2 <= shape.ball2 && r2 >= shape.core2, "{e1} {e2}: {r2}");
                    }
                    // One ray in ten from a million radii away.
                    let far = if i % 10 == 0 { 1e6 } else { 3.0 };
                    let o = rng.vec(far * shape.radii);
                    let target = rng.vec(1.1 * shape.radii);
                    let ray = Ray::new(o, target - o);
                    let (a, b) = (shape.closest_root(&ray, false), plain.closest_root(&ray, false));
                    assert_eq!(a, b, "{e1} {e2}: {ray:?}");
                    let shadow = plain.closest_root(&ray, true).is_some();
                    assert_eq!(shape.closest_root(&ray, true).is_some(), shadow, "{e1} {e2}: {ray:?}");
                    assert_eq!(shadow, b.is_some(), "{e1} {e2}: {ray:?}");
                    if let Some((ta, tb)) = shape.clip(&ray) {
                        let s = Scaled::new(&shape, ray.origin / shape.radii, ray.dir / shape.radii, false);
                        culled += usize::from(s.misses_ball(ta, tb, shape.ball2));
                        cored += usize::from(s.enters_core(ta, tb, shape.ball2.min(3.0), shape.core2));
                    }
                }
            }
        }
        assert!(
            culled > 10_000 && cored > 10_000,
            "{culled} culled, {cored} through the core"
        );
    }
    use crate::shapes::test_util::*;
    use crate::shapes::Sphere;

    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn vec(&mut self, h: Vec3) -> Vec3 {
            (Vec3::new(self.next(), self.next(), self.next()) * 2.0 - 1.0) * h
        }
    }

    const RADII: Vec3 = Vec3::new(1.0, 2.0, 0.5);

    #[test]
    fn evaluations_in_pairs_equal_single_ones_bit_for_bit() {
        let mut rng = Rng(3);
        let mut general = 0;
        for _ in 0..20_000 {
            // Exponents from 0.1 to 4, and now and then 1 or 2 exactly.
            let e = |r: f64| match (r * 10.0) as u32 {
                0 => 1.0,
                1 => 2.0,
                _ => 0.1 + 3.9 * r,
            };
            let (e1, e2) = (e(rng.next()), e(rng.next()));
            let shape = Superquadric::new(RADII, [e1, e2]);
            let (o, d) = (rng.vec(Vec3::splat(3.0)), rng.vec(Vec3::ONE));
            let s = Scaled::new(&shape, o, d, false);
            // Points on both sides of the coordinate planes, some on them.
            let t = [rng.next() * 4.0 - 2.0, rng.next() * 4.0 - 2.0];
            let sign = [0, 1].map(|_| Vec3::select(rng.vec(Vec3::ONE).cmpge(Vec3::ZERO), Vec3::ONE, -Vec3::ONE));
            let pair = s.eval2(t, sign);
            for i in 0..2 {
                let one = s.eval(t[i], sign[i]);
                assert_eq!(
                    (pair[i].0.to_bits(), pair[i].1.to_bits()),
                    (one.0.to_bits(), one.1.to_bits()),
                    "exponents {e1} {e2}, t {}",
                    t[i]
                );
                general += usize::from(one.0 > 0.0 && one.0.is_finite());
            }
            let on_plane = s.eval2([-s.o.x / s.d.x, t[1]], sign);
            assert_eq!(on_plane[0].0.to_bits(), s.eval(-s.o.x / s.d.x, sign[0]).0.to_bits());
        }
        assert!(general > 20_000, "only {general} evaluations off the centre");
    }

    /// The evaluation along the ray (logarithms of the coordinates, their
    /// differences for the ratios) against `G` from the powers of the
    /// ratios ([`Superquadric::level`]), near the surface (where the bounds'
    /// margins assume a few ulps), with coordinates down to 1e-12 (large
    /// `|ln|`) and exponents from 0.1 to 4.
    #[test]
    fn evaluation_matches_the_ratios_powers_to_a_few_ulps() {
        let mut rng = Rng(11);
        let (mut checked, mut worst) = (0, 0.0f64);
        for _ in 0..200_000 {
            let (e1, e2) = (0.1 + 3.9 * rng.next(), 0.1 + 3.9 * rng.next());
            let shape = Superquadric::new(Vec3::ONE, [e1, e2]);
            // A point on the surface's scale, with each coordinate now and
            // then shrunk towards its plane.
            let mut x = rng.vec(Vec3::ONE);
            for k in 0..3 {
                if rng.next() < 0.3 {
                    x[k] *= 10f64.powf(-12.0 * rng.next());
                }
            }
            let g = shape.level(x);
            if !(0.5..2.0).contains(&g) {
                continue;
            }
            let s = Scaled::new(&shape, x, rng.vec(Vec3::ONE), false);
            let (along, _) = s.eval_right(0.0);
            let ulps = (along - g).abs() / (g * f64::EPSILON);
            worst = worst.max(ulps);
            assert!(
                ulps <= 8.0,
                "exponents {e1} {e2} at {x}: {along} against {g} ({ulps} ulps)"
            );
            checked += 1;
        }
        assert!(checked > 50_000, "only {checked} points near the surface");
        assert!(
            worst > 0.0,
            "no rounding difference at all: the test compares a formula with itself"
        );
    }

    /// The first sign change of `G − 1` on a dense sampling of the ray
    /// through the (padded) box: the interval of samples holding it.
    fn brute_force_first_change(s: &Superquadric, ray: &Ray) -> Option<(f64, f64)> {
        let (ta, tb) = s.clip(ray)?;
        let n = 100_000;
        let f = |t: f64| s.level(ray.at(t)) - 1.0;
        let mut prev = (ta, f(ta));
        for i in 1..=n {
            let t = ta + (tb - ta) * i as f64 / n as f64;
            let v = f(t);
            if (prev.1 > 0.0) != (v > 0.0) {
                return Some((prev.0, t));
            }
            prev = (t, v);
        }
        None
    }

    /// The interval search of the previous implementation (still the
    /// fallback for mixed exponents), on the whole clipped segment.
    fn reference_root(s: &Superquadric, ray: &Ray) -> Option<Root> {
        let (ta, tb) = s.clip(ray)?;
        first_root(&Along { shape: s, ray }, ta, tb, ray.t_min).filter(|r| ray.accepts(r.t))
    }

    /// Random rays (from outside, from inside, at the flat faces and their
    /// rims, along the coordinate planes and axes, stopped short) for exponents across
    /// [0.1, 4] and every combination of the cases (both ≤ 2: convex; both
    /// ≥ 2: concave per octant; mixed): the same first crossing as the
    /// interval search, to 1e-9 of the path, and no misses; where they
    /// disagree, one of them reported a touch and the ray passes within
    /// rounding of the surface.
    #[test]
    fn agrees_with_the_interval_search() {
        let values = [0.1, 0.23, 0.6, 1.0, 1.4, 2.0, 2.6, 3.3, 4.0];
        let mut rng = Rng(6);
        let (mut hits, mut misses, mut touches, mut resolved) = (0, 0, 0, 0);
        for e1 in values {
            for e2 in values {
                let s = Superquadric::new(RADII, [e1, e2]);
                for k in 0..400 {
                    let mut origin = match k % 4 {
                        0 => rng.vec(RADII * 0.9),
                        _ => rng.vec(RADII * 4.0),
                    };
                    let mut target = rng.vec(RADII * 1.1);
                    if k % 4 == 1 {
                        // At the top or bottom face and its rim, where the
                        // profile R is steep for small e1 (a crossing near
                        // where the search's pieces start).
                        target.y = RADII.y * if k % 8 == 1 { 1.0 } else { -1.0 } * (1.0 - 1e-3 * rng.next());
                        origin.y = target.y * (1.0 + 2.0 * rng.next());
                    }
                    if k % 5 == 0 {
                        // In a coordinate plane, or along an axis.
                        let axis = k / 5 % 3;
                        origin[axis] = 0.0;
                        target[axis] = 0.0;
                        if k % 10 == 0 {
                            target[(axis + 1) % 3] = origin[(axis + 1) % 3];
                        }
                    }
                    let dir = (target - origin) * (0.2 + 2.0 * rng.next());
                    let ray = if k % 7 == 0 {
                        Ray::segment(origin, dir, rng.next() * 1.5)
                    } else {
                        Ray::new(origin, dir)
                    };
                    let scale = dir.length().recip() * RADII.max_element();
                    let (old, new) = (reference_root(&s, &ray), s.closest_root(&ray, false));
                    match (old, new) {
                        (None, None) => {
                            assert!(!s.occluded(&ray), "{e1}, {e2}: {ray:?}");
                            misses += 1;
                        }
                        (Some(a), Some(b))
                            if a.kind == RootKind::Crossing
                                && b.kind == RootKind::Crossing
                                && (a.t - b.t).abs() <= 1e-9 * scale =>
                        {
                            assert!((s.level(ray.at(b.t)) - 1.0).abs() < 1e-9);
                            assert!(s.occluded(&ray), "{e1}, {e2}: {ray:?}");
                            hits += 1;
                        }
                        (Some(a), Some(b))
                            if a.kind == RootKind::Touching
                                && b.kind == RootKind::Crossing
                                && (a.t - b.t).abs() <= a.width =>
                        {
                            // The interval search stopped at its bottom
                            // width, typically in a coordinate plane where
                            // a power below 1 has an infinite slope; the
                            // new search resolves the crossing.
                            assert!((s.level(ray.at(b.t)) - 1.0).abs() < 1e-9);
                            resolved += 1;
                        }
                        (a, b) => {
                            // Only a touch may differ: the ray comes within
                            // rounding of the surface there.
                            let touch = [a, b]
                                .into_iter()
                                .flatten()
                                .find(|r| r.kind != RootKind::Crossing)
                                .unwrap_or_else(|| panic!("{e1}, {e2}: {a:?} vs {b:?}: {ray:?}"));
                            let near = [a, b].into_iter().flatten().map(|r| r.t).fold(f64::INFINITY, f64::min);
                            assert!(
                                near >= touch.t - touch.width - 1e-9 * scale,
                                "{e1}, {e2}: a crossing before the touch: {a:?} vs {b:?}: {ray:?}"
                            );
                            assert!(
                                (s.level(ray.at(touch.t)) - 1.0).abs() < 1e-6,
                                "{e1}, {e2}: {a:?} vs {b:?}: {ray:?}"
                            );
                            touches += 1;
                        }
                    }
                }
            }
        }
        assert!(
            hits > 10_000 && misses > 3_000 && touches < 20 && resolved < 100,
            "{hits} / {misses} / {touches} / {resolved}"
        );
    }

    /// A ray of the superquadrics scene entering the box through its top
    /// face well outside the rounded top of a mixed shape ([1.679, 3.22]):
    /// the mixed search's piece starts at W = 1, where the profile R is
    /// vertical; rounding there must not stop the bounds from ruling the
    /// piece out (it was once reported as a touch, a stray pixel).
    #[test]
    fn mixed_piece_starting_at_a_flat_face_edge() {
        let s = Superquadric::new(Vec3::splat(0.8), [1.679, 3.22]);
        let ray = Ray::new(
            Vec3::new(-9.375, 18.75, 17.708333333333336),
            Vec3::new(0.7164181626854911, -1.371701897873001, -1.3947962924110928),
        );
        assert_eq!(reference_root(&s, &ray), None);
        assert_eq!(s.closest_root(&ray, false), None);
    }

    /// [1, 1] is the ellipsoid: the unit sphere in scaled space (t is kept
    /// by scaling the direction too).
    #[test]
    fn unit_exponents_are_the_ellipsoid() {
        let s = Superquadric::new(RADII, [1.0, 1.0]);
        let sphere = Sphere::new(Vec3::ZERO, 1.0);
        let mut rng = Rng(1);
        let (mut hits, mut misses) = (0, 0);
        for k in 0..3000 {
            let origin = if k % 3 == 0 {
                rng.vec(RADII * 0.55)
            } else {
                rng.vec(RADII * 5.0)
            };
            let dir = (rng.vec(RADII * 1.3) - origin) * (0.1 + rng.next() * 3.0);
            let ray = Ray::new(origin, dir);
            let scaled = Ray::new(origin / RADII, dir / RADII);
            let u = scaled.dir.normalize();
            let miss = (scaled.origin - u * scaled.origin.dot(u)).length();
            if (miss - 1.0).abs() < 1e-6 {
                continue;
            }
            match (sphere.intersect_t(&scaled), s.intersect(&ray)) {
                (Some(a), Some(h)) => {
                    assert!((a - h.t).abs() <= 1e-9 * a, "{k}: {a} vs {}", h.t);
                    assert_valid_hit(&h);
                    hits += 1;
                }
                (None, None) => misses += 1,
                (a, b) => panic!("{k}: ellipsoid {a:?}, superquadric {b:?} {ray:?}"),
            }
            assert_eq!(s.intersect_t(&ray), s.intersect(&ray).map(|h| h.t));
        }
        assert!(hits > 1000 && misses > 300, "{hits} / {misses}");
    }

    /// [0.1, 0.1] is nearly the box: hits near the faces' middles (other
    /// coordinates within 0.6 of the radii, where the surface bulges by at
    /// most 2·0.6²⁰/20 ≈ 4e-6 and tilts by 0.6¹⁹ ≈ 6e-5 in scaled space) lie within 1e-5
    /// of the face with nearly its normal, those near edges and corners on the
    /// rounded edge (the largest scaled coordinate above 3^(−1/20)).
    #[test]
    fn small_exponents_are_nearly_a_box() {
        let s = Superquadric::new(RADII, [0.1, 0.1]);
        let mut rng = Rng(2);
        for k in 0..600 {
            let axis = k % 3;
            let mut origin = rng.vec(RADII * 0.6);
            origin[axis] = -3.0 * RADII[axis];
            let mut dir = Vec3::ZERO;
            dir[axis] = 1.0;
            let h = s.intersect(&Ray::new(origin, dir)).unwrap();
            assert!((h.point[axis] / RADII[axis] + 1.0).abs() < 1e-5, "{:?}", h.point);
            let mut n = Vec3::ZERO;
            n[axis] = -1.0;
            assert!(close(h.geometric_normal, n, 1e-3), "{:?}", h.geometric_normal);
            // Towards the edges and corners.
            let target = rng.vec(RADII * 0.999);
            if s.level(target) >= 1.0 {
                continue; // in the rounding of an edge or corner
            }
            let origin = rng.vec(RADII * 4.0);
            if let Some(h) = s.intersect(&Ray::new(origin, target - origin)) {
                assert!((s.level(h.point) - 1.0).abs() < 1e-12);
                assert!((h.point / RADII).abs().max_element() > 3f64.powf(-0.05) - 1e-9);
                assert_valid_hit(&h);
            } else {
                panic!("aimed inside the box near its surface, missed: {origin} → {target}");
            }
        }
    }

    /// A ray along z past the rounded x–y edge of [0.1, 0.1], where the
    /// edge is at u = w = 2^(−1/20): 1e-7 inside it hits (where a dense
    /// sampling changes sign), 1e-7 outside it misses.
    #[test]
    fn grazing_a_rounded_edge() {
        let s = Superquadric::new(RADII, [0.1, 0.1]);
        let edge = 2f64.powf(-0.05);
        for (offset, hits) in [(-1e-7, true), (1e-7, false)] {
            let k = edge * (1.0 + offset);
            let ray = Ray::new(Vec3::new(k * RADII.x, k * RADII.y, -2.0), Vec3::Z);
            let got = s.intersect(&ray);
            assert_eq!(got.is_some(), hits, "offset {offset}: {got:?}");
            if let Some(h) = got {
                let (lo, hi) = brute_force_first_change(&s, &ray).unwrap();
                assert!(h.t >= lo - 1e-12 && h.t <= hi + 1e-12, "{} not in [{lo}, {hi}]", h.t);
                assert_valid_hit(&h);
            }
        }
    }

    /// Exponents 2 and 4 (an octahedron and star shapes with concave arms):
    /// rays aimed between the arms agree with a dense sampling of G: no
    /// hit before the first sampled sign change, and a hit by its end.
    #[test]
    fn star_shapes_agree_with_dense_sampling() {
        let mut rng = Rng(3);
        let (mut hits, mut misses) = (0, 0);
        for exponents in [[2.0, 2.0], [4.0, 4.0], [4.0, 2.0], [2.0, 4.0], [4.0, 0.5]] {
            let s = Superquadric::new(RADII, exponents);
            for _ in 0..60 {
                let origin = rng.vec(RADII * 3.0);
                // Between the arms: around the diagonals, at various depths.
                let target = Vec3::new(rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.5).signum()
                    * RADII
                    * (0.05 + 0.6 * rng.next());
                let ray = Ray::new(origin, target - origin);
                let got = s.intersect(&ray);
                match (brute_force_first_change(&s, &ray), got) {
                    (Some((_, hi)), Some(h)) => {
                        assert!(h.t <= hi + 1e-12, "{exponents:?}: {} after the change at {hi}", h.t);
                        assert!((s.level(h.point) - 1.0).abs() < 1e-9, "{exponents:?}");
                        hits += 1;
                    }
                    (None, None) => misses += 1,
                    (None, Some(h)) => {
                        // Only a pair of crossings between two samples.
                        assert!((s.level(h.point) - 1.0).abs() < 1e-9, "{exponents:?}: {h:?}");
                    }
                    (Some(c), None) => panic!("{exponents:?}: missed the change at {c:?}: {ray:?}"),
                }
            }
        }
        assert!(hits > 50 && misses > 30, "{hits} hits, {misses} misses");
    }

    /// From inside, every ray hits, for every shape, with the normal
    /// facing away from the inside (the ray leaves).
    #[test]
    fn rays_from_inside_always_hit() {
        let mut rng = Rng(4);
        for exponents in [[0.1, 0.1], [0.1, 4.0], [1.0, 1.0], [2.5, 0.3], [4.0, 4.0]] {
            let s = Superquadric::new(RADII, exponents);
            for _ in 0..300 {
                let origin = rng.vec(RADII);
                if s.level(origin) >= 0.999 {
                    continue;
                }
                let dir = rng.vec(Vec3::ONE) * 10f64.powf(rng.next() * 4.0 - 2.0);
                let h = s.intersect(&Ray::new(origin, dir)).expect("from inside");
                assert!(h.geometric_normal.dot(dir) >= 0.0, "{exponents:?}: {h:?}");
                assert!((s.level(h.point) - 1.0).abs() < 1e-9);
                assert_valid_hit(&h);
            }
        }
    }

    /// Away from creases the normal is the normalised gradient of G (by
    /// central differences).
    #[test]
    fn normals_are_normalised_gradients() {
        let mut rng = Rng(5);
        for exponents in [[0.3, 0.3], [1.0, 2.0], [3.0, 0.7], [4.0, 4.0]] {
            let s = Superquadric::new(RADII, exponents);
            let mut checked = 0;
            for _ in 0..1000 {
                let origin = rng.vec(RADII * 4.0);
                let Some(h) = s.intersect(&Ray::new(origin, rng.vec(RADII * 0.5) - origin)) else {
                    continue;
                };
                if (h.point / RADII).abs().min_element() < 0.05 {
                    continue;
                }
                let e = 1e-7;
                let d = |a: Vec3| (s.level(h.point + a * e) - s.level(h.point - a * e)) / (2.0 * e);
                let fd = Vec3::new(d(Vec3::X), d(Vec3::Y), d(Vec3::Z)).normalize();
                assert!(close(h.geometric_normal, fd, 1e-5), "{exponents:?}: {h:?} vs {fd}");
                checked += 1;
            }
            assert!(checked > 30, "{exponents:?}: {checked}");
        }
    }

    /// Creases: axis tips, poles and the coordinate planes, where a power
    /// is singular or a gradient component 0/0: normals finite and unit.
    #[test]
    fn normals_are_finite_at_creases() {
        for exponents in [[0.1, 0.1], [4.0, 4.0], [4.0, 0.1], [0.1, 4.0], [3.0, 3.0], [1.0, 1.0]] {
            let s = Superquadric::new(RADII, exponents);
            let mut rays = vec![];
            for axis in 0..3 {
                let mut o = Vec3::ZERO;
                o[axis] = 5.0;
                rays.push(Ray::new(o, -o)); // tip or pole
                rays.push(Ray::new(Vec3::ZERO, o)); // from the centre
                let mut beside = Vec3::splat(0.2) * RADII;
                beside[axis] = 0.0; // in a coordinate plane
                rays.push(Ray::new(beside + o, -o));
            }
            rays.push(Ray::new(Vec3::new(0.0, 0.3, -5.0), Vec3::Z)); // in the plane x = 0
            for ray in rays {
                let h = s.intersect(&ray).unwrap_or_else(|| panic!("{exponents:?}: {ray:?}"));
                assert_valid_hit(&h);
                assert!(h.uv.is_finite());
            }
        }
    }

    #[test]
    fn misses_and_bounds() {
        let s = Superquadric::new(RADII, [4.0, 4.0]);
        assert_eq!(s.bounds(), Aabb::new(-RADII, RADII));
        assert!(s.is_closed());
        // Beside the box; pointing away; stopped short.
        assert!(s.intersect(&Ray::new(Vec3::new(-5.0, 2.5, 0.0), Vec3::X)).is_none());
        assert!(s.intersect(&Ray::new(Vec3::new(-5.0, 0.0, 0.0), -Vec3::X)).is_none());
        assert!(s
            .intersect(&Ray::segment(Vec3::new(-5.0, 0.0, 0.0), Vec3::X, 3.9))
            .is_none());
        // A star between its arms: the diagonal ray at 0.3 of the radii
        // passes outside the concave faces.
        let diagonal = Ray::new(Vec3::new(0.3, 0.3, -5.0) * RADII, Vec3::Z);
        assert!(s.intersect(&diagonal).is_none());
        // Two crossings through the middle of the arm along x.
        let through = Ray::new(Vec3::new(-5.0, 0.01, 0.01), Vec3::X);
        assert_eq!(s.crossings(&through), 2);
    }
}
