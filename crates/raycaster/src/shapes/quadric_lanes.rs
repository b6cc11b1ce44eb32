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
//! overlap with the next test). [`crosses4`] does the same for the
//! shadow rays' test, `Quadric::crosses` (whether a root lies in the
//! interval, by signs: no square root or division). A test in
//! `quadric_set.rs` checks the agreement.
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

/// `c·u·v`, associated as written.
#[inline(always)]
unsafe fn m(c: __m256d, u: __m256d, v: __m256d) -> __m256d {
    // SAFETY: the caller is compiled for AVX2.
    unsafe { _mm256_mul_pd(_mm256_mul_pd(c, u), v) }
}

/// `q[0]·x·x + q[1]·y·y + q[2]·z·z + q[3]·x·y + q[4]·x·z + q[5]·y·z`,
/// associated as the scalar `quadratic_form`.
#[inline(always)]
unsafe fn quadratic_form(q: &[__m256d; 10], x: __m256d, y: __m256d, z: __m256d) -> __m256d {
    // SAFETY: the caller is compiled for AVX2.
    unsafe {
        let s = _mm256_add_pd(m(q[0], x, x), m(q[1], y, y));
        let s = _mm256_add_pd(s, m(q[2], z, z));
        let s = _mm256_add_pd(s, m(q[3], x, y));
        let s = _mm256_add_pd(s, m(q[4], x, z));
        _mm256_add_pd(s, m(q[5], y, z))
    }
}

/// The origin moved to the interval's start `lo`, relative to the centre,
/// on `axis`.
#[inline(always)]
unsafe fn shifted(b: &QuadricBlock, r: &RayLanes4, lo: __m256d, axis: usize) -> __m256d {
    // SAFETY: the caller is compiled for AVX2.
    unsafe {
        _mm256_add_pd(
            _mm256_sub_pd(r.origin[axis], load(&b.center[axis])),
            _mm256_mul_pd(lo, r.dir[axis]),
        )
    }
}

/// One component of the gradient, `2·c2·u + c3·v + c4·w + c5`, associated
/// as the scalar `gradient`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn grad(c2: __m256d, u: __m256d, c3: __m256d, v: __m256d, c4: __m256d, w: __m256d, c5: __m256d) -> __m256d {
    // SAFETY: the caller is compiled for AVX2.
    unsafe {
        let two = _mm256_set1_pd(2.0);
        let s = _mm256_add_pd(_mm256_mul_pd(_mm256_mul_pd(two, c2), u), _mm256_mul_pd(c3, v));
        _mm256_add_pd(_mm256_add_pd(s, _mm256_mul_pd(c4, w)), c5)
    }
}

/// A candidate root `u` (from `lo`) as a distance, and where it is
/// accepted: inside `[lo, hi]` and the ray's open interval.
#[inline(always)]
unsafe fn accepts(u: __m256d, lo: __m256d, hi: __m256d, t_min: __m256d, t_max: __m256d) -> (__m256d, __m256d) {
    // SAFETY: the caller is compiled for AVX2.
    unsafe {
        let t = _mm256_add_pd(lo, u);
        let ok = _mm256_and_pd(
            _mm256_and_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(t, lo), _mm256_cmp_pd::<_CMP_LE_OQ>(t, hi)),
            _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GT_OQ>(t, t_min),
                _mm256_cmp_pd::<_CMP_LT_OQ>(t, t_max),
            ),
        );
        (t, ok)
    }
}

/// The lanes where `x > 0`.
#[inline(always)]
unsafe fn positive(x: __m256d) -> __m256d {
    // SAFETY: the caller is compiled for AVX2.
    unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(x, _mm256_setzero_pd()) }
}

/// The lanes where `x < 0`.
#[inline(always)]
unsafe fn negative(x: __m256d) -> __m256d {
    // SAFETY: the caller is compiled for AVX2.
    unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(x, _mm256_setzero_pd()) }
}

/// What both tests need of four lanes along a ray: where each lane's box
/// is crossed inside the ray's interval (`inside`), that interval
/// `[lo, hi]` and its `width`, and the quadratic `a u² + b u + c` in `u`,
/// the distance from `lo`.
struct AlongRay {
    inside: __m256d,
    lo: __m256d,
    hi: __m256d,
    width: __m256d,
    a: __m256d,
    b: __m256d,
    c: __m256d,
}

/// [`AlongRay`] for block `b`; `None` when the ray crosses none of its
/// boxes inside its interval.
///
/// # Safety
/// The CPU must have AVX2 and FMA (the caller is compiled for them).
#[inline(always)]
unsafe fn along_ray(b: &QuadricBlock, r: &RayLanes4, t_max: __m256d) -> Option<AlongRay> {
    // SAFETY (loads): the block's rows are aligned (see `load`).
    unsafe {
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
        // Some blocks a ray reaches are missed here: skip the rest then.
        if _mm256_movemask_pd(inside) == 0 {
            return None;
        }
        // The origin moved to the interval's start, relative to the centre.
        let p = [shifted(b, r, lo, 0), shifted(b, r, lo, 1), shifted(b, r, lo, 2)];
        let mut q = [_mm256_setzero_pd(); 10];
        for (qi, row) in q.iter_mut().zip(&b.q) {
            *qi = load(row);
        }
        let [dx, dy, dz] = r.dir;
        let a = quadratic_form(&q, dx, dy, dz);
        // b = ∇f(p)·dir, each component as the scalar `gradient`.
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
        Some(AlongRay {
            inside,
            lo,
            hi,
            width: _mm256_sub_pd(hi, lo),
            a,
            b: bb,
            c,
        })
    }
}

/// The lanes where `a` is zero or negligible over the interval, solved as
/// linear (as the scalar `is_linear` decides).
#[inline(always)]
unsafe fn linear_lanes(l: &AlongRay) -> __m256d {
    // SAFETY: the caller is compiled for AVX2.
    unsafe {
        let aw2 = _mm256_mul_pd(_mm256_mul_pd(abs(l.a), l.width), l.width);
        let bound = _mm256_mul_pd(
            _mm256_set1_pd(f64::EPSILON),
            _mm256_add_pd(_mm256_mul_pd(abs(l.b), l.width), abs(l.c)),
        );
        _mm256_or_pd(
            _mm256_cmp_pd::<_CMP_EQ_OQ>(l.a, _mm256_setzero_pd()),
            _mm256_cmp_pd::<_CMP_LE_OQ>(aw2, bound),
        )
    }
}

/// The discriminant `b² − 4ac` as `solve_quadratic` computes it (Kahan's:
/// the product rounded once), and the lanes where it is real (finite and
/// not negative).
#[inline(always)]
unsafe fn discriminant(l: &AlongRay) -> (__m256d, __m256d) {
    // SAFETY: the caller is compiled for AVX2 and FMA.
    unsafe {
        let four_ac = _mm256_mul_pd(_mm256_mul_pd(_mm256_set1_pd(4.0), l.a), l.c);
        let err = _mm256_fmadd_pd(_mm256_mul_pd(_mm256_set1_pd(-4.0), l.a), l.c, four_ac);
        let disc = _mm256_add_pd(
            _mm256_fmadd_pd(l.b, l.b, _mm256_xor_pd(four_ac, _mm256_set1_pd(-0.0))),
            err,
        );
        let real = _mm256_and_pd(
            _mm256_cmp_pd::<_CMP_GE_OQ>(disc, _mm256_setzero_pd()),
            _mm256_cmp_pd::<_CMP_LT_OQ>(disc, _mm256_set1_pd(f64::INFINITY)),
        );
        (disc, real)
    }
}

/// The four lanes' nearest roots inside their clipped intervals and
/// `(t_min, t_max)`: a mask of the lanes that have one (bit `k` for lane
/// `k`), their distances (+∞ in the other lanes) and where their
/// intervals start (`Quadric::interval_start`, for the hit).
///
/// Inlined into its caller's walk, which is compiled for AVX2 and FMA (a
/// call paid a frame, spills and a return through memory per block). No
/// closures here or in its helpers: a closure that is not inlined is
/// compiled without the caller's target features, and its intrinsics
/// become calls.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
pub unsafe fn closest4(b: &QuadricBlock, r: &RayLanes4, t_max: f64) -> (u32, __m256d, __m256d) {
    // SAFETY: the caller is compiled for AVX2 and FMA.
    unsafe {
        let t_max = _mm256_set1_pd(t_max);
        let Some(l) = along_ray(b, r, t_max) else {
            return (0, _mm256_set1_pd(f64::INFINITY), _mm256_setzero_pd());
        };
        let (lo, hi) = (l.lo, l.hi);
        let zero = _mm256_setzero_pd();
        let linear = linear_lanes(&l);
        let (t_linear, ok_linear) = accepts(
            _mm256_div_pd(_mm256_xor_pd(l.c, _mm256_set1_pd(-0.0)), l.b),
            lo,
            hi,
            r.t_min,
            t_max,
        );
        // `b != 0`, true for NaN as in the scalar code.
        let ok_linear = _mm256_and_pd(ok_linear, _mm256_cmp_pd::<_CMP_NEQ_UQ>(l.b, zero));
        // The quadratic, as `solve_quadratic`.
        let (disc, real) = discriminant(&l);
        let root = _mm256_sqrt_pd(disc);
        let half = _mm256_set1_pd(-0.5);
        let qq = _mm256_blendv_pd(
            _mm256_mul_pd(half, _mm256_add_pd(l.b, root)),
            _mm256_mul_pd(half, _mm256_sub_pd(l.b, root)),
            _mm256_cmp_pd::<_CMP_LT_OQ>(l.b, zero),
        );
        let t0 = _mm256_div_pd(qq, l.a);
        let t1 = _mm256_div_pd(l.c, qq);
        let ordered = _mm256_cmp_pd::<_CMP_LE_OQ>(t0, t1);
        let double_zero = _mm256_cmp_pd::<_CMP_EQ_OQ>(qq, zero);
        let u0 = _mm256_andnot_pd(double_zero, _mm256_blendv_pd(t1, t0, ordered));
        let u1 = _mm256_andnot_pd(double_zero, _mm256_blendv_pd(t0, t1, ordered));
        let (t_near, ok_near) = accepts(u0, lo, hi, r.t_min, t_max);
        let (t_far, ok_far) = accepts(u1, lo, hi, r.t_min, t_max);
        let t_quadratic = _mm256_blendv_pd(t_far, t_near, ok_near);
        let ok_quadratic = _mm256_and_pd(real, _mm256_or_pd(ok_near, ok_far));
        let t = _mm256_blendv_pd(t_quadratic, t_linear, linear);
        let ok = _mm256_and_pd(l.inside, _mm256_blendv_pd(ok_quadratic, ok_linear, linear));
        let t = _mm256_blendv_pd(_mm256_set1_pd(f64::INFINITY), t, ok);
        (_mm256_movemask_pd(ok) as u32, t, lo)
    }
}

/// The lanes with a root in their clipped intervals (bit `k` for lane
/// `k`), decided by signs as `Quadric::crosses` decides it, bit for bit:
/// no square root or division on the way (a shadow ray needs no distance).
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[inline(always)]
pub unsafe fn crosses4(b: &QuadricBlock, r: &RayLanes4, t_max: f64) -> u32 {
    // SAFETY: the caller is compiled for AVX2 and FMA.
    unsafe {
        let Some(l) = along_ray(b, r, _mm256_set1_pd(t_max)) else {
            return 0;
        };
        let zero = _mm256_setzero_pd();
        let (a, bb, c, w) = (l.a, l.b, l.c, l.width);
        // f(w) = (a w + b) w + c.
        let fw = _mm256_fmadd_pd(_mm256_fmadd_pd(a, w, bb), w, c);
        let change = _mm256_or_pd(
            _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_LE_OQ>(c, zero),
                _mm256_cmp_pd::<_CMP_GE_OQ>(fw, zero),
            ),
            _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GE_OQ>(c, zero),
                _mm256_cmp_pd::<_CMP_LE_OQ>(fw, zero),
            ),
        );
        let ok_linear = _mm256_and_pd(change, _mm256_cmp_pd::<_CMP_NEQ_UQ>(bb, zero));
        let (_, real) = discriminant(&l);
        let (a_pos, a_neg) = (positive(a), negative(a));
        let same_ac = _mm256_or_pd(_mm256_and_pd(a_pos, positive(c)), _mm256_and_pd(a_neg, negative(c)));
        let opposite_ab = _mm256_or_pd(_mm256_and_pd(a_pos, negative(bb)), _mm256_and_pd(a_neg, positive(bb)));
        let vertex_inside =
            _mm256_cmp_pd::<_CMP_LT_OQ>(abs(bb), _mm256_mul_pd(_mm256_mul_pd(_mm256_set1_pd(2.0), abs(a)), w));
        let both = _mm256_and_pd(_mm256_and_pd(same_ac, opposite_ab), vertex_inside);
        let ok_quadratic = _mm256_and_pd(real, _mm256_or_pd(change, both));
        let ok = _mm256_and_pd(l.inside, _mm256_blendv_pd(ok_quadratic, ok_linear, linear_lanes(&l)));
        _mm256_movemask_pd(ok) as u32
    }
}

/// The first lane holding the smallest of `t` (no NaN in it): the one a
/// test of the four in turn keeps, found without a branch per lane.
///
/// # Safety
/// The CPU must have AVX2.
#[inline(always)]
pub unsafe fn first_smallest(t: __m256d) -> usize {
    // SAFETY: the caller is compiled for AVX2.
    unsafe {
        let pairs = _mm256_min_pd(t, _mm256_permute_pd::<0b0101>(t));
        let all = _mm256_min_pd(pairs, _mm256_permute2f128_pd::<0x01>(pairs, pairs));
        (_mm256_movemask_pd(_mm256_cmp_pd::<_CMP_EQ_OQ>(t, all)) as u32).trailing_zeros() as usize
    }
}
