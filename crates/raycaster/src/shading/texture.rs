//! Textures: colour as a function of the surface's (u, v).

use super::image_texture::ImageTexture;
use crate::math::{Color, Vec2};
use std::sync::Arc;

/// A texture that replaces a material's colour. Cloning one is cheap (an
/// image is shared), but the integrator only ever borrows it.
#[derive(Clone, Debug, PartialEq)]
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
    /// An image, sampled bilinearly at (u, v) (see [`ImageTexture`]), its
    /// colour multiplied by `tint`: white for a scene file's image, an MTL
    /// material's `Kd` for its `map_Kd`.
    Image {
        /// The decoded image, shared by every material that uses the file.
        image: Arc<ImageTexture>,
        /// Factor of the image's colour.
        tint: Color,
    },
}

impl Texture {
    /// The colour at `uv`, or `base` for a solid texture.
    #[inline]
    pub fn color(&self, uv: Vec2, base: Color) -> Color {
        match self {
            Texture::Solid => base,
            &Texture::Checker { even, odd, scale } => {
                let s = (uv * scale).floor();
                // rem_euclid keeps negative coordinates alternating too.
                if ((s.x + s.y) as i64).rem_euclid(2) == 0 {
                    even
                } else {
                    odd
                }
            }
            Texture::Image { image, tint } => image.sample(uv) * *tint,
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

    #[test]
    fn image_is_sampled_at_uv_and_tinted() {
        let image = Arc::new(ImageTexture::from_linear(2, 1, vec![[1.0, 0.5, 0.25], [0.0, 0.0, 1.0]]));
        let t = Texture::Image {
            image: image.clone(),
            tint: Color::ONE,
        };
        assert_eq!(t.color(Vec2::new(0.25, 0.5), Color::X), Color::new(1.0, 0.5, 0.25));
        assert_eq!(t.color(Vec2::new(0.75, 0.5), Color::X), Color::Z);
        let tinted = Texture::Image {
            image,
            tint: Color::new(0.5, 1.0, 2.0),
        };
        assert_eq!(tinted.color(Vec2::new(0.25, 0.5), Color::X), Color::new(0.5, 0.5, 0.5));
    }
}
