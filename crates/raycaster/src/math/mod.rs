//! Numeric building blocks: vector aliases, floating-point error helpers,
//! transforms, polynomial root solvers, intervals and compiled expressions.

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
