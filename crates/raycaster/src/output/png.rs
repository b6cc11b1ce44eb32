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

/// The 8-bit code of a linear value by the formula: `linear_to_srgb`
/// scaled to 255 and rounded.
#[inline]
fn srgb8_by_formula(x: f64) -> u8 {
    (linear_to_srgb(x) * 255.0 + 0.5) as u8
}

/// For each code `k` in 1..=255, the smallest linear value in (0, 1] that
/// [`srgb8_by_formula`] maps to `k` or above. The formula is monotone, so
/// the code of `x` is the number of thresholds at or below it: a binary
/// search of 8 steps gives exactly the formula's byte without its `powf`
/// (three per pixel, on one thread after the render).
fn srgb8_thresholds() -> &'static [f64; 255] {
    static TABLE: std::sync::OnceLock<[f64; 255]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        std::array::from_fn(|i| {
            let code = i as u8 + 1;
            // Bisection on the bit patterns of [0, 1] (ordered as the values).
            let (mut lo, mut hi) = (0u64, 1f64.to_bits());
            while hi - lo > 1 {
                let mid = lo + (hi - lo) / 2;
                if srgb8_by_formula(f64::from_bits(mid)) >= code {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            f64::from_bits(hi)
        })
    })
}

/// Cells of [0, 1) that [`srgb8_starts`] indexes.
const CELLS: usize = 4096;

/// For each cell `[i / CELLS, (i + 1) / CELLS)`, the number of thresholds
/// at or below its start: where the count for any `x` in it begins. Most
/// cells hold one threshold or none, so a code costs a comparison or two
/// (the binary search's eight steps were branches that went either way).
fn srgb8_starts() -> &'static [u8; CELLS] {
    static TABLE: std::sync::OnceLock<[u8; CELLS]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let t = srgb8_thresholds();
        std::array::from_fn(|i| t.partition_point(|&t| t <= i as f64 / CELLS as f64) as u8)
    })
}

/// The 8-bit sRGB code of a linear value, exactly as [`srgb8_by_formula`].
#[inline]
pub fn srgb8(x: f64) -> u8 {
    if x >= 1.0 {
        return 255;
    }
    if x.is_nan() || x <= 0.0 {
        return 0; // NaN too, as the formula's cast gives
    }
    let t = srgb8_thresholds();
    // `x · CELLS` is exact (a power of two), so `x` is at or above the
    // start of its cell, and the count can only go up from there.
    let mut code = srgb8_starts()[(x * CELLS as f64) as usize] as usize;
    while code < t.len() && t[code] <= x {
        code += 1;
    }
    code as u8
}

/// The film as 8-bit sRGB bytes, RGB order, row-major from the top; on
/// all cores (it runs after the render, while the others would wait).
pub fn to_srgb8(film: &Film) -> Vec<u8> {
    use rayon::prelude::*;
    // Pixels per task: enough to make a task's overhead small.
    const CHUNK: usize = 4096;
    let mut bytes = vec![0u8; 3 * film.pixels.len()];
    bytes
        .par_chunks_mut(3 * CHUNK)
        .zip(film.pixels.par_chunks(CHUNK))
        .for_each(|(out, pixels)| {
            for (o, c) in out.chunks_exact_mut(3).zip(pixels) {
                o.copy_from_slice(&c.to_array().map(srgb8));
            }
        });
    bytes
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
    fn table_codes_equal_the_formula() {
        // At and on either side of every threshold, and spread over [0, 1].
        for &t in srgb8_thresholds() {
            for x in [f64::from_bits(t.to_bits() - 1), t, f64::from_bits(t.to_bits() + 1)] {
                assert_eq!(srgb8(x), srgb8_by_formula(x), "x = {x:e}");
            }
        }
        let mut state = 0x853c_49e6_748f_ea9bu64;
        for _ in 0..1_000_000 {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let x = (state >> 11) as f64 / (1u64 << 53) as f64 * 1.2 - 0.1;
            assert_eq!(srgb8(x), srgb8_by_formula(x), "x = {x:e}");
        }
        for x in [
            0.0,
            -0.0,
            -1.0,
            1.0,
            7.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e-300,
        ] {
            assert_eq!(srgb8(x), srgb8_by_formula(x), "x = {x:e}");
        }
    }

    #[test]
    fn srgb_curve_endpoints_and_midpoint() {
        assert_eq!(linear_to_srgb(0.0), 0.0);
        assert!((linear_to_srgb(1.0) - 1.0).abs() < 1e-12);
        assert!((linear_to_srgb(0.214) - 0.5).abs() < 1e-3);
        assert_eq!(linear_to_srgb(7.0), linear_to_srgb(1.0));
        assert_eq!(linear_to_srgb(-1.0), 0.0);
    }
}
