//! Four quadrics of a [`super::QuadricSet`] tested in one AVX2 pass.
//!
//! [`closest4`] runs [`Quadric`]'s test (the box clip, the shifted origin,
//! `a`, `b`, `c`, the linear case, the cancellation-free quadratic and the
//! acceptance of the nearest root inside the clipped interval) on four
//! quadrics at once: the same operations in the same order, with the fused
//! multiply–adds exactly where the scalar code has them, so each lane
//! gives bit for bit the root that `Quadric::intersect_t` gives for the
//! same `t_max`. Four independent dependency chains then share the
//! latency of one (a single quadric test is one long chain of divisions,
//! a square root and comparisons, which out-of-order execution cannot
//! overlap with the next test). A test in `quadric_set.rs` checks the
//! agreement.
//!
//! Only compiled for x86-64; callers must have checked that the CPU has
//! AVX2 and FMA.

use super::Quadric;
use crate::geometry::Ray;
use std::arch::x86_64::*;

/// Quadrics per block.
pub const LANES: usize = 4;

/// Four quadrics lane by lane: clip boxes, centres and coefficients (about
/// the centre). An unused lane has an empty box (`lo` +∞, `hi` −∞), which
/// every ray misses. 608 bytes.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct QuadricBlock {
    lo: [[f64; LANES]; 3],
    hi: [[f64; LANES]; 3],
    center: [[f64; LANES]; 3],
    q: [[f64; LANES]; 10],
}

impl Default for QuadricBlock {
    fn default() -> Self {
        Self {
            lo: [[f64::INFINITY; LANES]; 3],
            hi: [[f64::NEG_INFINITY; LANES]; 3],
            center: [[0.0; LANES]; 3],
            q: [[0.0; LANES]; 10],
        }
    }
}

impl QuadricBlock {
    /// Puts `quadric` in lane `k`.
    pub fn set(&mut self, k: usize, quadric: &Quadric) {
        let (q, center, bounds) = quadric.parts();
        for a in 0..3 {
            self.lo[a][k] = bounds.min[a];
            self.hi[a][k] = bounds.max[a];
            self.center[a][k] = center[a];
        }
        for (i, &c) in q.iter().enumerate() {
            self.q[i][k] = c;
        }
    }
}

/// A ray's values broadcast to four lanes, made once per ray.
pub struct RayLanes4 {
    origin: [__m256d; 3],
    dir: [__m256d; 3],
    inv: [__m256d; 3],
    /// Per axis: whether the direction is negative there (the slab's near
    /// plane is then the box's maximum).
    negative: [bool; 3],
    t_min: __m256d,
}

impl RayLanes4 {
    /// # Safety
    /// The CPU must have AVX2.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub fn new(ray: &Ray) -> Self {
        // As `box_interval`: `dir.recip()`, one division per axis.
        let inv = ray.dir.recip();
        Self {
            origin: [0, 1, 2].map(|a| _mm256_set1_pd(ray.origin[a])),
            dir: [0, 1, 2].map(|a| _mm256_set1_pd(ray.dir[a])),
            inv: [0, 1, 2].map(|a| _mm256_set1_pd(inv[a])),
            negative: [0, 1, 2].map(|a| inv[a] < 0.0),
            t_min: _mm256_set1_pd(ray.t_min),
        }
    }
}

#[inline(always)]
unsafe fn load(p: &[f64; LANES]) -> __m256d {
    // SAFETY: the block is aligned to 32 bytes, so is each row.
    unsafe { _mm256_load_pd(p.as_ptr()) }
}

/// `|x|`.
#[inline(always)]
unsafe fn abs(x: __m256d) -> __m256d {
    // SAFETY: the caller is compiled for AVX2.
    unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), x) }
}

/// `q[0]·x·x + q[1]·y·y + q[2]·z·z + q[3]·x·y + q[4]·x·z + q[5]·y·z`,
/// associated as the scalar `quadratic_form`.
#[inline(always)]
unsafe fn quadratic_form(q: &[__m256d; 10], x: __m256d, y: __m256d, z: __m256d) -> __m256d {
    // SAFETY: the caller is compiled for AVX2.
    unsafe {
        let m = |c: __m256d, u: __m256d, v: __m256d| _mm256_mul_pd(_mm256_mul_pd(c, u), v);
        let s = _mm256_add_pd(m(q[0], x, x), m(q[1], y, y));
        let s = _mm256_add_pd(s, m(q[2], z, z));
        let s = _mm256_add_pd(s, m(q[3], x, y));
        let s = _mm256_add_pd(s, m(q[4], x, z));
        _mm256_add_pd(s, m(q[5], y, z))
    }
}

/// The four lanes' nearest roots inside their clipped intervals and
/// `(t_min, t_max)`: a mask of the lanes that have one (bit `k` for lane
/// `k`) and their distances.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline]
#[target_feature(enable = "avx2,fma")]
pub fn closest4(b: &QuadricBlock, r: &RayLanes4, t_max: f64) -> (u32, [f64; LANES]) {
    // SAFETY (loads): the block's rows are aligned (see `load`).
    unsafe {
        let t_max = _mm256_set1_pd(t_max);
        // The slab test, as `box_interval`: a NaN distance never wins.
        let mut t_enter = _mm256_set1_pd(f64::NEG_INFINITY);
        let mut t_exit = _mm256_set1_pd(f64::INFINITY);
        for a in 0..3 {
            let (near, far) = if r.negative[a] {
                (&b.hi[a], &b.lo[a])
            } else {
                (&b.lo[a], &b.hi[a])
            };
            let near = _mm256_mul_pd(_mm256_sub_pd(load(near), r.origin[a]), r.inv[a]);
            let far = _mm256_mul_pd(_mm256_sub_pd(load(far), r.origin[a]), r.inv[a]);
            t_enter = _mm256_blendv_pd(t_enter, near, _mm256_cmp_pd::<_CMP_GT_OQ>(near, t_enter));
            t_exit = _mm256_blendv_pd(t_exit, far, _mm256_cmp_pd::<_CMP_LT_OQ>(far, t_exit));
        }
        let slack = _mm256_set1_pd(4.0 * f64::EPSILON);
        let t_enter = _mm256_sub_pd(t_enter, _mm256_mul_pd(slack, abs(t_enter)));
        let t_exit = _mm256_add_pd(t_exit, _mm256_mul_pd(slack, abs(t_exit)));
        let crossed = _mm256_cmp_pd::<_CMP_LE_OQ>(t_enter, t_exit);
        // Clipped to the ray's interval, as `clipped_interval`.
        let lo = _mm256_blendv_pd(r.t_min, t_enter, _mm256_cmp_pd::<_CMP_GT_OQ>(t_enter, r.t_min));
        let hi = _mm256_blendv_pd(t_max, t_exit, _mm256_cmp_pd::<_CMP_LT_OQ>(t_exit, t_max));
        let inside = _mm256_and_pd(crossed, _mm256_cmp_pd::<_CMP_LE_OQ>(lo, hi));
        // Most blocks a ray reaches are missed here (a third of all single
        // tests stop at their slab test): skip the rest then.
        if _mm256_movemask_pd(inside) == 0 {
            return (0, [0.0; LANES]);
        }
        // The origin moved to the interval's start, relative to the centre.
        let p: [__m256d; 3] = [0, 1, 2].map(|a| {
            _mm256_add_pd(
                _mm256_sub_pd(r.origin[a], load(&b.center[a])),
                _mm256_mul_pd(lo, r.dir[a]),
            )
        });
        let q: [__m256d; 10] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9].map(|i| load(&b.q[i]));
        let [dx, dy, dz] = r.dir;
        let a = quadratic_form(&q, dx, dy, dz);
        // b = ∇f(p)·dir, each component as the scalar `gradient`.
        let two = _mm256_set1_pd(2.0);
        let grad = |c2: __m256d, u: __m256d, c3: __m256d, v: __m256d, c4: __m256d, w: __m256d, c5: __m256d| {
            let s = _mm256_add_pd(_mm256_mul_pd(_mm256_mul_pd(two, c2), u), _mm256_mul_pd(c3, v));
            _mm256_add_pd(_mm256_add_pd(s, _mm256_mul_pd(c4, w)), c5)
        };
        let gx = grad(q[0], p[0], q[3], p[1], q[4], p[2], q[6]);
        let gy = grad(q[1], p[1], q[3], p[0], q[5], p[2], q[7]);
        let gz = grad(q[2], p[2], q[4], p[0], q[5], p[1], q[8]);
        let bb = _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(gx, dx), _mm256_mul_pd(gy, dy)),
            _mm256_mul_pd(gz, dz),
        );
        // c = f(p), as the scalar `value`.
        let c = quadratic_form(&q, p[0], p[1], p[2]);
        let c = _mm256_add_pd(c, _mm256_mul_pd(q[6], p[0]));
        let c = _mm256_add_pd(c, _mm256_mul_pd(q[7], p[1]));
        let c = _mm256_add_pd(c, _mm256_mul_pd(q[8], p[2]));
        let c = _mm256_add_pd(c, q[9]);
        let width = _mm256_sub_pd(hi, lo);
        // Where each candidate root is accepted: inside [lo, hi] and the
        // ray's open interval.
        let accepts = |u: __m256d| {
            let t = _mm256_add_pd(lo, u);
            let ok = _mm256_and_pd(
                _mm256_and_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(t, lo), _mm256_cmp_pd::<_CMP_LE_OQ>(t, hi)),
                _mm256_and_pd(
                    _mm256_cmp_pd::<_CMP_GT_OQ>(t, r.t_min),
                    _mm256_cmp_pd::<_CMP_LT_OQ>(t, t_max),
                ),
            );
            (t, ok)
        };
        let zero = _mm256_setzero_pd();
        let sign = _mm256_set1_pd(-0.0);
        // The linear case: `a` zero or negligible over the interval.
        let aw2 = _mm256_mul_pd(_mm256_mul_pd(abs(a), width), width);
        let bound = _mm256_mul_pd(
            _mm256_set1_pd(f64::EPSILON),
            _mm256_add_pd(_mm256_mul_pd(abs(bb), width), abs(c)),
        );
        let linear = _mm256_or_pd(
            _mm256_cmp_pd::<_CMP_EQ_OQ>(a, zero),
            _mm256_cmp_pd::<_CMP_LE_OQ>(aw2, bound),
        );
        let (t_linear, ok_linear) = accepts(_mm256_div_pd(_mm256_xor_pd(c, sign), bb));
        // `b != 0`, true for NaN as in the scalar code.
        let ok_linear = _mm256_and_pd(ok_linear, _mm256_cmp_pd::<_CMP_NEQ_UQ>(bb, zero));
        // The quadratic, as `solve_quadratic` (Kahan's discriminant).
        let four_ac = _mm256_mul_pd(_mm256_mul_pd(_mm256_set1_pd(4.0), a), c);
        let err = _mm256_fmadd_pd(_mm256_mul_pd(_mm256_set1_pd(-4.0), a), c, four_ac);
        let disc = _mm256_add_pd(_mm256_fmadd_pd(bb, bb, _mm256_xor_pd(four_ac, sign)), err);
        let real = _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_GE_OQ>(disc, zero),
            _mm256_cmp_pd::<_CMP_LT_OQ>(disc, _mm256_set1_pd(f64::INFINITY)),
        );
        let root = _mm256_sqrt_pd(disc);
        let half = _mm256_set1_pd(-0.5);
        let qq = _mm256_blendv_pd(
            _mm256_mul_pd(half, _mm256_add_pd(bb, root)),
            _mm256_mul_pd(half, _mm256_sub_pd(bb, root)),
            _mm256_cmp_pd::<_CMP_LT_OQ>(bb, zero),
        );
        let t0 = _mm256_div_pd(qq, a);
        let t1 = _mm256_div_pd(c, qq);
        let ordered = _mm256_cmp_pd::<_CMP_LE_OQ>(t0, t1);
        let double_zero = _mm256_cmp_pd::<_CMP_EQ_OQ>(qq, zero);
        let u0 = _mm256_andnot_pd(double_zero, _mm256_blendv_pd(t1, t0, ordered));
        let u1 = _mm256_andnot_pd(double_zero, _mm256_blendv_pd(t0, t1, ordered));
        let (t_near, ok_near) = accepts(u0);
        let (t_far, ok_far) = accepts(u1);
        let t_quadratic = _mm256_blendv_pd(t_far, t_near, ok_near);
        let ok_quadratic = _mm256_and_pd(real, _mm256_or_pd(ok_near, ok_far));
        let t = _mm256_blendv_pd(t_quadratic, t_linear, linear);
        let ok = _mm256_and_pd(inside, _mm256_blendv_pd(ok_quadratic, ok_linear, linear));
        let mut out = [0.0; LANES];
        _mm256_storeu_pd(out.as_mut_ptr(), t);
        (_mm256_movemask_pd(ok) as u32, out)
    }
}
