//! Polynomial root solvers used by the closed-form intersection routines.
//!
//! Quadratics have a closed form ([`solve_quadratic`]). Cubics and quartics
//! ([`solve_cubic`], [`solve_quartic`], and [`cubic_roots_in`] /
//! [`quartic_roots_in`] for roots in a given interval) use *bracketed
//! Newton on monotone pieces*: the derivative's real roots (found the same
//! way, one degree down, ending at the closed-form quadratic) split the
//! interval into pieces on which the polynomial is monotone, so each piece
//! holds at most one root. A piece whose ends have opposite signs holds
//! exactly one, found by Newton's method kept inside the bracket, started
//! at the bracket's secant point (a step that would leave the bracket, or
//! would not shrink fast enough, is replaced by the secant point or by
//! bisection, as in Numerical Recipes' `rtsafe`), so it never escapes or
//! diverges; it stops when a step is an ulp or two, or when the value is
//! within Horner's rounding bound (after one last Newton step), where
//! further steps would chase noise. On an interval from 0, a quartic whose
//! Bernstein coefficients keep one sign by more than the rounding margin
//! has no root there, and is settled without its critical points; the
//! first-root searches go on by those signs (Descartes' rule in the
//! Bernstein basis, halving pieces a few times): a piece with one sign
//! change holds exactly one root, bracketed by its ends, and only what
//! the signs cannot settle (a tangent, a root at a piece's end) goes to
//! the critical points.
//!
//! Guarantees: a sign change of the polynomial between two points of the
//! interval whose values exceed the rounding-error bound of Horner's rule
//! (`4n·ε·Σ|cᵢ||t|ⁱ`) is never missed: there is a root of the computed
//! polynomial in between and it is reported, accurate to a few ulps for a
//! simple root. A double root (a tangent ray) is the value at a critical
//! point: when the polynomial there is within the rounding bound of zero
//! and does not change sign across it, that point is reported twice (with
//! its multiplicity, like [`solve_quadratic`]'s `(3, 3)`); it is then found
//! to the accuracy of the critical point (a few ulps), not only to √ε. A
//! pair of roots closer together than the rounding noise can resolve is
//! reported as such a double root, or missed when the computed values at
//! the critical point between them stay clear of zero on the wrong side;
//! either way their distance from tangency is below rounding. Roots of
//! odd multiplicity ≥ 3 are reported once. No allocation: fixed arrays.

/// `b² − 4ac` with the product `4ac` rounded once (Kahan's trick: its
/// rounding error recovered by a fused multiply–add), which keeps tangent
/// rays stable. Shared by [`solve_quadratic`] and the quadrics' shadow
/// test, so that both call the same rays tangent.
#[inline(always)]
pub fn discriminant(a: f64, b: f64, c: f64) -> f64 {
    let four_ac = 4.0 * a * c;
    let err = (-4.0 * a).mul_add(c, four_ac); // rounding error of 4ac
    b.mul_add(b, -four_ac) + err
}

/// Real roots of `a t² + b t + c = 0`, smaller first.
///
/// Uses the cancellation-free form (Numerical Recipes §5.6):
/// `q = -(b + sign(b)·√disc) / 2`, `t₀ = q / a`, `t₁ = c / q`, so neither root
/// loses digits when `b² ≫ 4ac` (a small sphere far away, a ray starting
/// just off a surface). The discriminant is computed as `b² - 4ac` with a
/// fused multiply-add for the product, which keeps tangent rays stable.
/// Returns `None` when there is no real root or `a == 0` (not a quadratic).
#[inline(always)]
pub fn solve_quadratic(a: f64, b: f64, c: f64) -> Option<(f64, f64)> {
    if a == 0.0 {
        return None;
    }
    let disc = discriminant(a, b, c);
    // Negative, infinite or NaN: no roots (two compares; `is_finite` is
    // a dozen integer instructions).
    if !(0.0..f64::INFINITY).contains(&disc) {
        return None;
    }
    let root = disc.sqrt();
    let q = if b < 0.0 { -0.5 * (b - root) } else { -0.5 * (b + root) };
    if q == 0.0 {
        // b = 0 and c = 0: a double root at 0.
        return Some((0.0, 0.0));
    }
    let (t0, t1) = (q / a, c / q);
    Some(if t0 <= t1 { (t0, t1) } else { (t1, t0) })
}

/// Real roots of `c[0] t³ + c[1] t² + c[2] t + c[3] = 0`, ascending, with
/// the count (see the module doc for the method and its guarantees). A zero
/// leading coefficient solves the quadratic (or linear) equation instead.
pub fn solve_cubic(c: [f64; 4]) -> ([f64; 3], usize) {
    match root_bound(&c) {
        Some(b) => cubic_roots_in(c, -b, b),
        None => {
            let mut out = [0.0; 3];
            let n = quadratic_roots_in(c[1], c[2], c[3], f64::NEG_INFINITY, f64::INFINITY, &mut out);
            (out, n)
        }
    }
}

/// Real roots of `c[0] t⁴ + c[1] t³ + c[2] t² + c[3] t + c[4] = 0`,
/// ascending, with the count (double roots twice; see the module doc). A
/// zero leading coefficient solves the cubic instead; so does a leading
/// coefficient so small that the bound on the roots overflows (the root it
/// adds lies beyond the range of `f64`).
pub fn solve_quartic(c: [f64; 5]) -> ([f64; 4], usize) {
    match root_bound(&c) {
        Some(b) => quartic_roots_in(c, -b, b),
        None => {
            let (r, n) = solve_cubic([c[1], c[2], c[3], c[4]]);
            (widen(r), n)
        }
    }
}

/// Real roots in `[lo, hi]` of the cubic `c` (as [`solve_cubic`]),
/// ascending. An empty interval (`lo > hi`, or NaN) has none.
pub fn cubic_roots_in(c: [f64; 4], lo: f64, hi: f64) -> ([f64; 3], usize) {
    let mut out = [0.0; 3];
    let mut n = 0;
    each_cubic_root_in(c, lo, hi, |x| {
        out[n] = x;
        n += 1;
        n < out.len()
    });
    (out, n)
}

/// Hands the roots that [`cubic_roots_in`] lists to `emit`, in the same
/// order, until `emit` returns false: the pieces after it are not solved.
fn each_cubic_root_in(c: [f64; 4], lo: f64, hi: f64, mut emit: impl FnMut(f64) -> bool) {
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return;
    }
    let c = normalized(c);
    if c[0] == 0.0 {
        let mut out = [0.0; 3];
        let n = quadratic_roots_in(c[1], c[2], c[3], lo, hi, &mut out);
        for &x in &out[..n] {
            if !emit(x) {
                return;
            }
        }
        return;
    }
    // Critical points: the derivative's roots, in closed form.
    let mut crit = [0.0; 2];
    let mut m = 0;
    if let Some((a, b)) = solve_quadratic(3.0 * c[0], 2.0 * c[1], c[2]) {
        for x in [a, b] {
            if x > lo && x < hi && (m == 0 || x > crit[m - 1]) {
                crit[m] = x;
                m += 1;
            }
        }
    }
    each_root_on_monotone_pieces(&c, &crit[..m], lo, hi, emit);
}

/// Real roots in `[lo, hi]` of the quartic `c` (as [`solve_quartic`]),
/// ascending, double roots twice. An empty interval has none. Bounded
/// intervals are what the intersection routines pass: only the roots in
/// the ray's clipped interval are searched for.
pub fn quartic_roots_in(c: [f64; 5], lo: f64, hi: f64) -> ([f64; 4], usize) {
    let mut out = [0.0; 4];
    if lo.is_nan() || hi.is_nan() || lo > hi || (lo == 0.0 && clear_of_zero_from_0(&c, hi)) {
        return (out, 0);
    }
    let c = normalized(c);
    if c[0] == 0.0 {
        let (r, n) = cubic_roots_in([c[1], c[2], c[3], c[4]], lo, hi);
        return (widen(r), n);
    }
    let (crit, m) = quartic_critical_points(&c, lo, hi);
    let n = roots_on_monotone_pieces(&c, &crit[..m], lo, hi, &mut out);
    (out, n)
}

/// The smallest root in `[lo, hi]` of the quartic `c` for which `accept`
/// holds (as [`quartic_roots_in`] would list it), solving no piece beyond
/// it: what a closest-hit query needs. The quartic's critical points (the
/// derivative's roots) are found one at a time as the walk reaches them,
/// so a root before the first one costs one cubic piece, not three; the
/// knots, their signs and every solve are those of [`quartic_roots_in`],
/// so the root is the same, bit for bit.
pub fn first_quartic_root_in(c: [f64; 5], lo: f64, hi: f64, accept: impl Fn(f64) -> bool) -> Option<f64> {
    quartic_root_search(c, lo, hi, accept, false)
}

/// Whether [`first_quartic_root_in`] would find a root, for an `accept`
/// that holds on an interval (a ray's `(t_min, t_max)`): the same answer,
/// but a monotone piece with a sign change whose two ends are both
/// accepted answers at once, without polishing its root (which lies
/// between them, so would be accepted too). What a shadow ray needs.
pub fn any_quartic_root_in(c: [f64; 5], lo: f64, hi: f64, accept: impl Fn(f64) -> bool) -> bool {
    quartic_root_search(c, lo, hi, accept, true).is_some()
}

/// [`first_quartic_root_in`]; with `any`, see [`any_quartic_root_in`]
/// (the value returned is then only some point of the piece).
#[inline(always)]
fn quartic_root_search(c: [f64; 5], lo: f64, hi: f64, accept: impl Fn(f64) -> bool, any: bool) -> Option<f64> {
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return None;
    }
    if lo == 0.0 {
        if let Some(settled) = isolated_first_root(&c, hi, &accept, any) {
            return settled;
        }
    }
    search_by_critical_points(c, lo, hi, accept, any)
}

/// [`quartic_root_search`] by the quartic's monotone pieces, whose knots
/// (the derivative's roots) are found one at a time as the walk reaches
/// them.
#[inline(always)]
fn search_by_critical_points(c: [f64; 5], lo: f64, hi: f64, accept: impl Fn(f64) -> bool, any: bool) -> Option<f64> {
    let c = normalized(c);
    if c[0] == 0.0 {
        let (r, n) = cubic_roots_in([c[1], c[2], c[3], c[4]], lo, hi);
        return r[..n].iter().copied().find(|&x| accept(x));
    }
    let derivative = [4.0 * c[0], 3.0 * c[1], 2.0 * c[2], c[3]];
    let (sign, value) = sign_and_value_at(&c, lo);
    let mut walk = FirstRoot {
        c: &c,
        last: (lo, sign, value),
        found: None,
        accept,
        any,
    };
    // The derivative's roots strictly inside and distinct (a double root
    // comes twice) are the quartic's knots, as in `quartic_critical_points`.
    each_cubic_root_in(derivative, lo, hi, |x| {
        if x > lo && x < hi && x > walk.last.0 {
            walk.push(x);
        }
        walk.found.is_none()
    });
    if walk.found.is_none() && hi > lo {
        walk.push(hi);
    }
    if walk.found.is_none() && walk.last.1 == 0 {
        walk.offer(walk.last.0);
    }
    walk.found
}

/// The knots of a quartic's monotone pieces taken one at a time, each
/// settled when the next is known (the rules of
/// [`each_root_on_monotone_pieces`]), keeping the first root `accept` holds for.
struct FirstRoot<'a, A: Fn(f64) -> bool> {
    c: &'a [f64; 5],
    /// The last knot, its sign and value (not yet settled).
    last: (f64, i8, f64),
    found: Option<f64>,
    accept: A,
    /// Existence only: a sign change between two accepted knots settles it.
    any: bool,
}

impl<A: Fn(f64) -> bool> FirstRoot<'_, A> {
    /// The next knot `x`, above the last; settles the last one: a root
    /// there when its value is zero within rounding, else the root of the
    /// piece between them when their signs are opposite. (A double root's
    /// second report, at the same point, cannot change the first accepted.)
    #[inline]
    fn push(&mut self, x: f64) {
        let (sign, value) = sign_and_value_at(self.c, x);
        let (at, at_sign, at_value) = self.last;
        if at_sign == 0 {
            self.offer(at);
        } else if sign == -at_sign {
            if self.any && (self.accept)(at) && (self.accept)(x) {
                self.found = self.found.or(Some(at));
            } else {
                self.offer(bracketed_newton(self.c, (at, at_value), (x, value)));
            }
        }
        self.last = (x, sign, value);
    }

    #[inline]
    fn offer(&mut self, root: f64) {
        if self.found.is_none() && (self.accept)(root) {
            self.found = Some(root);
        }
    }
}

/// Whether the quartic `c` keeps one sign on `[0, w]` by more than the
/// rounding bound the solvers judge signs with: then they find no root
/// there (every knot has that sign), and none need be looked for. A ray
/// that passes a torus's tube at some distance is settled so, without a
/// critical point.
///
/// Why it holds: on `s = u/w ∈ [0, 1]` the quartic is `Σ bⱼ Bⱼ(s)` in the
/// Bernstein basis, a convex combination of its Bernstein coefficients
/// `bⱼ`, so it lies between the least and the largest of them. They are
/// computed from `aₖ = cₖ wᵏ` with a few roundings each (under 16ε of
/// `Σ|aₖ|`), and Horner's bound ([`horner`]) is at most 16ε `Σ|aₖ|` on
/// `[0, w]`; the margin, 64ε `Σ|aₖ|`, covers both twice. NaN or infinite
/// values fail the test (and go to the solver).
#[inline]
fn clear_of_zero_from_0(c: &[f64; 5], w: f64) -> bool {
    let (b, margin) = bernstein_from_0(c, w);
    let (least, largest) = b
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| (l.min(x), h.max(x)));
    least > margin || largest < -margin
}

/// The Bernstein coefficients of the quartic `c` (highest first) on
/// `[0, w]`, and the rounding margin their signs are judged by: 64ε
/// `Σ|aₖ|` of the power coefficients `aₖ = cₖ wᵏ` (see
/// [`clear_of_zero_from_0`]).
#[inline]
fn bernstein_from_0(c: &[f64; 5], w: f64) -> ([f64; 5], f64) {
    let w2 = w * w;
    // Power coefficients in s, lowest first.
    let a = [c[4], c[3] * w, c[2] * w2, c[1] * (w2 * w), c[0] * (w2 * w2)];
    let b = [
        a[0],
        a[0] + 0.25 * a[1],
        a[0] + 0.5 * a[1] + a[2] * (1.0 / 6.0),
        a[0] + 0.75 * a[1] + 0.5 * a[2] + 0.25 * a[3],
        a[0] + a[1] + a[2] + a[3] + a[4],
    ];
    let margin = 64.0 * f64::EPSILON * (a[0].abs() + a[1].abs() + a[2].abs() + a[3].abs() + a[4].abs());
    (b, margin)
}

/// Most halvings of `[0, w]` that [`isolated_first_root`] makes.
const ISOLATION_DEPTH: u32 = 4;

/// [`quartic_root_search`] on `[0, w]` settled by the signs of the
/// quartic's Bernstein coefficients alone, without its critical points:
/// `Some(answer)`, or `None` when the signs cannot settle it (then the
/// search runs as before).
///
/// On a piece of `[0, w]` the number of roots is at most the number of
/// sign changes among the Bernstein coefficients, and of the same parity
/// (Descartes' rule in the Bernstein basis). A piece whose coefficients
/// all clear the rounding margin (as in [`clear_of_zero_from_0`]) and
/// keep one sign holds no root; with one sign change it holds exactly
/// one, a simple root, which bracketed Newton finds between the piece's
/// ends (or, for `any`, whose existence settles the answer when both ends
/// are accepted); with more the piece is halved (de Casteljau), nearer
/// half first, up to [`ISOLATION_DEPTH`] times. Pieces are settled in
/// order, so the first accepted root found is the first there is. A
/// coefficient within the margin of 0 (a root at a piece's end, a tangent
/// ray's double root, a near miss) or a piece still undecided at the
/// bottom depth gives `None`.
///
/// Why the signs are those of the exact coefficients: the coefficients
/// `aₖ = cₖ wᵏ` and their Bernstein combination are within 16ε `Σ|aₖ|` of
/// the exact ones, and each halving averages coefficients (convex
/// combinations, each adding at most 4ε of that sum), so at the bottom
/// depth the error is below 32ε `Σ|aₖ|`, half the margin. The root is
/// then the one the critical-point search finds, to the last ulps of
/// Newton's convergence; the answers (root or none, accepted or not) are
/// the same.
#[inline]
fn isolated_first_root(c: &[f64; 5], w: f64, accept: &impl Fn(f64) -> bool, any: bool) -> Option<Option<f64>> {
    let (whole, margin) = bernstein_from_0(c, w);
    if !margin.is_finite() {
        return None;
    }
    // The piece being settled, kept in registers (most calls settle the
    // whole interval at once, and reading it back from a stack slot just
    // written missed store-to-load forwarding), and the far halves still
    // to settle, the nearest on top: coefficients, ends, depth.
    let mut piece = (whole, 0.0, w, 0u32);
    let mut stack = [([0.0; 5], 0.0, 0.0, 0u32); ISOLATION_DEPTH as usize];
    let mut pending = 0;
    loop {
        let (b, x0, x1, depth) = piece;
        // (A NaN coefficient is not clear either.)
        if !b.iter().all(|x| x.abs() > margin) {
            return None;
        }
        let changes = b.windows(2).filter(|p| (p[0] > 0.0) != (p[1] > 0.0)).count();
        match changes {
            0 => {}
            1 => {
                let cn = normalized(*c);
                let ((s0, f0), (s1, f1)) = (sign_and_value_at(&cn, x0), sign_and_value_at(&cn, x1));
                if s0 == 0 || s1 != -s0 {
                    return None;
                }
                if any && accept(x0) && accept(x1) {
                    return Some(Some(x0));
                }
                let root = bracketed_newton(&cn, (x0, f0), (x1, f1));
                if accept(root) {
                    return Some(Some(root));
                }
            }
            _ if depth == ISOLATION_DEPTH => return None,
            _ => {
                // de Casteljau at the middle: the far half kept for later,
                // the near one settled next.
                let m1 = [0, 1, 2, 3].map(|i| 0.5 * (b[i] + b[i + 1]));
                let m2 = [0, 1, 2].map(|i| 0.5 * (m1[i] + m1[i + 1]));
                let m3 = [0.5 * (m2[0] + m2[1]), 0.5 * (m2[1] + m2[2])];
                let m4 = 0.5 * (m3[0] + m3[1]);
                let xm = 0.5 * (x0 + x1);
                // (At most one far half per depth is pending.)
                stack[pending] = ([m4, m3[1], m2[2], m1[3], b[4]], xm, x1, depth + 1);
                pending += 1;
                piece = ([b[0], m1[0], m2[0], m3[0], m4], x0, xm, depth + 1);
                continue;
            }
        }
        // Settled without a root: on to the nearest piece left.
        if pending == 0 {
            return Some(None);
        }
        pending -= 1;
        piece = stack[pending];
    }
}

/// The distinct critical points of the quartic `c` (non-zero leading
/// coefficient) strictly inside `(lo, hi)`, ascending.
fn quartic_critical_points(c: &[f64; 5], lo: f64, hi: f64) -> ([f64; 3], usize) {
    let derivative = [4.0 * c[0], 3.0 * c[1], 2.0 * c[2], c[3]];
    let (all, k) = cubic_roots_in(derivative, lo, hi);
    // Strictly inside and distinct (the cubic reports double roots twice).
    let mut crit = [0.0; 3];
    let mut m = 0;
    for &x in &all[..k] {
        if x > lo && x < hi && (m == 0 || x > crit[m - 1]) {
            crit[m] = x;
            m += 1;
        }
    }
    (crit, m)
}

/// A magnitude below which the polynomial `c` (highest power first) has no
/// root: `|c₀| / (|c₀| + max |cₖ|)` for the constant term `c₀` (Cauchy's
/// bound on the roots of the reversed polynomial), less a few ulps for its
/// rounding; 0 when `c₀ = 0`, and ignored (by `max`) when NaN.
#[inline]
fn root_floor<const N: usize>(c: &[f64; N]) -> f64 {
    let Some((&c0, rest)) = c.split_last() else {
        return 0.0;
    };
    let largest = rest.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    c0.abs() / (c0.abs() + largest) * (1.0 - 4.0 * f64::EPSILON)
}

/// A bound `B` with every root in `(−B, B)` (Fujiwara's, widened by 1 %),
/// or `None` when the leading coefficient is zero or too small for `B` to
/// be finite. For `c[0] tⁿ = 0` (every other coefficient zero) it is 1.
fn root_bound(c: &[f64]) -> Option<f64> {
    let n = c.len() - 1;
    let lead = c[0];
    if lead == 0.0 {
        return None;
    }
    let mut b = 0.0f64;
    for (k, &ck) in c.iter().enumerate().skip(1) {
        let ratio = (ck / lead).abs() / if k == n { 2.0 } else { 1.0 };
        b = b.max(ratio.powf(1.0 / k as f64));
    }
    let b = 2.02 * b;
    if !b.is_finite() {
        return None;
    }
    Some(if b > 0.0 { b } else { 1.0 })
}

/// The coefficients scaled by a power of two (exactly, so the roots do not
/// change) to make the largest about 1: the squares and products of the
/// derivative's quadratic then neither overflow nor underflow.
fn normalized<const N: usize>(c: [f64; N]) -> [f64; N] {
    let largest = c.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if largest == 0.0 || !largest.is_finite() {
        return c;
    }
    // The binary exponent from the bits (no libm call); subnormals count
    // as the smallest normal exponent, which the clamp then keeps.
    let exponent = (((largest.to_bits() >> 52) & 0x7ff) as i32 - 1023).clamp(-1020, 1020);
    let scale = f64::from_bits(((1023 - exponent) as u64) << 52);
    c.map(|x| x * scale)
}

/// Three roots as four (the last slot unused).
fn widen(r: [f64; 3]) -> [f64; 4] {
    [r[0], r[1], r[2], 0.0]
}

/// Roots of `a t² + b t + c` in `[lo, hi]` into `out`, ascending; the
/// linear equation when `a == 0`. Returns the count.
fn quadratic_roots_in(a: f64, b: f64, c: f64, lo: f64, hi: f64, out: &mut [f64]) -> usize {
    let mut n = 0;
    let mut keep = |x: f64| {
        if x >= lo && x <= hi {
            out[n] = x;
            n += 1;
        }
    };
    if a == 0.0 {
        if b != 0.0 {
            keep(-c / b);
        }
    } else if let Some((x0, x1)) = solve_quadratic(a, b, c) {
        keep(x0);
        keep(x1);
    }
    n
}

/// Value, derivative and a bound on the rounding error of the value, of the
/// polynomial `c` (highest degree first) at `t`, by Horner's rule. The bound
/// is `4n·ε·Σ|cᵢ||t|ⁱ`, twice the textbook `γ₂ₙ` bound (Higham, "Accuracy
/// and Stability of Numerical Algorithms", §5.1), which leaves room for
/// coefficients that are themselves a few roundings off.
#[inline]
pub(crate) fn horner<const N: usize>(c: &[f64; N], t: f64) -> (f64, f64, f64) {
    let (mut p, mut dp, mut size) = (c[0], 0.0, c[0].abs());
    let at = t.abs();
    for &ck in &c[1..] {
        dp = dp * t + p;
        p = p * t + ck;
        size = size * at + ck.abs();
    }
    let n = (c.len() - 1) as f64;
    (p, dp, 4.0 * n * f64::EPSILON * size)
}

/// The sign of `c` at `t` (±1, or 0 when the value is within its
/// rounding bound of zero) and the value itself.
#[inline]
fn sign_and_value_at<const N: usize>(c: &[f64; N], t: f64) -> (i8, f64) {
    let (p, _, bound) = horner(c, t);
    let sign = if p.abs() <= bound || !p.is_finite() {
        0
    } else if p > 0.0 {
        1
    } else {
        -1
    };
    (sign, p)
}

/// The roots of `c` in `[lo, hi]`, given its critical points in `(lo, hi)`
/// (sorted, distinct), into `out` (ascending); returns the count.
fn roots_on_monotone_pieces<const N: usize>(c: &[f64; N], crit: &[f64], lo: f64, hi: f64, out: &mut [f64]) -> usize {
    let mut n = 0;
    each_root_on_monotone_pieces(c, crit, lo, hi, |x| {
        out[n] = x;
        n += 1;
        n < out.len()
    });
    n
}

/// Hands the roots of `c` in `[lo, hi]` to `emit` in ascending order, given
/// its critical points in `(lo, hi)` (sorted, distinct), until `emit`
/// returns false.
///
/// Between consecutive knots (`lo`, the critical points, `hi`) the
/// polynomial is monotone: a piece whose ends have opposite signs holds one
/// root, found by [`bracketed_newton`]; a knot whose value is zero within
/// rounding is a root itself, emitted twice at a critical point where the
/// sign does not change across it (a double root). Pieces after the one
/// where `emit` stops are not solved.
fn each_root_on_monotone_pieces<const N: usize>(
    c: &[f64; N],
    crit: &[f64],
    lo: f64,
    hi: f64,
    mut emit: impl FnMut(f64) -> bool,
) {
    let mut knots = [0.0; 5];
    let mut signs = [0i8; 5];
    let mut values = [0.0; 5];
    let mut k = 0;
    let mut add = |x: f64, knots: &mut [f64; 5], signs: &mut [i8; 5], values: &mut [f64; 5]| {
        knots[k] = x;
        (signs[k], values[k]) = sign_and_value_at(c, x);
        k += 1;
    };
    add(lo, &mut knots, &mut signs, &mut values);
    for &x in crit {
        add(x, &mut knots, &mut signs, &mut values);
    }
    if hi > lo {
        add(hi, &mut knots, &mut signs, &mut values);
    }
    for i in 0..k {
        if signs[i] == 0 {
            if !emit(knots[i]) {
                return;
            }
            let interior = i > 0 && i + 1 < k;
            if interior && signs[i - 1] != 0 && signs[i - 1] == signs[i + 1] && !emit(knots[i]) {
                return;
            }
        } else if i + 1 < k
            && signs[i + 1] == -signs[i]
            && !emit(bracketed_newton(
                c,
                (knots[i], values[i]),
                (knots[i + 1], values[i + 1]),
            ))
        {
            return;
        }
    }
}

/// Most iterations of [`bracketed_newton`], a cap that only pathological
/// brackets reach. Its bisection ([`split`]) first halves the exponent
/// range (at most 11 splits for any `f64` bracket), then the mantissa (at
/// most 53 more); every Newton step in between is less than 0.4 of the
/// step before, and near a simple root they converge quadratically, in a
/// handful of steps. At the cap the current point, inside the bracket, is
/// returned.
const MAX_ITERATIONS: usize = 200;

/// A point strictly inside `(a, b)` (a < b) that halves the bracket: 0 when
/// it straddles zero, the geometric mean when the ends differ by more than
/// a factor 4 (so a bracket such as [1e-300, 1e150] shrinks by exponents,
/// not by 500 halvings), else the midpoint. `floor` is a magnitude below
/// which no root lies ([`root_floor`]): a near end closer to 0 than that is
/// taken there, so that a bracket from 0 is not split at 1e-154 first.
#[inline]
fn split(a: f64, b: f64, floor: f64) -> f64 {
    if a < 0.0 && b > 0.0 {
        return 0.0;
    }
    // Both ends on one side of zero (one may be zero): magnitudes and side.
    let (near, far, side) = if b <= 0.0 { (-b, -a, -1.0) } else { (a, b, 1.0) };
    let near = near.max(floor).max(f64::MIN_POSITIVE);
    if far > 4.0 * near {
        side * (near.sqrt() * far.sqrt())
    } else {
        0.5 * (a + b)
    }
}

/// The root of `c` in `(a, b)`, given the values `fa`, `fb` at the ends
/// (non-zero, of opposite signs): Newton's method kept inside the
/// shrinking bracket. It starts at the secant point of the bracket (on a
/// monotone piece, usually a few digits from the root, where the midpoint
/// may be far from it). A Newton step that would leave the bracket, or
/// would not be less than 0.4 of the previous step, is replaced by the
/// secant point of the current bracket when that lies well inside it (in
/// its middle 90 %), else by a split (bisection), and never by two secant
/// points in a row (regula falsi can creep from one end): so steps shrink
/// at least geometrically, no forced bisection slows the quadratic
/// convergence near the root, and the bracket keeps holding the root.
/// Stops when the step falls below an ulp or the bracket cannot shrink
/// further. A split never goes nearer 0 than [`root_floor`]: a torus's
/// brackets often start at 0, and splitting those at the geometric mean
/// with the least positive double cost five wasted steps (1e-154, 1e-78,
/// … 1e-5) before Newton could start.
fn bracketed_newton<const N: usize>(c: &[f64; N], (mut a, mut fa): (f64, f64), (mut b, mut fb): (f64, f64)) -> f64 {
    let rising = fa < 0.0;
    let floor = root_floor(c);
    let split = |a: f64, b: f64| split(a, b, floor);
    // The secant point of [a, b] when it lies in the bracket's middle 90 %.
    let secant = |a: f64, fa: f64, b: f64, fb: f64| {
        let x = a - fa * ((b - a) / (fb - fa));
        let margin = 0.05 * (b - a);
        (x > a + margin && x < b - margin).then_some(x)
    };
    let mut x = secant(a, fa, b, fb).unwrap_or_else(|| split(a, b));
    let mut last_step = b - a;
    let mut last_was_secant = true;
    for _ in 0..MAX_ITERATIONS {
        let (p, dp, noise) = horner(c, x);
        if p == 0.0 {
            return x;
        }
        // Zero to the rounding of the evaluation: one last Newton step
        // (for a simple root, from this close, it lands within ulps of the
        // computed root), then stop, since further values are noise (a
        // double root's neighbourhood, where Newton converges only
        // linearly, no longer takes dozens of steps).
        if p.abs() <= noise {
            let last = x - p / dp;
            return if last > a && last < b { last } else { x };
        }
        // Keep the root between a (fa's side) and b.
        if (p > 0.0) == rising {
            (b, fb) = (x, p);
        } else {
            (a, fa) = (x, p);
        }
        let newton = x - p / dp;
        let inside = newton > a && newton < b;
        // A Newton step of an ulp or two: converged.
        if inside && (newton - x).abs() <= 2.0 * f64::EPSILON * x.abs() {
            return newton;
        }
        // A Newton step not well below half the one before is replaced:
        // Newton creeping far from a root (halving x each step where a t²
        // term dominates, 3/4 of it on t⁴) would otherwise take hundreds of
        // steps. Near a simple root Newton converges quadratically and
        // passes this test.
        let step_ok = inside && (newton - x).abs() <= 0.4 * last_step.abs();
        let next = if step_ok {
            last_was_secant = false;
            newton
        } else {
            match (!last_was_secant).then(|| secant(a, fa, b, fb)).flatten() {
                Some(s) => {
                    last_was_secant = true;
                    s
                }
                None => {
                    last_was_secant = false;
                    split(a, b)
                }
            }
        };
        last_step = next - x;
        if next == x || next <= a || next >= b {
            return x;
        }
        x = next;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simple_roots() {
        assert_eq!(solve_quadratic(1.0, -3.0, 2.0), Some((1.0, 2.0)));
        assert_eq!(solve_quadratic(1.0, 0.0, 1.0), None);
        assert_eq!(solve_quadratic(0.0, 1.0, 1.0), None);
        assert_eq!(solve_quadratic(1.0, 0.0, 0.0), Some((0.0, 0.0)));
    }

    #[test]
    fn no_cancellation_for_widely_separated_roots() {
        // Roots 1e-9 and 1e9: the naive formula returns 0 for the small one.
        let (t0, t1) = solve_quadratic(1.0, -(1e9 + 1e-9), 1.0).unwrap();
        assert!((t0 - 1e-9).abs() / 1e-9 < 1e-12, "{t0}");
        assert!((t1 - 1e9).abs() / 1e9 < 1e-12);
    }

    #[test]
    fn tangent_double_root() {
        // (t - 3)² = t² - 6t + 9
        let (t0, t1) = solve_quadratic(1.0, -6.0, 9.0).unwrap();
        assert_eq!((t0, t1), (3.0, 3.0));
    }

    /// Coefficients (highest first) of the monic polynomial with these roots.
    fn from_roots<const N: usize>(roots: [f64; N]) -> Vec<f64> {
        let mut c = vec![1.0];
        for r in roots {
            let mut next = vec![0.0; c.len() + 1];
            for (i, &ci) in c.iter().enumerate() {
                next[i] += ci;
                next[i + 1] -= ci * r;
            }
            c = next;
        }
        c
    }

    /// Every root [`solve_quartic`] finds lies at least [`root_floor`] from
    /// 0, on quartics with random roots at scales from 1e-6 to 1e6.
    #[test]
    fn no_root_below_the_floor() {
        let mut rng = crate::render::sampling::PixelRng::from_state(7);
        let mut next = || rng.next_f64();
        let mut tight = 0;
        for _ in 0..20_000 {
            let roots = [0; 4].map(|_| (next() - 0.5) * 10f64.powf(12.0 * next() - 6.0));
            let c = quartic(roots);
            let floor = root_floor(&c);
            let (found, n) = solve_quartic(c);
            for &x in &found[..n] {
                assert!(x.abs() >= floor, "{c:?}: root {x} below {floor}");
                tight += usize::from(x.abs() < 4.0 * floor);
            }
        }
        assert!(tight > 100, "the floor was near a root only {tight} times");
    }

    fn quartic(roots: [f64; 4]) -> [f64; 5] {
        from_roots(roots).try_into().unwrap()
    }

    fn assert_roots(found: &[f64], expected: &[f64], rel: f64) {
        assert_eq!(found.len(), expected.len(), "{found:?} vs {expected:?}");
        for (f, e) in found.iter().zip(expected) {
            assert!((f - e).abs() <= rel * e.abs().max(1.0), "{found:?} vs {expected:?}");
        }
    }

    #[test]
    fn cubic_known_roots() {
        let (r, n) = solve_cubic([1.0, -6.0, 11.0, -6.0]);
        assert_roots(&r[..n], &[1.0, 2.0, 3.0], 1e-14);
        // t³ − 1: one real root.
        let (r, n) = solve_cubic([1.0, 0.0, 0.0, -1.0]);
        assert_roots(&r[..n], &[1.0], 1e-15);
        // (t − 2)³: a triple root, once, to ∛ε.
        let (r, n) = solve_cubic([1.0, -6.0, 12.0, -8.0]);
        assert!(n >= 1 && r[..n].iter().all(|x| (x - 2.0).abs() < 1e-4), "{:?}", &r[..n]);
        // Leading zero: the quadratic 2t² − 8.
        let (r, n) = solve_cubic([0.0, 2.0, 0.0, -8.0]);
        assert_roots(&r[..n], &[-2.0, 2.0], 1e-15);
        // Negative leading coefficient, scaled: −1e-7 (t+1)(t−1)(t−5).
        let c: Vec<f64> = from_roots([-1.0, 1.0, 5.0]).iter().map(|x| -1e-7 * x).collect();
        let (r, n) = solve_cubic(c.try_into().unwrap());
        assert_roots(&r[..n], &[-1.0, 1.0, 5.0], 1e-13);
    }

    #[test]
    fn quartic_simple_and_no_roots() {
        let (r, n) = solve_quartic(quartic([1.0, 2.0, 3.0, 4.0]));
        assert_roots(&r[..n], &[1.0, 2.0, 3.0, 4.0], 1e-13);
        // (t² + 1)(t² + 4)
        assert_eq!(solve_quartic([1.0, 0.0, 5.0, 0.0, 4.0]).1, 0);
        // (t² + 1)(t − 2)(t + 3): two of four real.
        let (r, n) = solve_quartic([1.0, 1.0, -5.0, 1.0, -6.0]);
        assert_roots(&r[..n], &[-3.0, 2.0], 1e-14);
        // Leading zero: the cubic.
        let (r, n) = solve_quartic([0.0, 1.0, -6.0, 11.0, -6.0]);
        assert_roots(&r[..n], &[1.0, 2.0, 3.0], 1e-14);
    }

    #[test]
    fn quartic_close_roots_are_separated() {
        let (r, n) = solve_quartic(quartic([1.0, 1.0 + 1e-6, 3.0, -2.0]));
        // The coefficients' own rounding moves the close pair by ~1e-10.
        assert_roots(&r[..n], &[-2.0, 1.0, 1.0 + 1e-6, 3.0], 1e-9);
        assert!(r[2] > r[1]);
    }

    #[test]
    fn quartic_double_root_reported_twice() {
        // (t − 1)²(t − 3)(t + 2), exact in binary.
        let (r, n) = solve_quartic(quartic([1.0, 1.0, 3.0, -2.0]));
        assert_roots(&r[..n], &[-2.0, 1.0, 1.0, 3.0], 1e-14);
        // (t − 0.1)²(t − 0.7)(t + 0.3): the double root is not exact in
        // binary; it is found at the critical point, far better than √ε.
        let (r, n) = solve_quartic(quartic([0.1, 0.1, 0.7, -0.3]));
        assert_roots(&r[..n], &[-0.3, 0.1, 0.1, 0.7], 1e-12);
        // Two double roots: (t − 2)²(t + 1)².
        let (r, n) = solve_quartic(quartic([2.0, 2.0, -1.0, -1.0]));
        assert_roots(&r[..n], &[-1.0, -1.0, 2.0, 2.0], 1e-14);
    }

    #[test]
    fn quartic_roots_of_very_different_magnitudes() {
        let roots = [1e-3, 1.0, 1e3, 1e6];
        let (r, n) = solve_quartic(quartic(roots));
        assert_eq!(n, 4);
        for (f, e) in r.iter().zip(roots) {
            assert!((f - e).abs() <= 1e-12 * e, "{r:?}");
        }
        // Scaled coefficients (a huge leading one) change nothing.
        let c = quartic([-5e-4, 2e-4, 7.0, 3e5]).map(|x| x * 1e200);
        let (r, n) = solve_quartic(c);
        assert_roots(&r[..n], &[-5e-4, 2e-4, 7.0, 3e5], 1e-12);
        // A tiny leading coefficient: t(1e-30 t³ + ... ) keeps the moderate roots.
        let (r, n) = solve_quartic([1e-300, 0.0, 1.0, -3.0, 2.0]);
        assert_roots(&r[..n], &[1.0, 2.0], 1e-14);
    }

    #[test]
    fn quartic_roots_in_an_interval_only() {
        let c = quartic([1.0, 2.0, 3.0, 4.0]);
        let (r, n) = quartic_roots_in(c, 1.5, 3.5);
        assert_roots(&r[..n], &[2.0, 3.0], 1e-14);
        // Ends on roots count them; an empty interval has none.
        let (r, n) = quartic_roots_in(c, 2.0, 3.0);
        assert_roots(&r[..n], &[2.0, 3.0], 1e-14);
        assert_eq!(quartic_roots_in(c, 3.0, 2.0).1, 0);
        assert_eq!(quartic_roots_in(c, f64::NAN, 2.0).1, 0);
        let (r, n) = quartic_roots_in(c, 2.5, 2.5);
        assert_eq!((n, r[0]), (0, 0.0));
    }

    /// A reproducible generator of uniforms in [−0.5, 0.5) (an LCG's top 53 bits).
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// Every reported root has a residual within Horner's bound; every
    /// sign change between dense samples (clear of the rounding bound) has
    /// a reported root between them.
    #[test]
    fn random_quartics_miss_no_sign_change() {
        let mut rnd = uniform(12345);
        for _ in 0..2000 {
            let scale = 10f64.powf(rnd() * 8.0);
            let c = [1.0, rnd() * 10.0, rnd() * 30.0, rnd() * 50.0, rnd() * 20.0].map(|x| x * scale);
            let (r, n) = quartic_roots_in(c, -6.0, 6.0);
            for &x in &r[..n] {
                let (p, dp, bound) = horner(&c, x);
                // A simple root within a few ulps of x; a double root within √bound.
                let ok = p.abs() <= bound || (p / dp).abs() <= 8.0 * f64::EPSILON * x.abs().max(1.0);
                assert!(ok, "{c:?}: root {x}, p {p}, bound {bound}");
            }
            let samples = 4000;
            let at = |i: usize| -6.0 + 12.0 * i as f64 / samples as f64;
            let mut prev = (at(0), horner(&c, at(0)));
            for i in 1..=samples {
                let x = at(i);
                let h = horner(&c, x);
                let clear = prev.1 .0.abs() > prev.1 .2 && h.0.abs() > h.2;
                if clear && (prev.1 .0 > 0.0) != (h.0 > 0.0) {
                    assert!(
                        r[..n].iter().any(|&root| root >= prev.0 && root <= x),
                        "{c:?}: sign change in [{}, {x}] missed: {:?}",
                        prev.0,
                        &r[..n]
                    );
                }
                prev = (x, h);
            }
        }
    }

    #[test]
    fn clear_of_zero_only_where_no_root_is() {
        // Quartics with four real roots spread around [0, 2], scaled and
        // shifted up or down: whenever the Bernstein test says "clear",
        // the full solver finds nothing, and no dense sample changes sign;
        // the test says "clear" for many of them (it is not vacuous), and
        // never for a quartic with a sign change in the interval.
        let mut state = 0x1234_5678_9abc_def1u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut clear, mut changing) = (0, 0);
        for _ in 0..20_000 {
            let roots = [0.0; 4].map(|_| next() * 6.0 - 2.0);
            let mut c = quartic(roots);
            c[4] += (next() - 0.5) * 4.0;
            let scale = 10f64.powf(next() * 6.0 - 3.0);
            let c = c.map(|x| x * scale);
            let w = 2.0 * next();
            let samples = (0..=400).map(|i| horner(&c, w * i as f64 / 400.0).0);
            let sign_change = samples.clone().any(|v| v < 0.0) && samples.clone().any(|v| v > 0.0);
            if clear_of_zero_from_0(&c, w) {
                clear += 1;
                assert!(!sign_change, "{c:?} on [0, {w}]");
                // The solver, which skips nothing, agrees.
                let (_, n) = quartic_roots_in_without_cull(c, 0.0, w);
                assert_eq!(n, 0, "{c:?} on [0, {w}]");
            } else if sign_change {
                changing += 1;
            }
        }
        assert!(
            clear > 5_000 && changing > 1_000,
            "clear {clear}, with a sign change {changing}"
        );
    }

    /// [`quartic_roots_in`] as it would run without the Bernstein test.
    fn quartic_roots_in_without_cull(c: [f64; 5], lo: f64, hi: f64) -> ([f64; 4], usize) {
        let mut out = [0.0; 4];
        let c = normalized(c);
        let (crit, m) = quartic_critical_points(&c, lo, hi);
        let n = roots_on_monotone_pieces(&c, &crit[..m], lo, hi, &mut out);
        (out, n)
    }

    #[test]
    fn first_root_is_the_first_accepted_in_the_list() {
        let c = quartic([1.0, 1.0, 3.0, -2.0]);
        // Simple roots come back to a few ulps (the module's guarantee).
        let near =
            |found: Option<f64>, root: f64| found.is_some_and(|x| (x - root).abs() <= 4.0 * f64::EPSILON * root.abs());
        assert!(near(first_quartic_root_in(c, -5.0, 5.0, |_| true), -2.0));
        assert!(near(first_quartic_root_in(c, -5.0, 5.0, |x| x > -2.0), 1.0));
        assert!(near(first_quartic_root_in(c, -5.0, 5.0, |x| x > 1.0 + 1e-9), 3.0));
        assert_eq!(first_quartic_root_in(c, -5.0, 2.5, |x| x > 1.0), None);
        assert_eq!(first_quartic_root_in(c, 5.0, 2.5, |_| true), None);
    }

    /// Where the Bernstein signs settle a search from 0 they give the
    /// critical-point search's answer: no root, or the same first accepted
    /// root to Newton's last ulps, and the same existence; on random
    /// quartics with four, two or no real roots, double roots among them,
    /// scaled and shifted, and random acceptance intervals. Most searches
    /// are settled so (the test fails if the shortcut stops working).
    #[test]
    fn isolated_roots_are_the_critical_point_search_roots() {
        let mut rnd = uniform(4242);
        let (mut settled, mut with_root, mut total) = (0, 0, 0);
        for i in 0..40_000 {
            let mut r = [
                rnd() * 4.0 + 1.5,
                rnd() * 4.0 + 1.5,
                rnd() * 4.0 + 1.5,
                rnd() * 4.0 + 1.5,
            ];
            if i % 5 == 0 {
                r[1] = r[0]; // a double root (a tangent ray)
            }
            let mut c = quartic(r);
            c[4] += [0.0, rnd() * 3.0, rnd() * 0.01][i % 3];
            let scale = [1.0, 1e-6, 1e5][i % 3];
            let c = c.map(|x| x * scale);
            let hi = rnd() * 6.0 + 3.5;
            let (t_min, t_max) = (rnd().abs() * 3.0, 2.0 + rnd().abs() * 8.0);
            let accept = |x: f64| x > t_min && x < t_max;
            total += 1;
            for any in [false, true] {
                let Some(isolated) = isolated_first_root(&c, hi, &accept, any) else {
                    continue;
                };
                let searched = search_by_critical_points(c, 0.0, hi, accept, any);
                if any {
                    assert_eq!(isolated.is_some(), searched.is_some(), "{c:?} on [0, {hi}]");
                    continue;
                }
                settled += 1;
                with_root += usize::from(isolated.is_some());
                match (isolated, searched) {
                    (Some(a), Some(b)) => {
                        // Each is within the rounding noise's reach of the
                        // root: |p| ≤ noise there, so |x − root| ≲ noise / |p'|.
                        let (_, dp, noise) = horner(&normalized(c), b);
                        let reach = 4.0 * noise / dp.abs() + 4.0 * f64::EPSILON * b.abs();
                        assert!((a - b).abs() <= reach, "{a} vs {b} (reach {reach}): {c:?}");
                    }
                    (None, None) => {}
                    other => panic!("{other:?} for {c:?} on [0, {hi}] accepting ({t_min}, {t_max})"),
                }
            }
        }
        assert!(
            settled > total / 2 && with_root > total / 4,
            "{settled} settled, {with_root} with a root, of {total}"
        );
    }

    /// The existence query answers as the closest-root query, for random
    /// quartics (many with roots in the interval) and acceptance intervals.
    #[test]
    fn any_root_answers_as_the_first_root() {
        let mut rnd = uniform(777);
        let (mut found, mut shortcut_possible) = (0, 0);
        for _ in 0..20_000 {
            // Four real roots around [−2, 2], or a perturbed quartic.
            let r = [rnd() * 4.0, rnd() * 4.0, rnd() * 4.0, rnd() * 4.0];
            let mut c = quartic(r);
            c[4] += rnd() * 2.0;
            let (lo, hi) = (rnd() * 6.0, rnd() * 6.0 + 1.0);
            let (t_min, t_max) = (rnd() * 4.0, rnd() * 8.0);
            let accept = |x: f64| x > t_min && x < t_max;
            let first = first_quartic_root_in(c, lo, hi, accept);
            assert_eq!(
                any_quartic_root_in(c, lo, hi, accept),
                first.is_some(),
                "{c:?} on [{lo}, {hi}]"
            );
            found += usize::from(first.is_some());
            shortcut_possible += usize::from(first.is_some_and(|x| x > t_min + 1.0 && x < t_max - 1.0));
        }
        assert!(
            found > 1500 && shortcut_possible > 300,
            "{found} found, {shortcut_possible} well inside"
        );
    }
}
