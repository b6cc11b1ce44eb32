//! Four triangles stored coordinate by coordinate, and the watertight
//! ray–triangle test of all four at once (Embree's `Triangle4` layout).
//!
//! A mesh keeps its triangles in BVH leaf order, each leaf padded to whole
//! blocks, so that a leaf is tested block by block with no gather through
//! an index list. The test is exactly [`Sheared::hit`]'s arithmetic of
//! Woop, Benthin and Wald (JCGT 2013), in `f64`, lane by lane: the same
//! operations in the same order (no fused multiply–add), so a block gives
//! bit for bit the results of testing its triangles one by one, and the
//! watertightness argument carries over (a shared edge's edge function is
//! computed from the same transformed vertices, exactly negated, in every
//! lane of every block). An empty lane (zero-area triangle) is never hit
//! (its determinant is 0); the mesh pads with repeats instead, which keep
//! the early rejection of missed blocks working (see `mesh.rs`).
//!
//! Two versions of the four-lane test: the portable one runs the
//! one-triangle test on each lane; on x86-64 CPUs with AVX2 the mesh's
//! walk, compiled for them, runs all four lanes in one register per
//! quantity (`hit4_avx2!`).

use crate::geometry::Ray;
use crate::math::Vec3;

/// Triangles per block.
pub const LANES: usize = 4;

/// Four triangles: `v[vertex][axis][lane]`, and each lane's primitive id
/// (`u32::MAX` for a padding lane). The ids sit with the vertices so that
/// a hit reads its id from the lines the test has just loaded, not from
/// an array of its own (a cache miss per hit on large meshes). 160 bytes
/// aligned to 32: every block spans exactly three cache lines (aligned to
/// 16, one in two would span four).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
pub struct TriangleBlock {
    v: [[[f32; LANES]; 3]; 3],
    ids: [u32; LANES],
}

impl TriangleBlock {
    /// Puts triangle `tri` (three vertices) in lane `lane`.
    pub fn set(&mut self, lane: usize, tri: [[f32; 3]; 3]) {
        for (rows, p) in self.v.iter_mut().zip(tri) {
            for (row, x) in rows.iter_mut().zip(p) {
                row[lane] = x;
            }
        }
    }

    /// Sets lane `lane`'s primitive id.
    pub fn set_id(&mut self, lane: usize, id: u32) {
        self.ids[lane] = id;
    }

    /// Lane `lane`'s primitive id (`u32::MAX` for padding).
    #[inline]
    pub fn id(&self, lane: usize) -> u32 {
        self.ids[lane]
    }

    /// The vertices of lane `lane`.
    #[inline]
    pub fn get(&self, lane: usize) -> [[f32; 3]; 3] {
        let v = &self.v;
        [0, 1, 2].map(|i| [v[i][0][lane], v[i][1][lane], v[i][2][lane]])
    }
}

/// Hits of one block: a bit per lane hit, and each lane's t and
/// barycentrics of vertices 1 and 2 (meaningful where the bit is set).
pub struct BlockHits {
    pub mask: u32,
    pub t: [f64; LANES],
    pub b1: [f64; LANES],
    pub b2: [f64; LANES],
}

impl BlockHits {
    const NONE: Self = Self {
        mask: 0,
        t: [0.0; LANES],
        b1: [0.0; LANES],
        b2: [0.0; LANES],
    };

    /// The lane of the closest hit (the first of equals, as testing the
    /// lanes one after another with a shrinking `t_max` would choose).
    #[inline(always)]
    pub fn closest(&self) -> Option<usize> {
        let mut m = self.mask;
        let mut best: Option<usize> = None;
        while m != 0 {
            let k = m.trailing_zeros() as usize;
            m &= m - 1;
            if best.is_none_or(|b| self.t[k] < self.t[b]) {
                best = Some(k);
            }
        }
        best
    }
}

/// A hit in a run of blocks: the slot (4 × block + lane, from the run's
/// start), t and the barycentrics of vertices 1 and 2.
#[derive(Clone, Copy, Debug)]
pub struct LaneHit {
    pub slot: usize,
    pub t: f64,
    pub b1: f64,
    pub b2: f64,
}

/// The closest-hit loop over blocks, written once for both block tests
/// (a macro rather than a closure, so that the AVX2 test is called from
/// the AVX2 function itself and can be inlined there).
macro_rules! closest_in {
    ($blocks:expr, $ray:expr, |$block:ident| $hit4:expr) => {{
        let mut best = None;
        for (b, $block) in $blocks.iter().enumerate() {
            let hits = $hit4;
            if let Some(k) = hits.closest() {
                $ray.t_max = hits.t[k];
                best = Some(LaneHit {
                    slot: b * LANES + k,
                    t: hits.t[k],
                    b1: hits.b1[k],
                    b2: hits.b2[k],
                });
            }
        }
        best
    }};
}

/// The AVX2 block test's body (see `Sheared::hit4_avx2`), a macro so
/// that the functions that loop over blocks contain it and need no call
/// per block (a function with target features cannot be forced inline).
/// Only for use inside functions compiled with AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
macro_rules! hit4_avx2 {
    ($s:expr, $block:expr, $ray:expr) => {{
        use std::arch::x86_64::*;
        let s: &Sheared4 = $s;
        let [rx, ry, rz] = s.rows;
        let [ox, oy, oz] = s.origin;
        let [sx, sy, _] = s.shear;
        // Row `off` (a byte offset below 48) of vertex `v`, widened to f64.
        // SAFETY: `rows` are the byte offsets of the three rows of four
        // f32s; unaligned loads.
        let load = |v: &[[f32; LANES]; 3], off: usize| {
            _mm256_cvtps_pd(unsafe { _mm_loadu_ps(v.as_ptr().cast::<u8>().add(off).cast::<f32>()) })
        };
        // Vertex i translated, permuted and sheared, as in `transform`.
        let vertex = |v: &[[f32; LANES]; 3]| {
            let z = _mm256_sub_pd(load(v, rz), oz);
            let x = _mm256_add_pd(_mm256_sub_pd(load(v, rx), ox), _mm256_mul_pd(sx, z));
            let y = _mm256_add_pd(_mm256_sub_pd(load(v, ry), oy), _mm256_mul_pd(sy, z));
            (x, y, z)
        };
        let (x0, y0, z0) = vertex(&$block.v[0]);
        let (x1, y1, z1) = vertex(&$block.v[1]);
        let (x2, y2, z2) = vertex(&$block.v[2]);
        let e0 = _mm256_sub_pd(_mm256_mul_pd(x1, y2), _mm256_mul_pd(y1, x2));
        let e1 = _mm256_sub_pd(_mm256_mul_pd(x2, y0), _mm256_mul_pd(y2, x0));
        let e2 = _mm256_sub_pd(_mm256_mul_pd(x0, y1), _mm256_mul_pd(y0, x1));
        let zero = _mm256_setzero_pd();
        // Outside where some edge function is negative and some positive:
        // the least below 0 and the largest above (for finite values, the
        // same lanes as testing each; a NaN lane only goes on to fail the
        // determinant's and t's tests below).
        let least = _mm256_min_pd(_mm256_min_pd(e0, e1), e2);
        let most = _mm256_max_pd(_mm256_max_pd(e0, e1), e2);
        let negative = _mm256_cmp_pd::<_CMP_LT_OQ>(least, zero);
        let positive = _mm256_cmp_pd::<_CMP_GT_OQ>(most, zero);
        let inside = !_mm256_movemask_pd(_mm256_and_pd(negative, positive)) as u32 & 0xF;
        // Most blocks a ray reaches it misses altogether: stop before t.
        if inside == 0 {
            BlockHits::NONE
        } else {
            let det = _mm256_add_pd(_mm256_add_pd(e0, e1), e2);
            let t_scaled = _mm256_mul_pd(
                _mm256_add_pd(
                    _mm256_add_pd(_mm256_mul_pd(e0, z0), _mm256_mul_pd(e1, z1)),
                    _mm256_mul_pd(e2, z2),
                ),
                s.shear[2],
            );
            let (t_min, t_max) = (_mm256_set1_pd($ray.t_min), _mm256_set1_pd($ray.t_max));
            let (lo, hi) = (_mm256_mul_pd(t_min, det), _mm256_mul_pd(t_max, det));
            let lt = |a, b| _mm256_cmp_pd::<_CMP_LT_OQ>(a, b);
            let gt = |a, b| _mm256_cmp_pd::<_CMP_GT_OQ>(a, b);
            // A negative determinant flips the comparisons on the scaled t.
            let in_range = _mm256_blendv_pd(
                _mm256_and_pd(gt(t_scaled, lo), lt(t_scaled, hi)),
                _mm256_and_pd(lt(t_scaled, lo), gt(t_scaled, hi)),
                lt(det, zero),
            );
            let nonzero = _mm256_cmp_pd::<_CMP_NEQ_UQ>(det, zero);
            let inv = _mm256_div_pd(_mm256_set1_pd(1.0), det);
            let t = _mm256_mul_pd(t_scaled, inv);
            let accepted = _mm256_and_pd(gt(t, t_min), lt(t, t_max));
            let mask = inside & _mm256_movemask_pd(_mm256_and_pd(_mm256_and_pd(nonzero, in_range), accepted)) as u32;
            let mut hits = BlockHits::NONE;
            hits.mask = mask;
            // SAFETY: each destination is four writable f64s; unaligned stores.
            unsafe {
                _mm256_storeu_pd(hits.t.as_mut_ptr(), t);
                _mm256_storeu_pd(hits.b1.as_mut_ptr(), _mm256_mul_pd(e1, inv));
                _mm256_storeu_pd(hits.b2.as_mut_ptr(), _mm256_mul_pd(e2, inv));
            }
            hits
        }
    }};
}

/// [`Sheared4`]'s closest-hit and any-hit loops over a run of blocks with
/// the AVX2 block test, compiled for the target features `$features`.
#[cfg(target_arch = "x86_64")]
macro_rules! block_loops {
    ($closest:ident, $any:ident, $features:literal, $cpu:literal) => {
        #[doc = concat!("[`Sheared::closest_portable`] with the AVX2 block test; callable only where the CPU has ", $cpu, ".")]
        #[target_feature(enable = $features)]
        #[inline]
        pub fn $closest(&self, blocks: &[TriangleBlock], ray: &mut Ray) -> Option<LaneHit> {
            closest_in!(blocks, ray, |block| hit4_avx2!(self, block, ray))
        }

        #[doc = concat!("[`Sheared::any_portable`] with the AVX2 block test; callable only where the CPU has ", $cpu, ".")]
        #[target_feature(enable = $features)]
        #[inline]
        pub fn $any(&self, blocks: &[TriangleBlock], ray: &Ray) -> bool {
            for b in blocks {
                if hit4_avx2!(self, b, ray).mask != 0 {
                    return true;
                }
            }
            false
        }
    };
}

/// The ray in Woop–Benthin–Wald form: the axis permutation that makes the
/// largest direction component z, and the shear that maps the ray onto +z.
#[derive(Clone, Copy)]
pub struct Sheared {
    k: [usize; 3],
    shear: Vec3,
    /// The origin's components in the order `k` (permuted once per ray,
    /// not once per block).
    origin_k: [f64; 3],
}

/// The axis orders `[kx, ky, kz]` for each `kz`: the cyclic successors,
/// so that the permutation keeps the winding.
const AXES: [[usize; 3]; 3] = [[1, 2, 0], [2, 0, 1], [0, 1, 2]];

impl Sheared {
    #[inline]
    pub fn new(ray: &Ray) -> Self {
        let (d, o) = (ray.dir, ray.origin);
        // The first largest |d| (as `max_position`), without branches.
        let a = d.abs();
        let kz = if a.z > a.x.max(a.y) { 2 } else { usize::from(a.y > a.x) };
        // The components in the order `AXES[kz]`, picked by selects rather
        // than by indexing an array on the stack: a load from the middle of
        // a just-stored vector may not forward from the store buffer.
        let cyclic = |v: Vec3| match kz {
            0 => Vec3::new(v.y, v.z, v.x),
            1 => Vec3::new(v.z, v.x, v.y),
            _ => v,
        };
        let (dk, ok) = (cyclic(d), cyclic(o));
        // One division: the shear multiplies by 1 / dz (the same shear for
        // every triangle of the ray, which is all watertightness needs).
        let inv = 1.0 / dk.z;
        Self {
            k: AXES[kz],
            shear: Vec3::new(-dk.x * inv, -dk.y * inv, inv),
            origin_k: ok.to_array(),
        }
    }

    /// Vertex `p` relative to the origin, permuted and sheared (x, y); z is
    /// left unscaled (it is scaled once, for t).
    #[inline(always)]
    fn transform(&self, p: [f32; 3]) -> Vec3 {
        let [kx, ky, kz] = self.k;
        let [ox, oy, oz] = self.origin_k;
        let z = p[kz] as f64 - oz;
        Vec3::new(
            (p[kx] as f64 - ox) + self.shear.x * z,
            (p[ky] as f64 - oy) + self.shear.y * z,
            z,
        )
    }

    /// The watertight test of one triangle: t and the barycentrics of
    /// vertices 1 and 2, when the ray meets it within (t_min, t_max). The
    /// reference that `hit4_avx2` must equal, lane by lane.
    #[inline(always)]
    pub fn hit(&self, [a, b, c]: [[f32; 3]; 3], ray: &Ray) -> Option<(f64, f64, f64)> {
        let (p0, p1, p2) = (self.transform(a), self.transform(b), self.transform(c));
        // Edge functions; e_i is the signed area opposite vertex i. Plain
        // products: each is exactly the negation of the shared edge's in
        // the neighbouring triangle, which is what watertightness needs.
        let e0 = p1.x * p2.y - p1.y * p2.x;
        let e1 = p2.x * p0.y - p2.y * p0.x;
        let e2 = p0.x * p1.y - p0.y * p1.x;
        if (e0 < 0.0 || e1 < 0.0 || e2 < 0.0) && (e0 > 0.0 || e1 > 0.0 || e2 > 0.0) {
            return None;
        }
        let det = e0 + e1 + e2;
        if det == 0.0 {
            return None;
        }
        let t_scaled = (e0 * p0.z + e1 * p1.z + e2 * p2.z) * self.shear.z;
        // Reject on the scaled t before dividing (det may be negative).
        if det < 0.0 && (t_scaled >= ray.t_min * det || t_scaled <= ray.t_max * det)
            || det > 0.0 && (t_scaled <= ray.t_min * det || t_scaled >= ray.t_max * det)
        {
            return None;
        }
        let inv = 1.0 / det;
        let t = t_scaled * inv;
        ray.accepts(t).then_some((t, e1 * inv, e2 * inv))
    }

    /// The closest hit among `blocks` within the ray's interval, which it
    /// shortens to that hit (portable path).
    #[inline(always)]
    pub fn closest_portable(&self, blocks: &[TriangleBlock], ray: &mut Ray) -> Option<LaneHit> {
        closest_in!(blocks, ray, |block| self.hit4_portable(block, ray))
    }

    /// Whether the ray meets any triangle of `blocks` (portable path).
    #[inline(always)]
    pub fn any_portable(&self, blocks: &[TriangleBlock], ray: &Ray) -> bool {
        blocks.iter().any(|b| self.hit4_portable(b, ray).mask != 0)
    }

    /// [`Self::hit`] for the four triangles of `block`, one after another
    /// (the portable path).
    #[inline(always)]
    pub fn hit4_portable(&self, block: &TriangleBlock, ray: &Ray) -> BlockHits {
        let mut hits = BlockHits::NONE;
        for lane in 0..LANES {
            if let Some((t, b1, b2)) = self.hit(block.get(lane), ray) {
                hits.mask |= 1 << lane;
                (hits.t[lane], hits.b1[lane], hits.b2[lane]) = (t, b1, b2);
            }
        }
        hits
    }
}

/// [`Sheared`] for the AVX2 block test: the rows' byte offsets within a
/// vertex (`k` times 16) and each term broadcast to four `f64` lanes,
/// once per ray.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub struct Sheared4 {
    rows: [usize; 3],
    origin: [std::arch::x86_64::__m256d; 3],
    shear: [std::arch::x86_64::__m256d; 3],
}

#[cfg(target_arch = "x86_64")]
impl Sheared4 {
    /// Callable only where the CPU has AVX2. (The walks use
    /// [`Self::from_ray`]; this is its reference.)
    #[cfg(test)]
    #[target_feature(enable = "avx2")]
    pub fn new(s: &Sheared) -> Self {
        use std::arch::x86_64::*;
        let row = std::mem::size_of::<[f32; LANES]>();
        Self {
            rows: s.k.map(|k| k * row),
            origin: s.origin_k.map(|o| _mm256_set1_pd(o)),
            shear: [s.shear.x, s.shear.y, s.shear.z].map(|x| _mm256_set1_pd(x)),
        }
    }

    /// `Self::new(&Sheared::new(ray))` (the same bits) straight from the
    /// ray, in vector registers: the axis order picked by one table
    /// lookup and applied by one lane permutation per vector, each term
    /// broadcast by one more (the scalar route cost about sixty
    /// instructions, at the first leaf of every ray that reaches one).
    /// Callable only where the CPU has AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn from_ray(ray: &Ray) -> Self {
        use std::arch::x86_64::*;
        /// Lane indices (pairs of 32-bit halves) of the cyclic orders
        /// `AXES[kz]`, lane 3 left as it is.
        const ORDER: [[i32; 8]; 3] = [
            [2, 3, 4, 5, 0, 1, 6, 7],
            [4, 5, 0, 1, 2, 3, 6, 7],
            [0, 1, 2, 3, 4, 5, 6, 7],
        ];
        let row = std::mem::size_of::<[f32; LANES]>();
        let (o, d) = (ray.origin, ray.dir);
        let a = d.abs();
        // The first largest |d|, as `Sheared::new` picks it.
        let kz = if a.z > a.x.max(a.y) { 2 } else { usize::from(a.y > a.x) };
        // SAFETY: `ORDER[kz]` is eight i32s; unaligned load.
        let order = unsafe { _mm256_loadu_si256(ORDER[kz].as_ptr().cast()) };
        let permute = |v: __m256d| _mm256_castps_pd(_mm256_permutevar8x32_ps(_mm256_castpd_ps(v), order));
        let ok = permute(_mm256_set_pd(0.0, o.z, o.y, o.x));
        let dk = permute(_mm256_set_pd(0.0, d.z, d.y, d.x));
        let inv = 1.0 / _mm256_cvtsd_f64(_mm256_permute4x64_pd::<0b10_10_10_10>(dk));
        // (−dx · inv, −dy · inv, inv): the negation is exact, so the
        // products are `Sheared::new`'s.
        let shear = _mm256_blend_pd::<0b0100>(
            _mm256_mul_pd(_mm256_xor_pd(dk, _mm256_set1_pd(-0.0)), _mm256_set1_pd(inv)),
            _mm256_set1_pd(inv),
        );
        let [kx, ky, kz] = AXES[kz];
        Self {
            rows: [kx * row, ky * row, kz * row],
            origin: [
                _mm256_permute4x64_pd::<0b00_00_00_00>(ok),
                _mm256_permute4x64_pd::<0b01_01_01_01>(ok),
                _mm256_permute4x64_pd::<0b10_10_10_10>(ok),
            ],
            shear: [
                _mm256_permute4x64_pd::<0b00_00_00_00>(shear),
                _mm256_permute4x64_pd::<0b01_01_01_01>(shear),
                _mm256_permute4x64_pd::<0b10_10_10_10>(shear),
            ],
        }
    }

    block_loops!(closest_avx2, any_avx2, "avx2,fma", "AVX2 and FMA (the AVX2 walks)");
    // The same loops again for the AVX-512 walks: copies of their own, so
    // that each walk is their only caller and inlines them (shared, LLVM
    // left them out of line).
    block_loops!(
        closest_avx512,
        any_avx512,
        "avx2,fma,avx512f,avx512vl",
        "AVX2, FMA and AVX-512 F and VL (the AVX-512 walks)"
    );

    /// [`Sheared::hit`] for the four triangles of `block` at once, in one
    /// AVX register per quantity: the same operations in the same order,
    /// so each lane's result is bit for bit the one-triangle test's.
    ///
    /// Callable only where the CPU has AVX2 and FMA.
    #[cfg(test)]
    #[target_feature(enable = "avx2,fma")]
    pub fn hit4_avx2(&self, block: &TriangleBlock, ray: &Ray) -> BlockHits {
        hit4_avx2!(self, block, ray)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The AVX2 test where the CPU has it, else the portable one.
    fn hits4(s: &Sheared, block: &TriangleBlock, ray: &Ray) -> BlockHits {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: just checked.
            return unsafe { Sheared4::new(s).hit4_avx2(block, ray) };
        }
        s.hit4_portable(block, ray)
    }

    fn coord() -> impl Strategy<Value = f32> {
        prop_oneof![-4.0f32..4.0, Just(0.0f32), Just(1.0f32), Just(-1.0f32)]
    }

    fn vertex() -> impl Strategy<Value = [f32; 3]> {
        [coord(), coord(), coord()]
    }

    proptest! {
        /// Every lane gives exactly the one-triangle test's answer, for
        /// triangles that share vertices, are degenerate, or are padding.
        #[test]
        fn a_block_agrees_bit_for_bit_with_single_triangles(
            pool in proptest::collection::vec(vertex(), 4..8),
            picks in proptest::collection::vec((0usize..8, 0usize..8, 0usize..8), 1..=4),
            origin in [-6.0f64..6.0, -6.0f64..6.0, -6.0f64..6.0],
            dir in [-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0],
            t_max in prop_oneof![Just(f64::INFINITY), 0.1f64..20.0],
        ) {
            let d = Vec3::from(dir);
            prop_assume!(d.length() > 1e-3);
            let mut ray = Ray::new(Vec3::from(origin), d);
            ray.t_max = t_max;
            let tris: Vec<[[f32; 3]; 3]> = picks
                .iter()
                .map(|&(a, b, c)| [pool[a % pool.len()], pool[b % pool.len()], pool[c % pool.len()]])
                .collect();
            let mut block = TriangleBlock::default();
            for (lane, &tri) in tris.iter().enumerate() {
                block.set(lane, tri);
            }
            let s = Sheared::new(&ray);
            let hits = hits4(&s, &block, &ray);
            for lane in 0..LANES {
                let one = s.hit(block.get(lane), &ray);
                prop_assert_eq!(hits.mask >> lane & 1 == 1, one.is_some(), "lane {}", lane);
                if let Some((t, b1, b2)) = one {
                    prop_assert_eq!(hits.t[lane].to_bits(), t.to_bits());
                    prop_assert_eq!(hits.b1[lane].to_bits(), b1.to_bits());
                    prop_assert_eq!(hits.b2[lane].to_bits(), b2.to_bits());
                }
                if lane >= tris.len() {
                    prop_assert!(one.is_none(), "padding is never hit");
                }
            }
        }
    }

    /// The walks' vector set-up of the sheared ray gives exactly the
    /// scalar one's terms, whichever axis is largest, ties, zeros and
    /// signed zeros included.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_vector_set_up_equals_the_scalar_one() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let lanes = |v: std::arch::x86_64::__m256d| -> [u64; 4] {
            // SAFETY: a __m256d is four f64s.
            unsafe { std::mem::transmute::<std::arch::x86_64::__m256d, [f64; 4]>(v) }.map(f64::to_bits)
        };
        let values = [0.0, -0.0, 1.0, -1.0, 0.5, -0.75, 1e-300, -3e7, 0.3];
        let mut checked = 0;
        for &dx in &values {
            for &dy in &values {
                for &dz in &values {
                    let dir = Vec3::new(dx, dy, dz);
                    if dir == Vec3::ZERO {
                        continue;
                    }
                    let ray = Ray::new(Vec3::new(dz - 2.0, dx * 3.0, 7.5 - dy), dir);
                    // SAFETY: AVX2 checked above.
                    let (a, b) = unsafe { (Sheared4::new(&Sheared::new(&ray)), Sheared4::from_ray(&ray)) };
                    assert_eq!(a.rows, b.rows, "{dir:?}");
                    for i in 0..3 {
                        assert_eq!(lanes(a.origin[i]), lanes(b.origin[i]), "{dir:?}");
                        assert_eq!(lanes(a.shear[i]), lanes(b.shear[i]), "{dir:?}");
                    }
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 9 * 9 * 9 - 8, "every direction but the eight zeros");
    }

    #[test]
    fn closest_takes_the_first_of_equal_distances() {
        let hits = BlockHits {
            mask: 0b1110,
            t: [0.5, 2.0, 1.0, 1.0],
            b1: [0.0; 4],
            b2: [0.0; 4],
        };
        assert_eq!(hits.closest(), Some(2));
        let none = BlockHits { mask: 0, ..hits };
        assert_eq!(none.closest(), None);
    }
}
