//! Polynomial root solvers used by the closed-form intersection routines.

/// Real roots of `a t² + b t + c = 0`, smaller first.
///
/// Uses the cancellation-free form (Numerical Recipes §5.6):
/// `q = -(b + sign(b)·√disc) / 2`, `t₀ = q / a`, `t₁ = c / q`, so neither root
/// loses digits when `b² ≫ 4ac` (a small sphere far away, a ray starting
/// just off a surface). The discriminant is computed as `b² - 4ac` with a
/// fused multiply-add for the product, which keeps tangent rays stable.
/// Returns `None` when there is no real root or `a == 0` (not a quadratic).
#[inline]
pub fn solve_quadratic(a: f64, b: f64, c: f64) -> Option<(f64, f64)> {
    if a == 0.0 {
        return None;
    }
    // disc = b² - 4ac, with the product 4ac rounded once (Kahan's trick).
    let four_ac = 4.0 * a * c;
    let err = (-4.0 * a).mul_add(c, four_ac); // rounding error of 4ac
    let disc = b.mul_add(b, -four_ac) + err;
    if disc < 0.0 || !disc.is_finite() {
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
}
