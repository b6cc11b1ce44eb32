//! Interval arithmetic with outward rounding: the enclosures the implicit
//! and superquadric root finders use to prove that a stretch of ray holds no
//! root.
//!
//! Guarantees: for every operation `F` here and every `x` in the argument
//! interval(s), the exact real result `f(x)` lies in `F(interval)`, and so
//! does the value the matching `f64` operation computes for `x` (the
//! expression evaluator's scalar path). Arithmetic and `sqrt` are correctly
//! rounded in IEEE 754 and rounding is monotone, so widening each computed
//! end by one ulp (`next_down`/`next_up`) suffices; `exp`, `ln`, `powf`,
//! `sin` and `cos` come from the platform's libm, which is accurate to
//! within one ulp, so their ends are widened by two.
//!
//! Narrow `sin`/`cos` (width ≤ 10⁻⁶, the boxes around single points) use
//! the value at the midpoint plus the half-width (both are 1-Lipschitz)
//! and margins for libm's ulp: one call instead of two and no peak test.
//! `square` is exact in sign (`[−1, 2]² = [0, 4]`, where `x · x` gives
//! `[−2, 4]`).
//!
//! Not guaranteed: tightness. Each operation sees its arguments as
//! independent, so `x - x` over `[0, 1]` is `[-1, 1]` (the dependency
//! problem); `sin`/`cos` do no exact range reduction, so an interval near a
//! peak of the function may be widened to the peak value.
//!
//! Undefined parts: `sqrt`, `ln` and `powf` (real exponent) are defined on
//! the non-negative part of their argument only; the negative part is
//! dropped, and an interval wholly below 0 gives [`Interval::EMPTY`], which
//! every operation propagates and which contains no number (a root finder
//! sees "no root here", as the scalar result there is NaN). Division by an
//! interval that contains 0 gives [`Interval::ENTIRE`]; so does an
//! operation whose ends become NaN (`∞ − ∞`).

use super::elementary::sin_cos;
use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::ops::{Add, Div, Mul, Neg, Sub};

/// A closed interval `[lo, hi]` of reals (ends may be infinite); empty when
/// `lo > hi` (see [`Interval::EMPTY`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

/// Ulps by which the ends of libm results are widened (libm is within one
/// ulp of the exact value; one more covers the computed value at an inner
/// point, which may itself be one ulp off).
const LIBM_ULPS: u32 = 2;

/// Widths up to which `sin` and `cos` bound the function by its value at
/// the midpoint and its Lipschitz constant (one libm call, no peak test)
/// rather than by its ends: the boxes around single points.
const NARROW: f64 = 1e-6;

/// The smallest positive double (subnormal).
const TINY: f64 = 5e-324;

impl Interval {
    /// Every real number.
    pub const ENTIRE: Self = Self {
        lo: f64::NEG_INFINITY,
        hi: f64::INFINITY,
    };

    /// No number: the result of an operation on a part where it is undefined.
    pub const EMPTY: Self = Self {
        lo: f64::INFINITY,
        hi: f64::NEG_INFINITY,
    };

    /// The interval `[lo, hi]`; `lo ≤ hi`.
    #[inline]
    pub fn new(lo: f64, hi: f64) -> Self {
        debug_assert!(lo <= hi, "[{lo}, {hi}]");
        Self { lo, hi }
    }

    /// The single number `x` (exact, not widened).
    #[inline]
    pub fn point(x: f64) -> Self {
        Self { lo: x, hi: x }
    }

    /// True when the interval holds no number.
    #[inline]
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn is_empty(self) -> bool {
        // `lo <= hi` is false for NaN ends too: one comparison covers all
        // three cases, which is the point of the negation.
        !(self.lo <= self.hi)
    }

    /// True when `x` lies in the interval.
    #[inline]
    pub fn contains(self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    /// `hi − lo` (rounded to nearest; negative for the empty interval).
    #[inline]
    pub fn width(self) -> f64 {
        self.hi - self.lo
    }

    /// `[lo, hi]` with each end moved outward by one ulp; the whole line if
    /// an end is NaN.
    #[inline]
    fn outward(lo: f64, hi: f64) -> Self {
        Self::outward_by(lo, hi, 1)
    }

    #[inline]
    fn outward_by(mut lo: f64, mut hi: f64, ulps: u32) -> Self {
        if lo.is_nan() || hi.is_nan() {
            return Self::ENTIRE;
        }
        for _ in 0..ulps {
            lo = lo.next_down();
            hi = hi.next_up();
        }
        Self { lo, hi }
    }

    /// The same interval with its lower end raised to 0 (for results that
    /// are never negative, once widening has moved the end below 0).
    #[inline]
    fn non_negative(self) -> Self {
        Self {
            lo: self.lo.max(0.0),
            hi: self.hi,
        }
    }

    /// `1 / self`; the whole line when `self` contains 0.
    #[inline]
    pub fn recip(self) -> Self {
        if self.is_empty() {
            return Self::EMPTY;
        }
        if self.contains(0.0) {
            return Self::ENTIRE;
        }
        Self::outward(1.0 / self.hi, 1.0 / self.lo)
    }

    /// `x²` (never negative): the ends' squares, or `[0, max]` when the
    /// interval straddles 0 (exact in sign, unlike `x · x`, which treats the
    /// two factors as independent and gives `[lo·hi, …]` below 0). Encloses
    /// `x * x` as `f64` computes it, which is [`int_pow`]`(x, 2)`.
    #[inline]
    pub fn square(self) -> Self {
        if self.is_empty() {
            return Self::EMPTY;
        }
        let (a, b) = (self.lo * self.lo, self.hi * self.hi);
        if self.lo >= 0.0 {
            Self::outward(a, b)
        } else if self.hi <= 0.0 {
            Self::outward(b, a)
        } else {
            Self::outward(0.0, if a > b { a } else { b }).non_negative()
        }
    }

    /// `c · x` for a number `c` (the product of an interval and a point:
    /// two products instead of four).
    #[inline]
    pub fn scale(self, c: f64) -> Self {
        if self.is_empty() {
            return Self::EMPTY;
        }
        // 0 · ∞ is 0, as in `Mul`.
        let p = |a: f64| {
            let v = a * c;
            if v.is_nan() {
                0.0
            } else {
                v
            }
        };
        let (a, b) = (p(self.lo), p(self.hi));
        if c >= 0.0 {
            Self::outward(a, b)
        } else {
            Self::outward(b, a)
        }
    }

    /// `x + c` for a number `c`.
    #[inline]
    pub fn add_const(self, c: f64) -> Self {
        if self.is_empty() {
            return Self::EMPTY;
        }
        Self::outward(self.lo + c, self.hi + c)
    }

    /// `2x`: exact (doubling only moves the exponent; an overflow becomes
    /// ±∞, which still encloses).
    #[inline]
    pub fn twice(self) -> Self {
        Self {
            lo: 2.0 * self.lo,
            hi: 2.0 * self.hi,
        }
    }

    /// `xⁿ` for an integer `n`, by repeated squaring in the same order as
    /// [`int_pow`]: even powers are never negative, odd ones keep the sign;
    /// negative `n` divides 1 by the power (the whole line when that
    /// contains 0).
    pub fn powi(self, n: i32) -> Self {
        if self.is_empty() {
            return Self::EMPTY;
        }
        match n {
            // `int_pow` squares |x| step by step: x² and (x²)².
            1 => return self,
            2 => return self.square(),
            4 => return self.square().square(),
            _ => {}
        }
        let k = n.unsigned_abs();
        let magnitude = |m: Interval| pow_non_negative(m, k);
        let p = if k.is_multiple_of(2) {
            magnitude(self.abs())
        } else if self.lo >= 0.0 {
            magnitude(self)
        } else if self.hi <= 0.0 {
            -magnitude(-self)
        } else {
            let low = magnitude(Self::point(-self.lo)).hi;
            let high = magnitude(Self::point(self.hi)).hi;
            Self { lo: -low, hi: high }
        };
        if n < 0 {
            p.recip()
        } else {
            p
        }
    }

    /// `x^p` for a real exponent, on the non-negative part of `self` only
    /// (see the module doc: negative parts are dropped, a wholly negative
    /// interval gives [`Interval::EMPTY`], even when `p` is an integer —
    /// use [`Interval::powi`] for those). `x⁰ = 1`.
    pub fn powf(self, p: f64) -> Self {
        let Some(x) = self.non_negative_part() else {
            return Self::EMPTY;
        };
        if p == 0.0 {
            return Self::point(1.0);
        }
        let (a, b) = (x.lo.powf(p), x.hi.powf(p));
        let (lo, hi) = if p > 0.0 { (a, b) } else { (b, a) };
        Self::outward_by(lo, hi, LIBM_ULPS).non_negative()
    }

    /// `√x` of the non-negative part.
    #[inline]
    pub fn sqrt(self) -> Self {
        let Some(x) = self.non_negative_part() else {
            return Self::EMPTY;
        };
        Self::outward(x.lo.sqrt(), x.hi.sqrt()).non_negative()
    }

    /// Natural logarithm of the non-negative part (`ln 0 = −∞`).
    pub fn ln(self) -> Self {
        let Some(x) = self.non_negative_part() else {
            return Self::EMPTY;
        };
        Self::outward_by(x.lo.ln(), x.hi.ln(), LIBM_ULPS)
    }

    /// `|x|` (exact).
    #[inline]
    pub fn abs(self) -> Self {
        if self.is_empty() || self.lo >= 0.0 {
            self
        } else if self.hi <= 0.0 {
            -self
        } else {
            Self {
                lo: 0.0,
                hi: self.hi.max(-self.lo),
            }
        }
    }

    /// Pointwise minimum (exact).
    #[inline]
    pub fn min(self, o: Self) -> Self {
        if self.is_empty() || o.is_empty() {
            return Self::EMPTY;
        }
        Self {
            lo: self.lo.min(o.lo),
            hi: self.hi.min(o.hi),
        }
    }

    /// Pointwise maximum (exact).
    #[inline]
    pub fn max(self, o: Self) -> Self {
        if self.is_empty() || o.is_empty() {
            return Self::EMPTY;
        }
        Self {
            lo: self.lo.max(o.lo),
            hi: self.hi.max(o.hi),
        }
    }

    /// `eˣ` (never negative).
    pub fn exp(self) -> Self {
        if self.is_empty() {
            return Self::EMPTY;
        }
        Self::outward_by(self.lo.exp(), self.hi.exp(), LIBM_ULPS).non_negative()
    }

    /// `sin x`: the ends' values, or ±1 where the interval may hold a peak.
    pub fn sin(self) -> Self {
        self.periodic(|x| sin_cos(x).0, FRAC_PI_2, -FRAC_PI_2)
    }

    /// `cos x`: the ends' values, or ±1 where the interval may hold a peak.
    pub fn cos(self) -> Self {
        self.periodic(|x| sin_cos(x).1, 0.0, PI)
    }

    /// `(sin x, cos x)` together, as [`Interval::sin`] and [`Interval::cos`]
    /// would give them (each may be tighter or looser by an ulp's worth of
    /// slack at a peak test), with one peak test for both: the derivative
    /// enclosures need both functions over the same interval.
    pub fn sin_cos(self) -> (Self, Self) {
        if self.is_empty() {
            return (Self::EMPTY, Self::EMPTY);
        }
        let unit = Self { lo: -1.0, hi: 1.0 };
        let width = self.width();
        if width >= TAU || width.is_nan() {
            return (unit, unit);
        }
        // Quarter turns: the peaks of cos (max, min) lie at quarter 0 and 2
        // mod 4, those of sin at 1 and 3. As in `may_hold`, the quotients
        // are off by a few ulps of 1 + |q|, less than the slack; past 2⁵²
        // the slack alone spans every residue.
        let (q_lo, q_hi) = (self.lo / FRAC_PI_2, self.hi / FRAC_PI_2);
        let slack = 8.0 * f64::EPSILON * (1.0 + q_lo.abs().max(q_hi.abs()));
        let (first, last) = (super::ceil(q_lo - slack), super::floor(q_hi + slack));
        let span = last - first;
        let mut held = [span >= 3.0; 4];
        if (0.0..3.0).contains(&span) {
            // `rem_euclid(4.0)` without `fmod`: exact for this integer
            // (below 2⁵²: larger quotients span every residue).
            let first = (first - 4.0 * super::floor(0.25 * first)) as usize;
            for k in 0..=span as usize {
                held[(first + k) % 4] = true;
            }
        }
        let (sa, ca) = sin_cos(self.lo);
        let (sb, cb) = sin_cos(self.hi);
        let bound = |a: f64, b: f64, top: bool, bottom: bool| {
            let ends = Self::outward_by(a.min(b), a.max(b), LIBM_ULPS);
            Self {
                lo: if bottom { -1.0 } else { ends.lo.max(-1.0) },
                hi: if top { 1.0 } else { ends.hi.min(1.0) },
            }
        };
        (bound(sa, sb, held[1], held[3]), bound(ca, cb, held[0], held[2]))
    }

    /// A 2π-periodic function with its maxima (value 1) at `top + 2πk` and
    /// its minima (value −1) at `bottom + 2πk`, monotone in between: between
    /// peaks the ends bound it; a peak inside gives ±1 exactly.
    fn periodic(self, f: fn(f64) -> f64, top: f64, bottom: f64) -> Self {
        if self.is_empty() {
            return Self::EMPTY;
        }
        let width = self.width();
        if width >= TAU || width.is_nan() {
            return Self { lo: -1.0, hi: 1.0 };
        }
        if width <= NARROW {
            return self.narrow_periodic(f);
        }
        let (a, b) = (f(self.lo), f(self.hi));
        let ends = Self::outward_by(a.min(b), a.max(b), LIBM_ULPS);
        let hi = if self.may_hold(top) { 1.0 } else { ends.hi.min(1.0) };
        let lo = if self.may_hold(bottom) { -1.0 } else { ends.lo.max(-1.0) };
        Self { lo, hi }
    }

    /// [`Interval::periodic`] of a narrow interval (width at most
    /// `NARROW`, not empty), from `f`'s value at the midpoint.
    #[inline]
    fn narrow_periodic(self, f: impl Fn(f64) -> f64) -> Self {
        // One evaluation at the midpoint `m`: |f(x) − f(m)| ≤ |x − m|
        // ≤ r (both functions are 1-Lipschitz); libm's value and the
        // value f64 computes at x are each within an ulp (ε|·|) of the
        // exact ones; the margins below exceed those errors and the
        // rounding of `e` itself, and each end is then moved one ulp.
        let m = self.lo + 0.5 * self.width();
        let r = (self.hi - m).max(m - self.lo);
        let v = f(m);
        let e = r * (1.0 + 4.0 * f64::EPSILON) + 4.0 * f64::EPSILON * v.abs() + 4.0 * TINY;
        Self {
            lo: (v - e).next_down().max(-1.0),
            hi: (v + e).next_up().min(1.0),
        }
    }

    /// `(self.sin(), self.cos())` of a narrow interval (as `periodic` takes
    /// it), from one `sin_cos` of its midpoint: the same bits. `None` for
    /// other intervals.
    pub(crate) fn narrow_sin_cos(self) -> Option<(Self, Self)> {
        let width = self.width();
        if self.is_empty() || width.is_nan() || width > NARROW {
            return None;
        }
        let m = self.lo + 0.5 * width;
        let (sin, cos) = sin_cos(m);
        Some((self.narrow_periodic(|_| sin), self.narrow_periodic(|_| cos)))
    }

    /// Whether `phase + 2πk` may lie in the interval for some integer `k`:
    /// true whenever it does. The quotients `(end − phase) / 2π` are off by
    /// a few ulps of `1 + |q|` (the subtraction, the division, and `π` and
    /// `2π` as doubles); the slack of 8ε(1 + |q|) exceeds that, so a false
    /// "no" cannot happen, only a harmless "yes" for a peak just outside.
    fn may_hold(self, phase: f64) -> bool {
        let q_lo = (self.lo - phase) / TAU;
        let q_hi = (self.hi - phase) / TAU;
        let slack = 8.0 * f64::EPSILON * (1.0 + q_lo.abs().max(q_hi.abs()));
        super::ceil(q_lo - slack) <= super::floor(q_hi + slack)
    }

    /// `[max(lo, 0), hi]`, or `None` when the interval has no non-negative
    /// number.
    #[inline]
    fn non_negative_part(self) -> Option<Self> {
        if self.is_empty() || self.hi < 0.0 {
            return None;
        }
        Some(Self {
            lo: self.lo.max(0.0),
            hi: self.hi,
        })
    }
}

/// `xⁿ` for `x ≥ 0` as an interval, squaring in the order of [`int_pow`]
/// (whose first factor, `1 · base`, is exact and so skipped here).
fn pow_non_negative(mut base: Interval, mut n: u32) -> Interval {
    // Both factors are non-negative: the products of like ends bound it.
    let mul = |a: Interval, b: Interval| Interval::outward(a.lo * b.lo, a.hi * b.hi).non_negative();
    let mut acc: Option<Interval> = None;
    while n > 0 {
        if n & 1 == 1 {
            acc = Some(match acc {
                None => base,
                Some(acc) => mul(acc, base),
            });
        }
        n >>= 1;
        if n > 0 {
            base = mul(base, base);
        }
    }
    acc.unwrap_or(Interval::point(1.0))
}

/// `xⁿ` for an integer `n` as a double: the scalar counterpart of
/// [`Interval::powi`], squaring `|x|` in the same order so that the value
/// lies in the interval's result; exact in sign (negative `x` to an odd
/// power is negative) and within `2·log₂|n|` roundings of the exact power.
pub fn int_pow(x: f64, n: i32) -> f64 {
    let (mut base, mut k) = (x.abs(), n.unsigned_abs());
    let mut acc = 1.0;
    while k > 0 {
        if k & 1 == 1 {
            acc *= base;
        }
        k >>= 1;
        if k > 0 {
            base *= base;
        }
    }
    let signed = if n % 2 != 0 && x < 0.0 { -acc } else { acc };
    if n < 0 {
        1.0 / signed
    } else {
        signed
    }
}

impl Add for Interval {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        if self.is_empty() || o.is_empty() {
            return Self::EMPTY;
        }
        Self::outward(self.lo + o.lo, self.hi + o.hi)
    }
}

impl Sub for Interval {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        if self.is_empty() || o.is_empty() {
            return Self::EMPTY;
        }
        Self::outward(self.lo - o.hi, self.hi - o.lo)
    }
}

impl Mul for Interval {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        if self.is_empty() || o.is_empty() {
            return Self::EMPTY;
        }
        // 0 · ∞ (an end at 0 times an infinite end) stands for 0 times
        // arbitrarily large reals: 0, not NaN.
        let p = |a: f64, b: f64| {
            let v = a * b;
            if v.is_nan() {
                0.0
            } else {
                v
            }
        };
        let (a, b, c, d) = (p(self.lo, o.lo), p(self.lo, o.hi), p(self.hi, o.lo), p(self.hi, o.hi));
        Self::outward(a.min(b).min(c.min(d)), a.max(b).max(c.max(d)))
    }
}

impl Div for Interval {
    type Output = Self;
    /// `self / o`; the whole line when `o` contains 0.
    #[inline]
    fn div(self, o: Self) -> Self {
        if self.is_empty() || o.is_empty() {
            return Self::EMPTY;
        }
        if o.contains(0.0) {
            return Self::ENTIRE;
        }
        // Each of the four quotients directly (one rounding each), rather
        // than `self · (1/o)` (two).
        let p = |a: f64, b: f64| {
            let v = a / b;
            if v.is_nan() {
                // ∞/∞: a ratio of unbounded reals, any sign: give up on it.
                f64::NAN
            } else {
                v
            }
        };
        let q = [p(self.lo, o.lo), p(self.lo, o.hi), p(self.hi, o.lo), p(self.hi, o.hi)];
        if q.iter().any(|v| v.is_nan()) {
            return Self::ENTIRE;
        }
        let lo = q.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Self::outward(lo, hi)
    }
}

impl Neg for Interval {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        Self {
            lo: -self.hi,
            hi: -self.lo,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// An interval and a point in it from three uniform numbers.
    fn interval_and_point(a: f64, b: f64, s: f64) -> (Interval, f64) {
        let (lo, hi) = (a.min(b), a.max(b));
        let x = (lo + s * (hi - lo)).clamp(lo, hi);
        (Interval::new(lo, hi), x)
    }

    /// `value ∈ range`, NaN (undefined there) excepted.
    fn encloses(range: Interval, value: f64) -> bool {
        value.is_nan() || range.contains(value)
    }

    /// Intervals across scales: a mantissa in ±10 and an exponent.
    fn wide() -> impl Strategy<Value = f64> {
        (-10.0..10.0f64, -12i32..12).prop_map(|(m, e)| m * 10f64.powi(e))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        #[test]
        fn arithmetic_encloses(a in wide(), b in wide(), c in wide(), d in wide(),
                               s in 0.0..=1.0f64, t in 0.0..=1.0f64) {
            let (i, x) = interval_and_point(a, b, s);
            let (j, y) = interval_and_point(c, d, t);
            prop_assert!(encloses(i + j, x + y), "{i:?} + {j:?}");
            prop_assert!(encloses(i - j, x - y), "{i:?} - {j:?}");
            prop_assert!(encloses(i * j, x * y), "{i:?} * {j:?}");
            prop_assert!(encloses(i / j, x / y), "{i:?} / {j:?}");
            prop_assert!(encloses(-i, -x));
            prop_assert!(encloses(i.min(j), x.min(y)));
            prop_assert!(encloses(i.max(j), x.max(y)));
            prop_assert!(encloses(i.abs(), x.abs()));
            prop_assert!(encloses(i.recip(), 1.0 / x));
        }

        #[test]
        fn powers_enclose(a in -20.0..20.0f64, b in -20.0..20.0f64, s in 0.0..=1.0f64,
                          n in -12i32..=12, p in -5.0..5.0f64) {
            let (i, x) = interval_and_point(a, b, s);
            prop_assert!(encloses(i.powi(n), int_pow(x, n)), "{i:?}^{n} at {x}");
            prop_assert!(encloses(i.square(), x * x), "{i:?}² at {x}");
            let real = if x < 0.0 { f64::NAN } else { x.powf(p) };
            prop_assert!(encloses(i.powf(p), real), "{i:?}^{p} at {x}");
            let root = if x < 0.0 { f64::NAN } else { x.sqrt() };
            prop_assert!(encloses(i.sqrt(), root));
            prop_assert!(encloses(i.ln(), x.ln()));
        }

        #[test]
        fn transcendentals_enclose(a in -800.0..800.0f64, w in 0.0..8.0f64, s in 0.0..=1.0f64,
                                   scale in prop::sample::select(vec![1e-9, 1e-3, 1.0, 1e3, 1e12])) {
            let (i, x) = interval_and_point(a * scale, a * scale + w * scale.min(10.0), s);
            prop_assert!(encloses(i.exp(), x.exp()), "exp {i:?} at {x}");
            prop_assert!(encloses(i.sin(), x.sin()), "sin {i:?} at {x}");
            prop_assert!(encloses(i.cos(), x.cos()), "cos {i:?} at {x}");
        }

        /// The joint `sin_cos` and the narrow (midpoint) path of `sin` and
        /// `cos`, across widths either side of the switch.
        #[test]
        fn sin_cos_and_narrow_enclose(a in -800.0..800.0f64, s in 0.0..=1.0f64,
                                      w in prop::sample::select(vec![0.0, 1e-15, 1e-9, 1e-7, 1e-6, 2e-6, 1e-3, 0.5, 3.0, 6.2])) {
            let (i, x) = interval_and_point(a, a + w, s);
            let (sin, cos) = i.sin_cos();
            prop_assert!(encloses(sin, x.sin()) && encloses(cos, x.cos()), "sin_cos {i:?} at {x}");
            prop_assert!(encloses(i.sin(), x.sin()) && encloses(i.cos(), x.cos()), "{i:?} at {x}");
            // Never looser than the unit interval, and tight when narrow.
            prop_assert!(sin.lo >= -1.0 && sin.hi <= 1.0 && cos.lo >= -1.0 && cos.hi <= 1.0);
            if w <= 1e-6 {
                prop_assert!(i.sin().width() <= 2.0 * w + 1e-13, "{i:?}");
            }
        }

        #[test]
        fn point_operations_enclose(a in wide(), b in wide(), c in wide(), s in 0.0..=1.0f64) {
            let (i, x) = interval_and_point(a, b, s);
            prop_assert!(encloses(i.square(), x * x), "{i:?}² at {x}");
            prop_assert!(i.square().lo >= 0.0);
            prop_assert!(encloses(i.scale(c), x * c), "{i:?} · {c}");
            prop_assert!(encloses(i.add_const(c), x + c), "{i:?} + {c}");
            prop_assert!(encloses(i.twice(), 2.0 * x));
        }
    }

    /// The exact value at a peak inside the interval, and tight ranges
    /// between peaks.
    #[test]
    fn sin_cos_find_their_peaks() {
        let i = Interval::new(1.0, 2.0); // holds π/2
        assert_eq!(i.sin().hi, 1.0);
        assert!(i.sin().lo > 0.84 && i.sin().lo < 0.8415);
        let j = Interval::new(3.0, 3.2); // holds π
        assert_eq!(j.cos().lo, -1.0);
        assert!(j.cos().hi < -0.98);
        // Narrow intervals either side of a peak: the peak is included
        // only when (nearly) inside.
        let k = Interval::new(0.1, 0.2);
        assert!(k.cos().hi < 0.996 && k.sin().hi < 0.2);
        assert_eq!(Interval::new(-1e-300, 1e-300).cos().hi, 1.0);
        assert_eq!(Interval::new(0.0, 7.0).sin(), Interval::new(-1.0, 1.0));
    }

    /// Outward rounding: a sum that rounds is widened past both neighbours.
    #[test]
    fn rounding_is_outward() {
        let s = Interval::point(0.1) + Interval::point(0.2);
        assert!(s.lo < 0.1 + 0.2 && s.hi > 0.1 + 0.2);
        let third = Interval::point(1.0) / Interval::point(3.0);
        assert!(third.lo * 3.0 <= 1.0 && third.hi * 3.0 >= 1.0);
    }

    #[test]
    fn special_cases() {
        let e = Interval::EMPTY;
        assert!(e.is_empty() && !e.contains(0.0));
        assert!((e + Interval::point(1.0)).is_empty());
        assert!(Interval::new(-2.0, -1.0).sqrt().is_empty());
        assert!(Interval::new(-2.0, -1.0).powf(0.5).is_empty());
        assert_eq!(Interval::new(-4.0, 9.0).sqrt().lo, 0.0);
        assert_eq!(Interval::point(1.0) / Interval::new(-1.0, 1.0), Interval::ENTIRE);
        // 0 · ∞ is 0, not NaN.
        let z = Interval::point(0.0) * Interval::new(1.0, f64::INFINITY);
        assert!(z.contains(0.0) && z.hi < 1e-300);
        // Even powers of a straddling interval start at 0; odd keep the sign.
        let i = Interval::new(-3.0, 2.0);
        assert_eq!(i.powi(2).lo, 0.0);
        assert!(i.powi(3).lo <= -27.0 && i.powi(3).lo > -27.01 && i.powi(3).hi >= 8.0);
        assert_eq!(int_pow(-2.0, 3), -8.0);
        assert_eq!(int_pow(-2.0, -2), 0.25);
        assert_eq!(Interval::ENTIRE.cos(), Interval::new(-1.0, 1.0));
    }
}
