//! Deterministic per-pixel random numbers and sample positions.
//!
//! Sample positions within a pixel are the first n points of the 2-D Sobol'
//! (0,2)-sequence, Owen-scrambled with a seed of the pixel's own (Burley
//! 2020, "Practical Hash-based Owen Scrambling"). Every scrambled point is
//! uniformly distributed over the pixel, so the pixel average is unbiased
//! for every n — not only for squares or grids — and any 2^k of the first
//! points are stratified into every 2^a × 2^b grid of 2^k cells. One sample
//! sits at the pixel centre, the classic ray caster's single ray.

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

    /// The generator with state `state` as it is (splitmix64 seeded
    /// directly, as other programs seed it: embree-bench's incoherent rays).
    #[inline]
    pub fn from_state(state: u64) -> Self {
        Self(state)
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

/// The sample positions of one pixel: a scrambled Sobol' pattern.
#[derive(Clone, Copy, Debug)]
pub struct PixelSamples {
    seeds: [u32; 2],
}

impl PixelSamples {
    /// The pattern of the pixel whose generator is `rng`.
    #[inline]
    pub fn new(rng: &mut PixelRng) -> Self {
        let s = rng.next_u64();
        Self {
            seeds: [s as u32, (s >> 32) as u32],
        }
    }

    /// Offset within the pixel, in [0, 1)², of sample `i` of `n`. With
    /// `n = 1` it is the pixel centre.
    #[inline]
    pub fn offset(&self, i: u32, n: u32) -> (f64, f64) {
        if n == 1 {
            return (0.5, 0.5);
        }
        let x = owen_scramble(i.reverse_bits(), self.seeds[0]);
        let y = owen_scramble(sobol_dimension_1(i), self.seeds[1]);
        (to_unit(x), to_unit(y))
    }
}

/// The second dimension of Sobol' (primitive polynomial x + 1): direction
/// numbers v_k = v_{k−1} ⊕ (v_{k−1} >> 1), starting from 1/2.
#[inline]
fn sobol_dimension_1(mut i: u32) -> u32 {
    let (mut v, mut x) = (1u32 << 31, 0u32);
    while i != 0 {
        if i & 1 != 0 {
            x ^= v;
        }
        i >>= 1;
        v ^= v >> 1;
    }
    x
}

/// Nested uniform (Owen) scrambling of a 32-bit fraction: each bit flipped
/// by a hash of the bits above it, so every dyadic interval maps onto one of
/// the same size (Laine–Karras hash, Burley's constants).
#[inline]
fn owen_scramble(x: u32, seed: u32) -> u32 {
    let mut v = x.reverse_bits();
    v = v.wrapping_add(seed);
    v ^= v.wrapping_mul(0x6c50_b47c);
    v ^= v.wrapping_mul(0xb82f_1e52);
    v ^= v.wrapping_mul(0xc7af_e638);
    v ^= v.wrapping_mul(0x8d22_f6e6);
    v.reverse_bits()
}

/// A 32-bit fraction to [0, 1), at the centre of its 2⁻³² cell.
#[inline]
fn to_unit(x: u32) -> f64 {
    (x as f64 + 0.5) * (1.0 / 4_294_967_296.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pattern(x: u32, y: u32) -> PixelSamples {
        PixelSamples::new(&mut PixelRng::for_pixel(x, y))
    }

    /// The first 2^k points of every pixel fall one into each cell of every
    /// 2^a × 2^(k−a) grid: the (0, k, 2)-net property survives scrambling.
    #[test]
    fn power_of_two_prefixes_are_stratified_in_every_grid() {
        for (px, py) in [(0, 0), (3, 7), (1000, 17)] {
            let s = pattern(px, py);
            for k in 0..=6u32 {
                let n = 1u32 << k;
                if n == 1 {
                    continue;
                }
                for a in 0..=k {
                    let (cols, rows) = (1u32 << a, 1u32 << (k - a));
                    let mut seen = vec![false; n as usize];
                    for i in 0..n {
                        let (x, y) = s.offset(i, n);
                        assert!((0.0..1.0).contains(&x) && (0.0..1.0).contains(&y));
                        let cell = (y * rows as f64) as u32 * cols + (x * cols as f64) as u32;
                        assert!(!seen[cell as usize], "pixel ({px}, {py}), n {n}, grid {cols}×{rows}");
                        seen[cell as usize] = true;
                    }
                }
            }
        }
        assert_eq!(pattern(3, 7).offset(0, 1), (0.5, 0.5));
    }

    /// Over many pixels each sample index is uniform in the pixel: the mean
    /// of every sample's position is near 1/2 and a quarter of them land in
    /// each quadrant, for every n (this is what keeps the average unbiased).
    #[test]
    fn every_sample_is_uniform_over_pixels() {
        let pixels = 4096u32;
        for n in 2..=16u32 {
            for i in 0..n {
                let (mut mean, mut low_left) = (0.0, 0usize);
                for p in 0..pixels {
                    let (x, y) = pattern(p % 64, p / 64).offset(i, n);
                    mean += x + y;
                    low_left += usize::from(x < 0.5 && y < 0.5);
                }
                let mean = mean / (2 * pixels) as f64;
                // Standard deviations: 0.0032 for the mean, 0.0068 for the
                // quadrant fraction; the bounds are five of them.
                assert!((mean - 0.5).abs() < 0.016, "n {n}, i {i}: mean {mean}");
                let q = low_left as f64 / pixels as f64;
                assert!((q - 0.25).abs() < 0.034, "n {n}, i {i}: quadrant {q}");
            }
        }
    }

    #[test]
    fn patterns_are_deterministic_and_differ_per_pixel() {
        assert_eq!(pattern(1, 2).offset(3, 4), pattern(1, 2).offset(3, 4));
        assert_ne!(pattern(1, 2).offset(3, 4), pattern(2, 1).offset(3, 4));
    }

    #[test]
    fn sobol_second_dimension_matches_its_definition() {
        // Direction numbers 1/2, 3/4, 5/8 (m = 1, 3, 5); point i is the XOR
        // of those of i's set bits (natural order, not Gray-code order).
        let expect = [0.0, 0.5, 0.75, 0.25, 0.625, 0.125, 0.375, 0.875];
        for (i, e) in expect.iter().enumerate() {
            assert_eq!(sobol_dimension_1(i as u32) as f64 / 4_294_967_296.0, *e, "i {i}");
        }
    }

    #[test]
    fn rng_is_deterministic_and_differs_per_pixel() {
        let a = PixelRng::for_pixel(1, 2).next_u64();
        assert_eq!(a, PixelRng::for_pixel(1, 2).next_u64());
        assert_ne!(a, PixelRng::for_pixel(2, 1).next_u64());
    }
}
