//! Numeric building blocks: vector aliases, floating-point error helpers,
//! transforms, polynomial root solvers, intervals and compiled expressions.

pub mod elementary;
pub mod expr;
pub mod interval;
pub mod interval_search;
pub mod roots;
pub mod transform;

pub use expr::{Expr, ExprError};
pub use interval::Interval;
pub use transform::Transform;

/// 3-vector of `f64`: points, directions, normals. The renderer works in
/// double precision so that huge and tiny scenes keep their detail.
pub type Vec3 = glam::DVec3;
/// 2-vector of `f64`: surface (u, v) and barycentric coordinates.
pub type Vec2 = glam::DVec2;
/// Linear RGB colour in [0, ∞).
pub type Color = glam::DVec3;

/// Relative rounding-error scale used by the intersection routines to bound
/// the error of a computed hit point: a generous multiple of the unit
/// roundoff, so that bounds of the form `ERROR_SCALE · |p|` are conservative
/// for every routine in `shapes/` (each does fewer than a dozen dependent
/// floating-point operations after its final re-projection onto the surface).
pub const ERROR_SCALE: f64 = 64.0 * f64::EPSILON;

/// Largest absolute component of `v`.
#[inline]
pub fn max_abs(v: Vec3) -> f64 {
    v.abs().max_element()
}

/// `x.floor()`, exactly, without a call: the portable build has no SSE4.1
/// rounding instruction, so `f64::floor` is a libm call (the interval sine
/// and cosine of the implicit surfaces spent 2 % of their time in `floor`
/// and `ceil`). Truncation through `i64` is exact below 2⁵², where every
/// `f64` is an integer already (and NaN and ±∞ pass through); an integer,
/// −0 included, is returned as it is.
#[inline]
pub fn floor(x: f64) -> f64 {
    if x.is_nan() || x.abs() >= 4_503_599_627_370_496.0 {
        return x;
    }
    let t = x as i64 as f64;
    if t == x {
        x
    } else if t > x {
        t - 1.0
    } else {
        t
    }
}

/// `x.ceil()`, exactly, without a call (see [`floor`]).
#[inline]
pub fn ceil(x: f64) -> f64 {
    -floor(-x)
}

/// An orthonormal pair (tangent, bitangent) perpendicular to the unit vector `n`
/// (Duff et al., "Building an Orthonormal Basis, Revisited", 2017).
#[inline]
pub fn orthonormal_basis(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_and_ceil_match_the_library_bit_for_bit() {
        let mut values = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.5,
            -2.5,
            4_503_599_627_370_495.5,
            -4_503_599_627_370_495.5,
            4_503_599_627_370_496.0,
            9.0e15,
            -9.0e15,
            1e300,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MAX,
            f64::MIN,
        ];
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..100_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            // Random bits: every binade, both signs.
            let x = f64::from_bits(state);
            if x.is_finite() {
                values.push(x);
                values.push(x.abs().sqrt().copysign(x));
            }
        }
        for x in values {
            assert_eq!(floor(x).to_bits(), x.floor().to_bits(), "floor {x:e}");
            assert_eq!(ceil(x).to_bits(), x.ceil().to_bits(), "ceil {x:e}");
        }
        assert!(floor(f64::NAN).is_nan() && ceil(f64::NAN).is_nan());
    }

    #[test]
    fn basis_is_orthonormal_for_awkward_normals() {
        for n in [
            Vec3::Z,
            -Vec3::Z,
            Vec3::X,
            Vec3::new(1e-12, 0.0, -1.0).normalize(),
            Vec3::new(0.3, -0.4, 0.5).normalize(),
        ] {
            let (t, b) = orthonormal_basis(n);
            assert!((t.length() - 1.0).abs() < 1e-12);
            assert!((b.length() - 1.0).abs() < 1e-12);
            assert!(t.dot(n).abs() < 1e-12 && b.dot(n).abs() < 1e-12 && t.dot(b).abs() < 1e-12);
        }
    }
}
