//! Four spheres of a [`super::SphereSet`] tested in one AVX2 pass.
//!
//! A sphere set keeps its spheres in BVH leaf order, so the spheres of a
//! leaf are consecutive in its store: [`SphereStore::lanes4`] decodes four
//! of them into `f64` lanes (a 4 × 4 transpose, then the store's exact
//! decoding: one correctly rounded division by `10^k` per value, or the
//! `f32` widened; the division without a divider, see [`divide`]), and
//! [`closest_roots4`] runs [`Sphere`]'s closed-form
//! test on all four: the same operations in the same order (no fused
//! multiply–add), so each lane gives bit for bit the root that
//! `Sphere::closest_root` gives, with the same culls and the same
//! guarantees (cancellation-free discriminant and `c`, culls bounded by
//! rounding-error slacks). A proptest in `sphere_set.rs` checks that.
//!
//! Only compiled for x86-64; callers must have checked that the CPU has
//! AVX2 (see `sphere_set::dispatch`).

use super::sphere::TANGENT_SLACK;
use super::SphereStore;
use crate::geometry::Ray;
use std::arch::x86_64::*;

/// Centres and radii of four spheres, lane by lane.
#[derive(Clone, Copy)]
pub struct Lanes4 {
    x: __m256d,
    y: __m256d,
    z: __m256d,
    r: __m256d,
}

/// The 4 × 4 transpose of four rows of four 32-bit values.
#[inline]
#[target_feature(enable = "avx2")]
fn transpose(a: [__m128i; 4]) -> [__m128i; 4] {
    let t0 = _mm_unpacklo_epi32(a[0], a[1]); // x0 x1 y0 y1
    let t1 = _mm_unpacklo_epi32(a[2], a[3]); // x2 x3 y2 y3
    let t2 = _mm_unpackhi_epi32(a[0], a[1]); // z0 z1 r0 r1
    let t3 = _mm_unpackhi_epi32(a[2], a[3]); // z2 z3 r2 r3
    [
        _mm_unpacklo_epi64(t0, t1),
        _mm_unpackhi_epi64(t0, t1),
        _mm_unpacklo_epi64(t2, t3),
        _mm_unpackhi_epi64(t2, t3),
    ]
}

/// `a / b`, correctly rounded, from `inv` = `1 / b` rounded to nearest,
/// without a division (which is slow, and shared between hyperthreads):
/// `q = a · inv` is within one ulp of `a / b`, the remainder `a − b·q` is
/// exact with a fused multiply–add, and `q + r · inv` rounded to nearest is
/// then the correctly rounded quotient (Markstein, IBM J. Res. Dev. 1990;
/// the basis of IA-64's division). Valid away from overflow and underflow,
/// which holds here: `a` is an `i32` and `b` a power of ten up to `10^22`.
/// Tested against the division in `sphere_set.rs`.
#[inline]
#[target_feature(enable = "avx2,fma")]
pub fn divide(a: __m256d, b: __m256d, inv: __m256d) -> __m256d {
    let q = _mm256_mul_pd(a, inv);
    let r = _mm256_fnmadd_pd(q, b, a);
    _mm256_fmadd_pd(r, inv, q)
}

impl SphereStore {
    /// Spheres `first .. first + 4`, which must exist, in lanes: exactly
    /// the values [`SphereStore::get`] gives.
    ///
    /// # Safety
    /// The CPU must have AVX2, and `first + 4 <= self.len()`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn lanes4(&self, first: usize) -> Lanes4 {
        debug_assert!(first + 4 <= self.len());
        match self {
            SphereStore::Fixed { decimals, values } => {
                // SAFETY: four rows of four i32 from `first` exist (caller).
                let rows =
                    [0, 1, 2, 3].map(|k| unsafe { _mm_loadu_si128(values.as_ptr().add(first + k).cast::<__m128i>()) });
                let (s, inv_s) = super::sphere_set::pow10_and_inverse(*decimals);
                let (b, inv) = (_mm256_set1_pd(s), _mm256_set1_pd(inv_s));
                let [x, y, z, r] = transpose(rows).map(|v| divide(_mm256_cvtepi32_pd(v), b, inv));
                Lanes4 { x, y, z, r }
            }
            SphereStore::Single(v) => {
                // SAFETY: as above, rows of four f32.
                let rows =
                    [0, 1, 2, 3].map(|k| unsafe { _mm_loadu_si128(v.as_ptr().add(first + k).cast::<__m128i>()) });
                let [x, y, z, r] = transpose(rows).map(|v| _mm256_cvtps_pd(_mm_castsi128_ps(v)));
                Lanes4 { x, y, z, r }
            }
            SphereStore::Double(v) => {
                // SAFETY: four `Sphere`s from `first` exist (caller), each
                // four `f64` [x, y, z, r] (`repr(C)`, asserted in sphere.rs).
                let rows = [0, 1, 2, 3].map(|k| unsafe { _mm256_loadu_pd(v.as_ptr().add(first + k).cast::<f64>()) });
                let xz01 = _mm256_unpacklo_pd(rows[0], rows[1]); // x0 x1 z0 z1
                let yr01 = _mm256_unpackhi_pd(rows[0], rows[1]); // y0 y1 r0 r1
                let xz23 = _mm256_unpacklo_pd(rows[2], rows[3]);
                let yr23 = _mm256_unpackhi_pd(rows[2], rows[3]);
                Lanes4 {
                    x: _mm256_permute2f128_pd::<0x20>(xz01, xz23),
                    y: _mm256_permute2f128_pd::<0x20>(yr01, yr23),
                    z: _mm256_permute2f128_pd::<0x31>(xz01, xz23),
                    r: _mm256_permute2f128_pd::<0x31>(yr01, yr23),
                }
            }
        }
    }
}

/// Row `n`: all ones (a NaN's bits) in the lanes from `n` on, which a
/// block of `n` spheres does not use (rows 4 to 7 mark none).
static UNUSED: [[f64; 4]; 8] = {
    let ones = f64::from_bits(u64::MAX);
    let mut rows = [[0.0; 4]; 8];
    let mut n = 0;
    while n < 8 {
        let mut k = 0;
        while k < 4 {
            if k >= n {
                rows[n][k] = ones;
            }
            k += 1;
        }
        n += 1;
    }
    rows
};

/// What [`closest_roots4`] needs of a ray besides its `t_max`, in lanes:
/// set up once per ray, not once per leaf (a ray visits several).
pub struct RayLanes4 {
    ox: __m256d,
    oy: __m256d,
    oz: __m256d,
    dx: __m256d,
    dy: __m256d,
    dz: __m256d,
    /// `a = |d|²`, `a²` and `1 / a`.
    a: __m256d,
    a2: __m256d,
    inv_a: __m256d,
    /// `t_min`, `a · t_min` and `a · |t_min|`.
    t_min: __m256d,
    a_t_min: __m256d,
    a_abs_t_min: __m256d,
    /// `a` as a scalar, for the `t_max` terms of each call.
    a_scalar: f64,
}

impl RayLanes4 {
    /// The lanes of `ray` (whose direction must not be zero).
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn new(ray: &Ray) -> Self {
        let splat = _mm256_set1_pd;
        let (d, o) = (ray.dir, ray.origin);
        let a = d.length_squared();
        RayLanes4 {
            ox: splat(o.x),
            oy: splat(o.y),
            oz: splat(o.z),
            dx: splat(d.x),
            dy: splat(d.y),
            dz: splat(d.z),
            a: splat(a),
            a2: splat(a * a),
            inv_a: splat(1.0 / a),
            t_min: splat(ray.t_min),
            a_t_min: splat(a * ray.t_min),
            a_abs_t_min: splat(a * ray.t_min.abs()),
            a_scalar: a,
        }
    }
}

/// For the first `lanes` (1 to 4) spheres of `s`: the mask of those with a
/// root in the ray's interval `(t_min, t_max)`, and per lane the closest such root — lane by lane what
/// `Sphere::closest_root` computes for the ray of `ray` with that `t_max` (see the module docs; the ray's
/// direction must not be zero, which `closest_root` rejects up front).
///
/// A safe function with target features: callable only from code compiled
/// for AVX2, or through `unsafe` where the CPU has it.
#[inline]
#[target_feature(enable = "avx2")]
pub fn closest_roots4(s: &Lanes4, ray: &RayLanes4, t_max: f64, lanes: usize) -> (u32, [f64; 4]) {
    let splat = _mm256_set1_pd;
    let (dx, dy, dz) = (ray.dx, ray.dy, ray.dz);
    let av = ray.a;
    let a = ray.a_scalar;
    // Quadratic::new
    let ocx = _mm256_sub_pd(ray.ox, s.x);
    let ocy = _mm256_sub_pd(ray.oy, s.y);
    let ocz = _mm256_sub_pd(ray.oz, s.z);
    let dot = |ax, ay, az, bx, by, bz| {
        _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(ax, bx), _mm256_mul_pd(ay, by)),
            _mm256_mul_pd(az, bz),
        )
    };
    let b = dot(ocx, ocy, ocz, dx, dy, dz);
    // Quadratic::culled, its line test first: most blocks a ray reaches
    // it passes by altogether, and such a block needs nothing more.
    let r2 = _mm256_mul_pd(s.r, s.r);
    let slack = splat(TANGENT_SLACK);
    // Lanes past the leaf's end (its neighbours' spheres) count as culled,
    // so that they never keep the whole block from stopping here.
    // SAFETY: `lanes` is 1 to 4, a row of `UNUSED`; unaligned load.
    let unused = unsafe { _mm256_loadu_pd(UNUSED[lanes & 7].as_ptr()) };
    let g = |oc, d| _mm256_sub_pd(_mm256_mul_pd(av, oc), _mm256_mul_pd(b, d));
    let (gx, gy, gz) = (g(ocx, dx), g(ocy, dy), g(ocz, dz));
    let g2 = dot(gx, gy, gz, gx, gy, gz);
    let far_line = _mm256_cmp_pd::<_CMP_GT_OQ>(g2, _mm256_mul_pd(_mm256_mul_pd(ray.a2, r2), slack));
    let culled = _mm256_or_pd(unused, far_line);
    if _mm256_movemask_pd(culled) == 0xF {
        return (0, [0.0; 4]);
    }
    // Then the spheres wholly beyond t_max or before t_min.
    let wide = _mm256_mul_pd(_mm256_mul_pd(av, r2), slack);
    let abs_b = _mm256_andnot_pd(splat(-0.0), b);
    let margin = |a_abs_t| _mm256_mul_pd(splat(4.0 * f64::EPSILON), _mm256_add_pd(abs_b, a_abs_t));
    let zero = _mm256_setzero_pd();
    let outside = |e| {
        _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_GT_OQ>(e, zero),
            _mm256_cmp_pd::<_CMP_GE_OQ>(_mm256_mul_pd(e, e), wide),
        )
    };
    let neg_b = _mm256_xor_pd(b, splat(-0.0));
    let beyond = _mm256_sub_pd(_mm256_sub_pd(neg_b, splat(a * t_max)), margin(splat(a * t_max.abs())));
    let before = _mm256_sub_pd(_mm256_add_pd(ray.a_t_min, b), margin(ray.a_abs_t_min));
    let culled = _mm256_or_pd(culled, _mm256_or_pd(outside(beyond), outside(before)));
    if _mm256_movemask_pd(culled) == 0xF {
        return (0, [0.0; 4]);
    }
    // Quadratic::solve
    let inv_a = ray.inv_a;
    let lf = _mm256_sqrt_pd(_mm256_mul_pd(_mm256_mul_pd(g2, inv_a), inv_a));
    let disc = _mm256_mul_pd(_mm256_mul_pd(av, _mm256_sub_pd(s.r, lf)), _mm256_add_pd(s.r, lf));
    let no_root = _mm256_cmp_pd::<_CMP_LT_OQ>(disc, zero);
    let l = _mm256_sqrt_pd(dot(ocx, ocy, ocz, ocx, ocy, ocz));
    let c = _mm256_mul_pd(_mm256_sub_pd(l, s.r), _mm256_add_pd(l, s.r));
    let sign = splat(-0.0);
    let root = _mm256_or_pd(_mm256_andnot_pd(sign, _mm256_sqrt_pd(disc)), _mm256_and_pd(sign, b));
    let q = _mm256_xor_pd(_mm256_add_pd(b, root), sign);
    let q_zero = _mm256_cmp_pd::<_CMP_EQ_OQ>(q, zero);
    let t0 = _mm256_blendv_pd(_mm256_mul_pd(q, inv_a), zero, q_zero);
    let t1 = _mm256_blendv_pd(_mm256_div_pd(c, q), zero, q_zero);
    let ordered = _mm256_cmp_pd::<_CMP_LE_OQ>(t0, t1);
    let lo = _mm256_blendv_pd(t1, t0, ordered);
    let hi = _mm256_blendv_pd(t0, t1, ordered);
    // Sphere::closest_root: the near root if the ray accepts it, else the far one.
    let (t_min, t_max) = (ray.t_min, splat(t_max));
    let accepts = |t| {
        _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_GT_OQ>(t, t_min),
            _mm256_cmp_pd::<_CMP_LT_OQ>(t, t_max),
        )
    };
    let (near_ok, far_ok) = (accepts(lo), accepts(hi));
    let t = _mm256_blendv_pd(hi, lo, near_ok);
    let hit = _mm256_andnot_pd(_mm256_or_pd(culled, no_root), _mm256_or_pd(near_ok, far_ok));
    let mut out = [0.0; 4];
    // SAFETY: `out` is four writable f64s; unaligned store.
    unsafe { _mm256_storeu_pd(out.as_mut_ptr(), t) };
    (_mm256_movemask_pd(hit) as u32, out)
}
