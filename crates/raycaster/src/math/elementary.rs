//! Elementary functions inlined rather than called in the C library:
//! `sin_cos`, `atan2` and `hypot`, on the paths where the renderer takes
//! them per ray (implicit surfaces' sines and cosines; the (u, v) of tori,
//! spheres, cylinders and superquadrics, and the torus normal). A library
//! call cannot overlap with the caller's work, and glibc's `sincos`,
//! `atan2` and `hypot` took 20–30 ns each here (a gyroid's implicit search
//! spent a fifth of its time in `sincos`; a torus hit made four of these
//! calls).
//!
//! - [`sin_cos`]: FreeBSD's libm (`e_rem_pio2.c`'s medium path, `k_sin.c`,
//!   `k_cos.c`; the same code as musl's), below 1 ulp of the exact values.
//!   Arguments up to 2²⁰·π/2 in magnitude are reduced by Cody and Waite's
//!   three-part π/2 (each product exact, as many parts as the cancellation
//!   needs); larger ones, ±∞ and NaN go to the library.
//!   [`Interval`](super::Interval) assumes at most 2 ulps of error of each
//!   value (`LIBM_ULPS`); the tests check ours within an ulp of the
//!   library's.
//! - [`atan2`]: fdlibm's `e_atan2.c` and `s_atan.c` (below 1 ulp of `atan`,
//!   one more rounding for the quotient); zeros, infinities and NaN go to
//!   the library, which handles their signs.
//! - [`hypot`]: `√(x² + y²)` where the squares' sum neither overflows nor
//!   falls into the range where its low bits are lost (about 1 ulp), the
//!   library's scaled `hypot` elsewhere.

// The constants are fdlibm's, digit for digit.
#![allow(clippy::excessive_precision, clippy::approx_constant)]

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
    let e = biased_exponent(x);
    // First part: exact (Sterbenz), good to 85 bits.
    let (mut r, mut w) = (x - k * PIO2_1, k * PIO2_1T);
    // A further part of π/2 taken off `r`, its rounding error kept in the
    // new tail `w`.
    let next = |r: f64, part: f64, tail: f64| {
        let p = k * part;
        let s = r - p;
        (s, k * tail - ((r - s) - p))
    };
    // Cancellation of more than 16 bits (x near a multiple of π/2): the
    // second part, good to 118 bits; past 49, the third, 151 bits.
    let cancelled = |bits: i64, r: f64, w: f64| e - biased_exponent(r - w) > bits;
    if cancelled(16, r, w) {
        (r, w) = next(r, PIO2_2, PIO2_2T);
        if cancelled(49, r, w) {
            (r, w) = next(r, PIO2_3, PIO2_3T);
        }
    }
    let y0 = r - w;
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

/// `atan(x)` for finite `x` (fdlibm's `s_atan.c`).
#[inline(always)]
fn atan(x: f64) -> f64 {
    const ATAN_HI: [f64; 4] = [
        4.636_476_090_008_060_935_15e-1,
        7.853_981_633_974_482_789_99e-1,
        9.827_937_232_473_290_540_82e-1,
        1.570_796_326_794_896_558_00,
    ];
    const ATAN_LO: [f64; 4] = [
        2.269_877_745_296_168_709_24e-17,
        3.061_616_997_868_383_017_93e-17,
        1.390_331_103_123_099_845_16e-17,
        6.123_233_995_736_766_035_87e-17,
    ];
    const AT: [f64; 11] = [
        3.333_333_333_333_293_180_27e-1,
        -1.999_999_999_987_648_324_76e-1,
        1.428_571_427_250_346_637_11e-1,
        -1.111_111_040_546_235_578_80e-1,
        9.090_887_133_436_506_561_96e-2,
        -7.691_876_205_044_829_994_95e-2,
        6.661_073_137_387_531_206_69e-2,
        -5.833_570_133_790_573_486_45e-2,
        4.976_877_994_615_932_360_17e-2,
        -3.653_157_274_421_691_552_70e-2,
        1.628_582_011_536_578_236_23e-2,
    ];
    let high = (x.to_bits() >> 32) as u32 & 0x7fff_ffff;
    if high >= 0x4410_0000 {
        // |x| ≥ 2⁶⁶: ±π/2.
        return (ATAN_HI[3] + ATAN_LO[3]).copysign(x);
    }
    let (id, r) = if high < 0x3fdc_0000 {
        // |x| < 0.4375 (below 2⁻²⁷ the polynomial's terms vanish anyway).
        (None, x)
    } else {
        let a = x.abs();
        if high < 0x3fe6_0000 {
            (Some(0), (2.0 * a - 1.0) / (2.0 + a))
        } else if high < 0x3ff3_0000 {
            (Some(1), (a - 1.0) / (a + 1.0))
        } else if high < 0x4003_8000 {
            (Some(2), (a - 1.5) / (1.0 + 1.5 * a))
        } else {
            (Some(3), -1.0 / a)
        }
    };
    let z = r * r;
    let w = z * z;
    let s1 = z * (AT[0] + w * (AT[2] + w * (AT[4] + w * (AT[6] + w * (AT[8] + w * AT[10])))));
    let s2 = w * (AT[1] + w * (AT[3] + w * (AT[5] + w * (AT[7] + w * AT[9]))));
    match id {
        None => r - r * (s1 + s2),
        Some(k) => (ATAN_HI[k] - ((r * (s1 + s2) - ATAN_LO[k]) - r)).copysign(x),
    }
}

/// `atan2(y, x)`: the angle of `(x, y)` in `[−π, π]`, within about an ulp
/// of the exact value (fdlibm's `e_atan2.c`).
#[inline(always)]
pub fn atan2(y: f64, x: f64) -> f64 {
    const PI: f64 = std::f64::consts::PI;
    const PI_LO: f64 = 1.224_646_799_147_353_177_2e-16;
    if !(x.is_finite() && y.is_finite()) || x == 0.0 || y == 0.0 {
        return y.atan2(x);
    }
    let k = biased_exponent(y) - biased_exponent(x);
    if k > 60 {
        // |y/x| > 2⁶⁰: ±π/2 whatever the sign of x.
        return (std::f64::consts::FRAC_PI_2 + 0.5 * PI_LO).copysign(y);
    }
    let z = if x < 0.0 && k < -60 {
        // |y|/x tiny and x negative: ±π.
        0.0
    } else {
        atan((y / x).abs())
    };
    match (y < 0.0, x < 0.0) {
        (false, false) => z,
        (true, false) => -z,
        (false, true) => PI - (z - PI_LO),
        (true, true) => (z - PI_LO) - PI,
    }
}

/// The biased exponent field of `v` (0 for zeros and subnormals).
#[inline(always)]
fn biased_exponent(v: f64) -> i64 {
    ((v.to_bits() >> 52) & 0x7ff) as i64
}

/// `√(x² + y²)` (see the module doc).
#[inline(always)]
pub fn hypot(x: f64, y: f64) -> f64 {
    // Below 2⁻⁹⁶⁰ the squares lose bits to gradual underflow.
    const SMALLEST: f64 = f64::from_bits(0x03f0_0000_0000_0000);
    let s = x * x + y * y;
    if s < f64::MAX && s > SMALLEST {
        s.sqrt()
    } else {
        x.hypot(y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform numbers in [0, 1) from an xorshift generator seeded `state`.
    fn uniform(mut state: u64) -> impl FnMut() -> f64 {
        move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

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
        let mut uniform = uniform(0x9e37_79b9_7f4a_7c15u64);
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

    /// Within 2 ulps of the library's (each within about an ulp of the
    /// exact angle) over every quadrant and ratios from 2⁻⁷⁰ to 2⁷⁰ and
    /// coordinates from 1e-300 to 1e300; the special values exactly.
    #[test]
    fn atan2_agrees_with_the_library() {
        let mut uniform = uniform(0x2545_f491_4f6c_dd1du64);
        for scale in [1e-300, 1e-10, 1.0, 1e10, 1e300] {
            for _ in 0..200_000 {
                let ratio = 2f64.powf(140.0 * uniform() - 70.0);
                let x = (uniform() - 0.5) * scale;
                let y = x * ratio * if uniform() < 0.5 { -1.0 } else { 1.0 };
                for (y, x) in [(y, x), (x, y), (y, -x)] {
                    let (a, b) = (atan2(y, x), y.atan2(x));
                    assert!(ulps(a, b) <= 2, "atan2({y:e}, {x:e}) = {a:e}, library {b:e}");
                }
            }
        }
        // The reduction's breakpoints (7/16, 11/16, 19/16, 39/16) and
        // either side of them.
        for r in [0.4375, 0.6875, 1.1875, 2.4375, 1.0, 0.5, 1.5] {
            for v in [r, f64::next_down(r), f64::next_up(r)] {
                assert!(ulps(atan2(v, 1.0), v.atan(),) <= 1, "atan({v})");
            }
        }
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            5e-324,
            1e308,
        ];
        for y in special {
            for x in special {
                let (a, b) = (atan2(y, x), y.atan2(x));
                assert!(
                    a.to_bits() == b.to_bits() || ulps(a, b) <= 2 || (a.is_nan() && b.is_nan()),
                    "atan2({y}, {x})"
                );
            }
        }
    }

    /// Within an ulp of the library's, including where the squares
    /// overflow or underflow.
    #[test]
    fn hypot_agrees_with_the_library() {
        let mut uniform = uniform(0x1234_5678_9abc_def1u64);
        for scale in [1e-320, 1e-160, 1e-100, 1e-3, 1.0, 1e100, 1e160, 1e300] {
            for _ in 0..100_000 {
                let (x, y) = ((uniform() - 0.5) * scale, (uniform() - 0.5) * scale * uniform());
                let (a, b) = (hypot(x, y), x.hypot(y));
                assert!(ulps(a, b) <= 1, "hypot({x:e}, {y:e}) = {a:e}, library {b:e}");
            }
        }
        assert_eq!(hypot(f64::INFINITY, f64::NAN), f64::INFINITY);
        assert!(hypot(f64::NAN, 1.0).is_nan());
        assert_eq!(hypot(0.0, -0.0), 0.0);
    }
}
