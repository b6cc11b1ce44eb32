//! Sine and cosine of one argument together, inlined: FreeBSD's libm
//! (`e_rem_pio2.c`'s medium path, `k_sin.c`, `k_cos.c`; the same code as
//! musl's), which stays below 1 ulp of the exact values.
//!
//! Why not `f64::sin_cos`: that is a call into the C library, which cannot
//! overlap with the caller's work. The implicit surfaces take sines and
//! cosines of both ends of every interval they enclose and of three
//! coordinates at every point; inlined, independent calls run side by
//! side (a gyroid's implicit search spent a fifth of its time in the
//! library's `sincos`).
//!
//! Arguments up to 2²⁰·π/2 in magnitude are reduced here by Cody and
//! Waite's three-part π/2 (each product exact, as many parts as the
//! cancellation needs); larger ones, ±∞ and NaN go to the library.
//! [`Interval`](super::Interval) assumes at most 2 ulps of error of each
//! value (`LIBM_ULPS`), and the tests here check that ours are within an
//! ulp of the library's.

// The constants are fdlibm's, digit for digit.
#![allow(clippy::excessive_precision)]

/// The medium path's range: |x| below 2²⁰·π/2 (fdlibm's limit for the
/// three-part reduction, where `n · PIO2_1` is exact).
const MEDIUM: f64 = 1_647_099.0;

/// 2/π.
const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
/// π/2 in parts: the first 33 bits of each, and the tails.
const PIO2_1: f64 = 1.570_796_326_734_125_614_17;
const PIO2_1T: f64 = 6.077_100_506_506_192_249_32e-11;
const PIO2_2: f64 = 6.077_100_506_303_965_976_6e-11;
const PIO2_2T: f64 = 2.022_266_248_795_950_631_54e-21;
const PIO2_3: f64 = 2.022_266_248_711_166_455_8e-21;
const PIO2_3T: f64 = 8.478_427_660_368_899_569_97e-32;

/// `(sin x, cos x)`, each within an ulp of the exact value.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    // NaN goes to the library too.
    if x.abs() >= MEDIUM || x.is_nan() {
        return x.sin_cos();
    }
    let (y0, y1, n) = reduce(x);
    let (s, c) = (kernel_sin(y0, y1), kernel_cos(y0, y1));
    let (s, c) = if n & 1 == 1 { (c, -s) } else { (s, c) };
    if n & 2 == 2 {
        (-s, -c)
    } else {
        (s, c)
    }
}

/// `x − n·π/2` as the double-double `y0 + y1` (|y0| ≤ π/4 or a little
/// more), and `n` (its last two bits pick the quadrant). For |x| < MEDIUM.
#[inline(always)]
fn reduce(x: f64) -> (f64, f64, u64) {
    // n = round(x · 2/π): adding 1.5·2⁵² rounds to an integer, kept in the
    // low bits of the sum's representation.
    const TO_INT: f64 = 1.5 / f64::EPSILON;
    let shifted = x * INV_PIO2 + TO_INT;
    let n = shifted.to_bits();
    let k = shifted - TO_INT;
    let exponent = |v: f64| (v.to_bits() >> 52) & 0x7ff;
    let e = exponent(x);
    // First part: exact (Sterbenz), good to 85 bits.
    let mut r = x - k * PIO2_1;
    let mut w = k * PIO2_1T;
    let mut y0 = r - w;
    // Cancellation of more than 16 bits (x near a multiple of π/2): the
    // second part, good to 118 bits; past 49, the third, 151 bits.
    if e.wrapping_sub(exponent(y0)) as i64 > 16 {
        let t = r;
        w = k * PIO2_2;
        r = t - w;
        w = k * PIO2_2T - ((t - r) - w);
        y0 = r - w;
        if e.wrapping_sub(exponent(y0)) as i64 > 49 {
            let t = r;
            w = k * PIO2_3;
            r = t - w;
            w = k * PIO2_3T - ((t - r) - w);
            y0 = r - w;
        }
    }
    let y1 = (r - y0) - w;
    (y0, y1, n)
}

/// sin(x + y) for |x| ≤ π/4 and |y| below an ulp of x (fdlibm's
/// `__kernel_sin` with its tail).
#[inline(always)]
fn kernel_sin(x: f64, y: f64) -> f64 {
    const S1: f64 = -1.666_666_666_666_663_243_48e-1;
    const S2: f64 = 8.333_333_333_322_489_461_24e-3;
    const S3: f64 = -1.984_126_982_985_794_931_34e-4;
    const S4: f64 = 2.755_731_370_707_006_767_89e-6;
    const S5: f64 = -2.505_076_025_340_686_341_95e-8;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    let z = x * x;
    let w = z * z;
    let r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let v = z * x;
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

/// cos(x + y) for |x| ≤ π/4 and |y| below an ulp of x (FreeBSD's
/// `__kernel_cos`).
#[inline(always)]
fn kernel_cos(x: f64, y: f64) -> f64 {
    const C1: f64 = 4.166_666_666_666_660_190_37e-2;
    const C2: f64 = -1.388_888_888_887_410_957_49e-3;
    const C3: f64 = 2.480_158_728_947_672_941_78e-5;
    const C4: f64 = -2.755_731_435_139_066_330_35e-7;
    const C5: f64 = 2.087_572_321_298_174_827_9e-9;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in ulps between two doubles of one sign (or zeros).
    fn ulps(a: f64, b: f64) -> u64 {
        let key = |x: f64| {
            let i = x.to_bits() as i64;
            if i < 0 {
                i64::MIN.wrapping_sub(i)
            } else {
                i
            }
        };
        key(a).abs_diff(key(b))
    }

    /// Within an ulp of the C library's values (itself within an ulp of
    /// the exact ones) at scales from 1e-300 to past the medium range, near
    /// multiples of π/2 (the cancellation the second and third parts of
    /// the reduction are for) and at the special values.
    #[test]
    fn agrees_with_the_library_within_an_ulp() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut worst = 0;
        let mut check = |x: f64| {
            let (s, c) = sin_cos(x);
            let (ls, lc) = x.sin_cos();
            let u = ulps(s, ls).max(ulps(c, lc));
            assert!(u <= 1, "sin_cos({x:e}) = ({s:e}, {c:e}), library ({ls:e}, {lc:e})");
            worst = worst.max(u);
        };
        for scale in [
            1e-300, 1e-20, 1e-8, 1e-3, 0.5, 1.0, 4.0, 40.0, 1e3, 1e5, 1.6e6, 1e7, 1e300,
        ] {
            for _ in 0..100_000 {
                check((uniform() - 0.5) * 2.0 * scale);
            }
        }
        // Near multiples of π/2, up to the medium range's end: the doubles
        // next to k·π/2 and a few around them.
        for k in (1..2_000_000i64).step_by(997).chain([1, 2, 3, 4, 1_048_575, 1_048_576]) {
            let x = k as f64 * std::f64::consts::FRAC_PI_2;
            let mut y = x;
            for _ in 0..4 {
                check(y);
                check(-y);
                y = y.next_down();
            }
            check(x.next_up());
        }
        for x in [0.0, -0.0, f64::MIN_POSITIVE, 5e-324, MEDIUM, MEDIUM.next_down()] {
            check(x);
        }
        assert!(worst <= 1);
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        let (s, c) = sin_cos(f64::INFINITY);
        assert!(s.is_nan() && c.is_nan());
        assert_eq!(sin_cos(-0.0).0.to_bits(), (-0.0f64).to_bits(), "sin(−0) = −0");
    }
}
