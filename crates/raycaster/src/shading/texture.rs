//! Textures: colour as a function of the surface's (u, v).

use crate::math::{Color, Vec2};

/// A texture that replaces a material's colour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Texture {
    /// The material's own colour.
    Solid,
    /// Squares alternating between `even` and `odd`, `scale` per unit of (u, v).
    Checker {
        /// Colour where ⌊u·scale⌋ + ⌊v·scale⌋ is even.
        even: Color,
        /// Colour where it is odd.
        odd: Color,
        /// Squares per unit of u and v.
        scale: f64,
    },
}

impl Texture {
    /// The colour at `uv`, or `base` for a solid texture.
    #[inline]
    pub fn color(&self, uv: Vec2, base: Color) -> Color {
        match *self {
            Texture::Solid => base,
            Texture::Checker { even, odd, scale } => {
                let s = (uv * scale).floor();
                // rem_euclid keeps negative coordinates alternating too.
                if ((s.x + s.y) as i64).rem_euclid(2) == 0 {
                    even
                } else {
                    odd
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checker_alternates_across_zero() {
        let t = Texture::Checker {
            even: Color::ONE,
            odd: Color::ZERO,
            scale: 2.0,
        };
        assert_eq!(t.color(Vec2::new(0.1, 0.1), Color::X), Color::ONE);
        assert_eq!(t.color(Vec2::new(0.6, 0.1), Color::X), Color::ZERO);
        assert_eq!(t.color(Vec2::new(-0.1, 0.1), Color::X), Color::ZERO);
        assert_eq!(t.color(Vec2::new(-0.1, -0.1), Color::X), Color::ONE);
        assert_eq!(Texture::Solid.color(Vec2::ZERO, Color::X), Color::X);
    }
}
