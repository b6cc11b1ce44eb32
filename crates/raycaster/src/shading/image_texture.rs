//! Image textures: a PNG or JPEG file decoded once into linear RGB, sampled
//! bilinearly with wrap-around (repeat) in u and v.
//!
//! **Orientation.** (u, v) = (0, 0) is the bottom-left corner of the image
//! and (1, 1) its top-right corner (the OBJ and pbrt convention): image
//! row 0, the top row of the file, is at v = 1. Texel (i, j) (column i,
//! row j counted from the bottom) has its centre at
//! ((i + 0.5)/width, (j + 0.5)/height); between centres the four nearest
//! texels are blended bilinearly, and the image repeats outside [0, 1)
//! (so the blend at an edge takes in the opposite edge).
//!
//! **Colour.** The file's 8- or 16-bit values are sRGB-encoded, as nearly
//! every PNG and JPEG is: they are decoded to linear RGB once at load and
//! stored as `f32` (12 bytes a texel). Grey images give grey texels; an
//! alpha channel is ignored.

use crate::math::{Color, Vec2};
use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The largest image texture read, in texels (8192 × 8192: 805 MB of
/// linear `f32` RGB).
pub const MAX_TEXELS: u64 = 8192 * 8192;

/// A decoded image, ready to sample.
#[derive(Clone, PartialEq)]
pub struct ImageTexture {
    width: usize,
    height: usize,
    /// Linear RGB, row by row from the top row of the image (v = 1).
    texels: Vec<[f32; 3]>,
    /// The file it was read from (empty for an image made in memory).
    path: PathBuf,
}

impl fmt::Debug for ImageTexture {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Not the texels: an image has millions of them.
        f.debug_struct("ImageTexture")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

/// The sRGB transfer function, decoded: an encoded value in [0, 1] to
/// linear light.
#[inline]
pub fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

impl ImageTexture {
    /// An image of `width` × `height` linear RGB texels, given row by row
    /// from the TOP row (v = 1) down, as image files store them.
    ///
    /// # Panics
    ///
    /// When a side is 0 or `texels` does not hold `width · height` texels.
    pub fn from_linear(width: usize, height: usize, texels: Vec<[f32; 3]>) -> Self {
        assert!(width > 0 && height > 0, "an image needs at least one texel");
        assert_eq!(texels.len(), width * height, "{width} × {height} texels expected");
        Self {
            width,
            height,
            texels,
            path: PathBuf::new(),
        }
    }

    /// Reads the PNG or JPEG file at `path` (the format is told by the
    /// file's contents, not its name) and decodes it to linear RGB.
    ///
    /// # Errors
    ///
    /// A message (without the file's name) when the file cannot be read,
    /// is neither PNG nor JPEG, or does not decode.
    pub fn load(path: &Path) -> Result<Self, String> {
        let open = || {
            image::ImageReader::open(path)
                .and_then(|r| r.with_guessed_format())
                .map_err(|e| e.to_string())
        };
        // Refuse huge images from their header, before decoding: a tiny
        // compressed file can claim billions of pixels.
        let (w, h) = open()?.into_dimensions().map_err(|e| e.to_string())?;
        if w as u64 * h as u64 > MAX_TEXELS {
            return Err(format!(
                "the image is {w} × {h} pixels, more than the limit of {MAX_TEXELS} texels (8192 × 8192)"
            ));
        }
        let decoded = open()?.decode().map_err(|e| match e {
            image::ImageError::Unsupported(u) => format!("{u} (PNG and JPEG images are read)"),
            other => other.to_string(),
        })?;
        let (width, height) = (decoded.width() as usize, decoded.height() as usize);
        if width == 0 || height == 0 {
            return Err(format!("the image is empty ({width} × {height} pixels)"));
        }
        let texels = if decoded.color().bytes_per_pixel() / decoded.color().channel_count() <= 1 {
            // 8 bits: a table of the 256 decoded values.
            let table: Vec<f32> = (0..=255u8).map(|b| srgb_to_linear(b as f64 / 255.0) as f32).collect();
            decoded
                .into_rgb8()
                .pixels()
                .map(|p| p.0.map(|b| table[b as usize]))
                .collect()
        } else {
            decoded
                .into_rgb16()
                .pixels()
                .map(|p| p.0.map(|c| srgb_to_linear(c as f64 / 65535.0) as f32))
                .collect()
        };
        Ok(Self {
            width,
            height,
            texels,
            path: path.to_path_buf(),
        })
    }

    /// Width in texels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in texels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The file the image was read from (empty when made in memory).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The linear colour of texel `column`, `row` (row 0 is the TOP row).
    pub fn texel(&self, column: usize, row: usize) -> Color {
        let t = self.texels[row * self.width + column];
        Color::new(t[0] as f64, t[1] as f64, t[2] as f64)
    }

    /// The bilinearly interpolated linear colour at `uv`, the image
    /// repeating in both directions (v = 0 at the bottom). A non-finite
    /// coordinate is read as 0.
    #[inline]
    pub fn sample(&self, uv: Vec2) -> Color {
        let wrap = |t: f64| if t.is_finite() { t - t.floor() } else { 0.0 };
        let (w, h) = (self.width, self.height);
        // Continuous texel coordinates: texel centres at integers, the
        // row counted from the top.
        let x = wrap(uv.x) * w as f64 - 0.5;
        let y = (1.0 - wrap(uv.y)) * h as f64 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        // x0 ∈ [−1, w − 1], y0 ∈ [−1, h − 1].
        let c0 = (x0 as isize).rem_euclid(w as isize) as usize;
        let r0 = (y0 as isize).rem_euclid(h as isize) as usize;
        let (c1, r1) = ((c0 + 1) % w, (r0 + 1) % h);
        let top = self.texel(c0, r0).lerp(self.texel(c1, r0), fx);
        let bottom = self.texel(c0, r1).lerp(self.texel(c1, r1), fx);
        top.lerp(bottom, fy)
    }

    /// Bytes held by the texels.
    pub fn memory_bytes(&self) -> usize {
        std::mem::size_of_val(&self.texels[..])
    }
}

/// Images read while one scene is read, by canonical path, so that a file
/// that many materials use is decoded once. Failures are remembered too.
#[derive(Debug, Default)]
pub struct TextureCache {
    by_path: HashMap<PathBuf, Result<Arc<ImageTexture>, String>>,
}

impl TextureCache {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// The image at `path`, read on first use.
    ///
    /// # Errors
    ///
    /// As [`ImageTexture::load`] (also when the file does not exist).
    pub fn load(&mut self, path: &Path) -> Result<Arc<ImageTexture>, String> {
        let key = std::fs::canonicalize(path).map_err(|e| e.to_string())?;
        self.by_path
            .entry(key)
            .or_insert_with(|| ImageTexture::load(path).map(Arc::new))
            .clone()
    }

    /// How many files were read (or tried).
    pub fn len(&self) -> usize {
        self.by_path.len()
    }

    /// Whether no file was read.
    pub fn is_empty(&self) -> bool {
        self.by_path.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 2 × 2: top row red, green; bottom row blue, white.
    fn two_by_two() -> ImageTexture {
        ImageTexture::from_linear(
            2,
            2,
            vec![[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0]],
        )
    }

    const RED: Color = Color::new(1.0, 0.0, 0.0);
    const GREEN: Color = Color::new(0.0, 1.0, 0.0);
    const BLUE: Color = Color::new(0.0, 0.0, 1.0);
    const WHITE: Color = Color::new(1.0, 1.0, 1.0);

    fn close(a: Color, b: Color) -> bool {
        (a - b).abs().max_element() < 1e-12
    }

    #[track_caller]
    fn check(t: &ImageTexture, u: f64, v: f64, want: Color) {
        let got = t.sample(Vec2::new(u, v));
        assert!(close(got, want), "({u}, {v}): got {got}, want {want}");
    }

    #[test]
    fn texel_centres_give_the_texels_with_v_up() {
        let t = two_by_two();
        // The bottom row (blue, white) is at v = 0.25, the top at 0.75.
        check(&t, 0.25, 0.25, BLUE);
        check(&t, 0.75, 0.25, WHITE);
        check(&t, 0.25, 0.75, RED);
        check(&t, 0.75, 0.75, GREEN);
    }

    #[test]
    fn midpoints_blend_bilinearly() {
        let t = two_by_two();
        check(&t, 0.5, 0.75, (RED + GREEN) / 2.0);
        check(&t, 0.5, 0.25, (BLUE + WHITE) / 2.0);
        check(&t, 0.25, 0.5, (RED + BLUE) / 2.0);
        check(&t, 0.5, 0.5, (RED + GREEN + BLUE + WHITE) / 4.0);
        // A quarter of the way from blue's centre to white's.
        check(&t, 0.375, 0.25, BLUE * 0.75 + WHITE * 0.25);
    }

    #[test]
    fn the_image_repeats_in_u_and_v() {
        let t = two_by_two();
        check(&t, 1.25, 0.25, BLUE);
        check(&t, -0.25, 0.25, WHITE);
        check(&t, 0.25, -0.75, BLUE);
        check(&t, 0.25, 2.75, RED);
        check(&t, -3.75, 5.75, RED);
        // At the edges the blend takes in the opposite edge.
        check(&t, 0.0, 0.25, (BLUE + WHITE) / 2.0);
        check(&t, 1.0, 0.25, (BLUE + WHITE) / 2.0);
        check(&t, 0.25, 0.0, (BLUE + RED) / 2.0);
        check(&t, 0.25, 1.0, (BLUE + RED) / 2.0);
    }

    #[test]
    fn non_finite_coordinates_do_not_panic() {
        let t = two_by_two();
        for uv in [Vec2::NAN, Vec2::INFINITY, Vec2::NEG_INFINITY, Vec2::new(1e300, -1e300)] {
            assert!(t.sample(uv).is_finite(), "{uv}");
        }
    }

    #[test]
    fn one_texel_is_constant() {
        let t = ImageTexture::from_linear(1, 1, vec![[0.25, 0.5, 0.75]]);
        for (u, v) in [(0.0, 0.0), (0.3, 0.9), (-2.5, 7.1)] {
            check(&t, u, v, Color::new(0.25, 0.5, 0.75));
        }
    }

    #[test]
    fn srgb_decoding() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-12);
        assert!((srgb_to_linear(188.0 / 255.0) - 0.5029).abs() < 1e-4);
        // Inverse of the encoder used for PNG output.
        for x in [0.001, 0.02, 0.2, 0.5, 0.9] {
            let back = srgb_to_linear(crate::output::png::linear_to_srgb(x));
            assert!((back - x).abs() < 1e-9, "{x} → {back}");
        }
    }

    #[test]
    fn png_and_jpeg_files_decode_from_srgb_with_row_0_at_the_top() {
        let dir = tempfile::tempdir().unwrap();
        // 2 × 2 RGB: top row (188, 0, 255), (0, 188, 0); bottom row grey 128, black.
        let rgb = image::RgbImage::from_raw(2, 2, vec![188, 0, 255, 0, 188, 0, 128, 128, 128, 0, 0, 0]).unwrap();
        let png = dir.path().join("t.png");
        rgb.save(&png).unwrap();
        let t = ImageTexture::load(&png).unwrap();
        assert_eq!((t.width(), t.height()), (2, 2));
        assert_eq!(t.memory_bytes(), 4 * 12);
        let l188 = 0.502886;
        let l128 = 0.215861;
        assert!((t.texel(0, 0) - Color::new(l188, 0.0, 1.0)).abs().max_element() < 1e-5);
        assert!(
            (t.sample(Vec2::new(0.25, 0.75)) - Color::new(l188, 0.0, 1.0))
                .abs()
                .max_element()
                < 1e-5
        );
        assert!(
            (t.sample(Vec2::new(0.25, 0.25)) - Color::splat(l128))
                .abs()
                .max_element()
                < 1e-5
        );
        assert!(t.sample(Vec2::new(0.75, 0.25)).abs().max_element() < 1e-9);

        // 16-bit grey PNG: 65535 · 188/255 decodes as 188 does.
        let grey = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(1, 1, vec![48316u16]).unwrap();
        let png16 = dir.path().join("g16.png");
        grey.save(&png16).unwrap();
        let t = ImageTexture::load(&png16).unwrap();
        assert!(
            (t.texel(0, 0) - Color::splat(l188)).abs().max_element() < 1e-4,
            "{}",
            t.texel(0, 0)
        );

        // A JPEG of one flat colour (lossy: a loose tolerance), under a
        // name that does not say JPEG.
        let flat = image::RgbImage::from_pixel(16, 16, image::Rgb([188, 188, 188]));
        let mut bytes = Vec::new();
        image::DynamicImage::ImageRgb8(flat)
            .write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Jpeg)
            .unwrap();
        let jpg = dir.path().join("flat.png");
        std::fs::write(&jpg, &bytes).unwrap();
        let t = ImageTexture::load(&jpg).unwrap();
        let c = t.sample(Vec2::new(0.4, 0.6));
        assert!((c - Color::splat(l188)).abs().max_element() < 0.02, "{c}");
    }

    #[test]
    fn bad_files_are_errors_and_the_cache_reads_each_file_once() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("missing.png");
        assert!(ImageTexture::load(&missing).is_err());
        let junk = dir.path().join("junk.png");
        std::fs::write(&junk, b"not an image at all").unwrap();
        let e = ImageTexture::load(&junk).unwrap_err();
        assert!(!e.is_empty());

        let png = dir.path().join("a.png");
        image::RgbImage::from_pixel(1, 1, image::Rgb([255, 0, 0]))
            .save(&png)
            .unwrap();
        let mut cache = TextureCache::new();
        assert!(cache.load(&missing).is_err());
        let a = cache.load(&png).unwrap();
        let b = cache.load(&dir.path().join(".").join("a.png")).unwrap();
        assert!(Arc::ptr_eq(&a, &b), "the same file under two names is read once");
        assert_eq!(cache.len(), 1);
        assert!(cache.load(&junk).is_err());
        assert_eq!(cache.len(), 2);
    }
}
