//! Phong materials, render-ready.

use super::Texture;
use crate::math::Color;

/// A material as the integrator uses it (see `docs/scene-format.md`).
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Diffuse colour (replaced by the texture, or by vertex colours).
    pub color: Color,
    /// Ambient coefficient ka.
    pub ambient: f64,
    /// Diffuse coefficient kd.
    pub diffuse: f64,
    /// Specular coefficient ks.
    pub specular: f64,
    /// Phong exponent.
    pub shininess: f64,
    /// Highlight colour.
    pub specular_color: Color,
    /// Mirror weight.
    pub reflect: f64,
    /// Refraction weight.
    pub transmit: f64,
    /// Index of refraction.
    pub ior: f64,
    /// Colour texture.
    pub texture: Texture,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            color: Color::splat(0.8),
            ambient: 0.1,
            diffuse: 0.8,
            specular: 0.0,
            shininess: 32.0,
            specular_color: Color::ONE,
            reflect: 0.0,
            transmit: 0.0,
            ior: 1.0,
            texture: Texture::Solid,
        }
    }
}
