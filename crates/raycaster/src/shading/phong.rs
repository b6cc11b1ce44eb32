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
            c += m.specular * r_dot_v.powf(m.shininess) * m.specular_color;
        }
    }
    radiance * c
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
}
