//! The Phong illumination terms of the scene-format contract:
//! `ambient·ka·colour + Σ light·(kd·colour·max(0, N·L) + ks·specular_color·max(0, R·V)^shininess)`.

use super::Material;
use crate::math::{Color, Vec3};

/// The ambient term `ambient · ka · colour`.
#[inline]
pub fn ambient(global: Color, m: &Material, base: Color) -> Color {
    global * m.ambient * base
}

/// One light's diffuse plus specular contribution, before shadowing.
///
/// `n` is the unit shading normal on the viewer's side, `l` the unit
/// direction to the light, `v` the unit direction to the viewer.
#[inline]
pub fn direct(m: &Material, base: Color, radiance: Color, n: Vec3, l: Vec3, v: Vec3) -> Color {
    let n_dot_l = n.dot(l);
    if n_dot_l <= 0.0 {
        return Color::ZERO;
    }
    let mut c = m.diffuse * n_dot_l * base;
    if m.specular > 0.0 {
        let r = 2.0 * n_dot_l * n - l;
        let r_dot_v = r.dot(v);
        if r_dot_v > 0.0 {
            c += m.specular * highlight(r_dot_v, m.shininess) * m.specular_color;
        }
    }
    radiance * c
}

/// `x^shininess` for `x` in (0, 1]: an integer exponent (the usual
/// case: 10, 40, 100) by repeated squaring, a few multiplications where
/// `powf` costs a logarithm and an exponential; within a few ulps of it.
#[inline]
fn highlight(x: f64, shininess: f64) -> f64 {
    if shininess.fract() == 0.0 && (0.0..=1024.0).contains(&shininess) {
        x.powi(shininess as i32)
    } else {
        x.powf(shininess)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lambert_and_highlight() {
        let m = Material {
            diffuse: 1.0,
            specular: 1.0,
            shininess: 10.0,
            ..Default::default()
        };
        let base = Color::ONE;
        // Light and viewer straight above: full diffuse and full highlight.
        let c = direct(&m, base, Color::ONE, Vec3::Z, Vec3::Z, Vec3::Z);
        assert!((c - Color::splat(2.0)).length() < 1e-12);
        // Light at 60°: cos = 0.5; mirror direction away from the viewer.
        let l = Vec3::new(3f64.sqrt() / 2.0, 0.0, 0.5);
        let c = direct(&m, base, Color::ONE, Vec3::Z, l, Vec3::Z);
        let r_dot_v: f64 = 0.5;
        assert!((c.x - (0.5 + r_dot_v.powf(10.0))).abs() < 1e-12);
        // Light below the surface: nothing.
        assert_eq!(direct(&m, base, Color::ONE, Vec3::Z, -Vec3::Z, Vec3::Z), Color::ZERO);
    }

    /// The integer-exponent highlight is `powf`'s to a few ulps, from
    /// tiny cosines to 1, and other exponents take `powf` itself.
    #[test]
    fn highlight_is_powf() {
        for n in [0.0, 1.0, 2.0, 10.0, 40.0, 100.0, 1000.0, 7.5, 0.3, 2000.0] {
            for k in 1..=1000 {
                let x = (k as f64 / 1000.0).powi(3);
                let (h, p) = (highlight(x, n), x.powf(n));
                assert!((h - p).abs() <= 1e-12 * p, "{x}^{n}: {h} vs {p}");
            }
        }
        assert_eq!(highlight(0.7, 7.5).to_bits(), 0.7f64.powf(7.5).to_bits());
    }
}
