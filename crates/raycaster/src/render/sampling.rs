//! Deterministic per-pixel random numbers and stratified sample positions.

/// splitmix64 (Steele et al. 2014): a tiny, high-quality generator whose
/// state is seeded from the pixel, so that images do not depend on the
/// number of threads or the order of tiles.
#[derive(Clone, Copy, Debug)]
pub struct PixelRng(u64);

impl PixelRng {
    /// The generator for pixel (x, y).
    #[inline]
    pub fn for_pixel(x: u32, y: u32) -> Self {
        let mut r = Self(((y as u64) << 32 | x as u64) ^ 0x5851_F42D_4C95_7F2D);
        r.next_u64();
        r
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// Offset within the pixel, in [0, 1)², of sample `i` of `n`: the pixel is
/// cut into a grid of `cols × rows` cells (cols = ⌊√n⌋, rows = ⌈n / cols⌉)
/// and the sample jittered within its cell. One sample sits at the centre.
#[inline]
pub fn stratified_offset(i: u32, n: u32, rng: &mut PixelRng) -> (f64, f64) {
    if n == 1 {
        return (0.5, 0.5);
    }
    let cols = (n as f64).sqrt().floor().max(1.0) as u32;
    let rows = n.div_ceil(cols);
    let (cx, cy) = (i % cols, i / cols);
    let jx = rng.next_f64();
    let jy = rng.next_f64();
    ((cx as f64 + jx) / cols as f64, (cy as f64 + jy) / rows as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_fall_in_their_own_cells() {
        let mut rng = PixelRng::for_pixel(3, 7);
        for i in 0..16 {
            let (x, y) = stratified_offset(i, 16, &mut rng);
            assert_eq!((x * 4.0).floor() as u32, i % 4);
            assert_eq!((y * 4.0).floor() as u32, i / 4);
        }
        assert_eq!(stratified_offset(0, 1, &mut rng), (0.5, 0.5));
    }

    #[test]
    fn rng_is_deterministic_and_differs_per_pixel() {
        let a = PixelRng::for_pixel(1, 2).next_u64();
        assert_eq!(a, PixelRng::for_pixel(1, 2).next_u64());
        assert_ne!(a, PixelRng::for_pixel(2, 1).next_u64());
    }
}
