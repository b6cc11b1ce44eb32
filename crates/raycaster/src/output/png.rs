//! PNG output: 8-bit, sRGB-encoded.

use super::write_atomically;
use crate::render::Film;
use std::io;
use std::path::Path;

/// The sRGB transfer function of a linear value, clamped to [0, 1].
#[inline]
pub fn linear_to_srgb(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// The film as 8-bit sRGB bytes, RGB order, row-major from the top.
pub fn to_srgb8(film: &Film) -> Vec<u8> {
    film.pixels
        .iter()
        .flat_map(|c| c.to_array().map(|x| (linear_to_srgb(x) * 255.0 + 0.5) as u8))
        .collect()
}

/// Writes `film` to `path` as an sRGB PNG, atomically.
pub fn write_png(film: &Film, path: &Path) -> io::Result<()> {
    let bytes = to_srgb8(film);
    write_atomically(path, |tmp| {
        use image::ImageEncoder;
        let file = io::BufWriter::new(std::fs::File::create(tmp)?);
        // Fast deflate: a 512 × 512 render encodes in a few milliseconds
        // instead of tens, for a slightly larger file.
        image::codecs::png::PngEncoder::new_with_quality(
            file,
            image::codecs::png::CompressionType::Fast,
            image::codecs::png::FilterType::Adaptive,
        )
        .write_image(&bytes, film.width, film.height, image::ExtendedColorType::Rgb8)
        .map_err(io::Error::other)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_curve_endpoints_and_midpoint() {
        assert_eq!(linear_to_srgb(0.0), 0.0);
        assert!((linear_to_srgb(1.0) - 1.0).abs() < 1e-12);
        assert!((linear_to_srgb(0.214) - 0.5).abs() < 1e-3);
        assert_eq!(linear_to_srgb(7.0), linear_to_srgb(1.0));
        assert_eq!(linear_to_srgb(-1.0), 0.0);
    }
}
