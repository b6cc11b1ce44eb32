//! The binned SAH build of the binary tree (Wald, "On fast construction
//! of SAH-based BVHs", 2007), which [`super::Bvh`] then collapses into
//! eight-wide nodes.
//!
//! At each node the primitive centroids are binned into 16 buckets along
//! each axis, and the split with the least surface-area-heuristic cost is
//! taken when it beats making a leaf. The two halves of large subtrees are
//! built in parallel, in the current rayon pool; the tree is the same
//! whatever the thread count.
//!
//! What keeps it lean: each node reads its items twice, once to bin them
//! and once to partition them. A node's box is the union of its side's
//! bins, found by the parent's SAH sweep, and its centroid bounds are
//! gathered while the parent partitions; nothing is re-read to find them.
//! Boxes stay in `f32` (rounded outwards once, when the items are made),
//! so unions are `f32` minima and maxima, which are exact; the SAH costs
//! and the bin of a centroid are computed in `f64`, from those `f32`
//! values.

use super::bvh::Box32;
use super::lanes::F4;
use crate::geometry::Aabb;
use std::mem::MaybeUninit;

/// Buckets per axis.
const BINS: usize = 16;
/// Deepest tree the build makes; the traversal stack holds this many nodes.
pub(super) const MAX_DEPTH: usize = 64;
/// Cost of one traversal step relative to one primitive test.
const TRAVERSAL_COST: f64 = 1.0;
/// Largest leaf the SAH may choose to keep.
const MAX_LEAF: usize = 8;

/// Subtrees with at least this many primitives build their two halves in
/// parallel (`rayon::join`); smaller ones are built serially. Tests of the
/// parallel build need more primitives than this.
pub const PARALLEL_BUILD: usize = 4096;

/// What the SAH charges for a leaf.
#[derive(Clone, Copy, Debug)]
pub struct LeafCost {
    /// Primitives tested together (SIMD lanes): one test per started block.
    pub block: usize,
    /// One test's cost, in traversal steps (a step tests one box).
    pub test: f64,
}

impl LeafCost {
    /// The cost of a leaf of `n` primitives.
    #[inline]
    fn leaf(&self, n: usize) -> f64 {
        n.div_ceil(self.block) as f64 * self.test
    }

    /// [`LeafCost::leaf`] by a shift where the block is a power of two,
    /// as the SIMD widths are (the sweep asks it 90 times a node, and a
    /// division is dear).
    #[inline(always)]
    fn leaf_fast(&self, n: usize, shift: Option<u32>) -> f64 {
        match shift {
            // Through `i64`, whose conversion is one instruction.
            Some(s) => ((n + self.block - 1) >> s) as i64 as f64 * self.test,
            None => self.leaf(n),
        }
    }
}

/// A node of the binary tree.
#[derive(Clone, Copy, Debug)]
pub(super) struct Node {
    pub bounds: Box32,
    /// Inner: index of the right child (the left one follows the node).
    /// Leaf: index of the first primitive.
    pub first: u32,
    /// 0 for inner nodes, else the number of primitives.
    pub count: u32,
}

impl Node {
    /// A leaf of `count` primitives from `first`.
    fn leaf(bounds: Box32, first: usize, count: usize) -> MaybeUninit<Self> {
        MaybeUninit::new(Self {
            bounds,
            first: first as u32,
            count: count as u32,
        })
    }

    /// An inner node whose right child is node `right`.
    fn inner(bounds: Box32, right: usize) -> MaybeUninit<Self> {
        MaybeUninit::new(Self {
            bounds,
            first: right as u32,
            count: 0,
        })
    }
}

/// A primitive during the build: its box rounded outwards to `f32`, lane 3
/// of `min` holding its number (as bits), lane 3 of `max` unused. 32
/// bytes, so that each half loads as one vector; the centroid is computed
/// when needed rather than stored.
#[derive(Clone, Copy)]
#[repr(C, align(16))]
pub(super) struct BuildItem {
    min: [f32; 4],
    max: [f32; 4],
}

impl BuildItem {
    #[inline]
    pub fn new(b: &Aabb, index: u32) -> Self {
        let b = Box32::outward(b);
        Self {
            min: [b.min[0], b.min[1], b.min[2], f32::from_bits(index)],
            max: [b.max[0], b.max[1], b.max[2], 0.0],
        }
    }

    /// The primitive's number.
    #[inline]
    pub fn index(&self) -> u32 {
        self.min[3].to_bits()
    }

    /// The centroid, in `f64` (exact: the sum of two `f32` fits).
    #[inline(always)]
    fn centroid(&self) -> [f64; 3] {
        [0, 1, 2].map(|k| 0.5 * (self.min[k] as f64 + self.max[k] as f64))
    }
}

/// A box being grown by unions, as two vectors (lane 3 is meaningless).
#[derive(Clone, Copy)]
struct Grow {
    min: F4,
    max: F4,
}

impl Grow {
    #[inline(always)]
    fn empty() -> Self {
        Self {
            min: F4::splat(f32::INFINITY),
            max: F4::splat(f32::NEG_INFINITY),
        }
    }

    /// The union with `it`'s box. The item is the first operand, so that
    /// a tie (say −0 against +0) keeps what the box held, as `Aabb::union`
    /// does.
    #[inline(always)]
    fn add(&mut self, it: &BuildItem) {
        self.min = F4::load(&it.min).min(self.min);
        self.max = F4::load(&it.max).max(self.max);
    }

    /// The union with another growing box (`o` first, as in [`Grow::add`]).
    #[inline(always)]
    fn merge(&mut self, o: &Grow) {
        self.min = o.min.min(self.min);
        self.max = o.max.max(self.max);
    }

    #[inline(always)]
    fn to_box32(self) -> Box32 {
        let (lo, hi) = (self.min.to_array(), self.max.to_array());
        Box32 {
            min: [lo[0], lo[1], lo[2]],
            max: [hi[0], hi[1], hi[2]],
        }
    }

    /// Surface area in `f64`, as `Aabb::surface_area` gives it for the
    /// same box, which must not be empty.
    #[inline(always)]
    fn area(self) -> f64 {
        let (lo, hi) = (self.min.to_array(), self.max.to_array());
        let e = [0, 1, 2].map(|k| hi[k] as f64 - lo[k] as f64);
        2.0 * (e[0] * e[1] + e[1] * e[2] + e[2] * e[0])
    }
}

/// The bounds of the centroids of a set of items.
#[derive(Clone, Copy)]
struct CentroidBounds {
    min: [f64; 3],
    max: [f64; 3],
}

impl CentroidBounds {
    const EMPTY: Self = Self {
        min: [f64::INFINITY; 3],
        max: [f64::NEG_INFINITY; 3],
    };

    /// Takes in the centroid `c` (`Aabb::include`'s rule on ties).
    #[inline(always)]
    fn include(&mut self, c: [f64; 3]) {
        for (k, &x) in c.iter().enumerate() {
            self.min[k] = if x < self.min[k] { x } else { self.min[k] };
            self.max[k] = if x > self.max[k] { x } else { self.max[k] };
        }
    }
}

/// What a node needs from its parent: its box and its centroids' bounds.
#[derive(Clone, Copy)]
struct Span {
    bounds: Box32,
    centroids: CentroidBounds,
}

impl Span {
    /// Found by reading every item (the root, and halves split by count).
    fn of(items: &[BuildItem]) -> Self {
        let mut g = Grow::empty();
        let mut centroids = CentroidBounds::EMPTY;
        for it in items {
            g.add(it);
            centroids.include(it.centroid());
        }
        Self {
            bounds: g.to_box32(),
            centroids,
        }
    }
}

/// Maps centroids to bins along each axis: `(c − min) · BINS / extent`.
struct Binning {
    min: [f64; 3],
    scale: [f64; 3],
}

impl Binning {
    fn new(c: &CentroidBounds) -> Self {
        let s = |k: usize| {
            let e = c.max[k] - c.min[k];
            if e > 0.0 {
                BINS as f64 / e
            } else {
                0.0
            }
        };
        Self {
            min: c.min,
            scale: [s(0), s(1), s(2)],
        }
    }

    /// The bin of centroid `c` on `axis`. The product is at least 0 (the
    /// centroid lies within the bounds the binning was made from), so it is
    /// clamped above only.
    #[inline(always)]
    fn bin(&self, c: &[f64; 3], axis: usize) -> usize {
        let x = (c[axis] - self.min[axis]) * self.scale[axis];
        truncate_to_bin(if x < (BINS - 1) as f64 { x } else { (BINS - 1) as f64 })
    }
}

/// `x` (in 0 ..= BINS − 1, or below 0 only by a bug) truncated to an
/// integer: one instruction, where `as` adds the checks of a saturating
/// conversion. Out of range, SSE2's conversion gives `i32::MIN`, which
/// becomes bin 0 as `as` would give.
#[inline(always)]
fn truncate_to_bin(x: f64) -> usize {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE2 is part of the x86-64 baseline.
    let i = unsafe {
        use std::arch::x86_64::*;
        _mm_cvttsd_si32(_mm_set_sd(x))
    };
    #[cfg(not(target_arch = "x86_64"))]
    let i = x as i32;
    i.max(0) as usize
}

/// The chosen split: its axis and last left bin, its SAH cost, and the
/// boxes of its two sides.
struct Split {
    axis: usize,
    bin: usize,
    cost: f64,
    left: Box32,
    right: Box32,
}

/// The cheapest binned SAH split of `items` (of box `bounds`), or `None`
/// when the centroids all coincide. One pass over the items fills the bins
/// of all three axes.
fn best_split(items: &[BuildItem], bounds: &Box32, binning: &Binning, leaf: LeafCost) -> Option<Split> {
    let bins = bin_items(items, binning);
    #[cfg(target_arch = "x86_64")]
    if super::bvh::has_avx2() {
        // SAFETY: the CPU has what the copy is compiled for.
        return unsafe { avx2::sweep(&bins, bounds, binning, leaf) };
    }
    sweep::<false>(&bins, bounds, binning, leaf)
}

/// The SAH sweep over the bins of every axis (`AVX2`: the areas in AVX2,
/// with the same bits).
#[inline(always)]
fn sweep<const AVX2: bool>(
    (bin_box, bin_count): &Bins,
    bounds: &Box32,
    binning: &Binning,
    leaf: LeafCost,
) -> Option<Split> {
    let area = |g: &Grow| {
        #[cfg(target_arch = "x86_64")]
        if AVX2 {
            // SAFETY: `AVX2` is set only in the AVX2 copy.
            return unsafe { avx2::area(g) };
        }
        g.area()
    };
    let parent_area = bounds.to_aabb().surface_area().max(f64::MIN_POSITIVE);
    let shift = leaf.block.is_power_of_two().then(|| leaf.block.trailing_zeros());
    let mut best: Option<(usize, usize, f64)> = None;
    for axis in 0..3 {
        if binning.scale[axis] == 0.0 {
            continue;
        }
        let (bins, counts) = (&bin_box[axis], &bin_count[axis]);
        // Only the non-empty bins matter: a split after an empty bin costs
        // the same as the one before it, which comes first and wins.
        let mut full = [0u8; BINS];
        let mut m = 0;
        for (b, &c) in counts.iter().enumerate() {
            full[m] = b as u8;
            m += usize::from(c > 0);
        }
        if m < 2 {
            continue;
        }
        // Sweep from the right for the right sides' costs (area times
        // leaf cost): entry `j` covers full bins `j..m`.
        let mut right_cost = [0.0f64; BINS];
        let mut right_count = [0usize; BINS];
        let (mut acc, mut cnt) = (Grow::empty(), 0);
        for j in (1..m).rev() {
            let b = full[j] as usize;
            acc.merge(&bins[b]);
            cnt += counts[b] as usize;
            right_cost[j] = area(&acc) * leaf.leaf_fast(cnt, shift);
            right_count[j] = cnt;
        }
        let (mut acc, mut cnt) = (Grow::empty(), 0);
        for j in 0..m - 1 {
            let b = full[j] as usize;
            acc.merge(&bins[b]);
            cnt += counts[b] as usize;
            let cost = TRAVERSAL_COST + (area(&acc) * leaf.leaf_fast(cnt, shift) + right_cost[j + 1]) / parent_area;
            if best.is_none_or(|(_, _, c)| cost < c) {
                best = Some((axis, b, cost));
            }
        }
    }
    // The two sides' boxes, merged in the sweeps' orders.
    best.map(|(axis, bin, cost)| {
        let bins = &bin_box[axis];
        let (mut left, mut right) = (Grow::empty(), Grow::empty());
        bins[..=bin].iter().for_each(|b| left.merge(b));
        bins[bin + 1..].iter().rev().for_each(|b| right.merge(b));
        Split {
            axis,
            bin,
            cost,
            left: left.to_box32(),
            right: right.to_box32(),
        }
    })
}

/// Each bin's box and count, on every axis.
type Bins = ([[Grow; BINS]; 3], [[u32; BINS]; 3]);

/// Bins `items` on all three axes.
fn bin_items(items: &[BuildItem], binning: &Binning) -> Bins {
    #[cfg(target_arch = "x86_64")]
    if super::bvh::has_avx2() {
        // SAFETY: the CPU has what the copy is compiled for.
        return unsafe { avx2::bin_items(items, binning) };
    }
    bin_items_portable(items, binning)
}

fn bin_items_portable(items: &[BuildItem], binning: &Binning) -> Bins {
    let mut bin_box = [[Grow::empty(); BINS]; 3];
    let mut bin_count = [[0u32; BINS]; 3];
    for it in items {
        let c = it.centroid();
        for axis in 0..3 {
            let b = binning.bin(&c, axis);
            bin_box[axis][b].add(it);
            bin_count[axis][b] += 1;
        }
    }
    (bin_box, bin_count)
}

/// What [`partition`] returns: the count of the first part and the
/// centroid bounds of both parts.
type Parts = (usize, CentroidBounds, CentroidBounds);

/// Moves the items whose centroid bin on `axis` is at most `bin` to the
/// front, each swapped with the first item not yet moved (so the front
/// keeps its order); returns their count and the centroid bounds of both
/// sides.
fn partition(items: &mut [BuildItem], binning: &Binning, axis: usize, bin: usize) -> Parts {
    #[cfg(target_arch = "x86_64")]
    if super::bvh::has_avx2() {
        // SAFETY: as in `bin_items`.
        return unsafe { avx2::partition(items, binning, axis, bin) };
    }
    partition_portable(items, binning, axis, bin)
}

fn partition_portable(items: &mut [BuildItem], binning: &Binning, axis: usize, bin: usize) -> Parts {
    let (mut left, mut right) = (CentroidBounds::EMPTY, CentroidBounds::EMPTY);
    let mut i = 0;
    for j in 0..items.len() {
        let c = items[j].centroid();
        if binning.bin(&c, axis) <= bin {
            left.include(c);
            items.swap(i, j);
            i += 1;
        } else {
            right.include(c);
        }
    }
    (i, left, right)
}

/// The binning and the partition in AVX2: a centroid's three
/// coordinates, and their three bins, in one pass of four `f64` lanes.
/// Each lane does the portable code's operations in its order, so the
/// bits are the same (tested); lane 3 carries zeros.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::*;
    use std::arch::x86_64::*;

    /// The centroid, lanes 0–2 (lane 3 is 0: the item number in `min`'s
    /// lane 3 is masked off before it is converted).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn centroid(it: &BuildItem) -> __m256d {
        // SAFETY: items are 16-byte aligned, four f32 per half.
        let (lo, hi) = unsafe { (_mm_load_ps(it.min.as_ptr()), _mm_load_ps(it.max.as_ptr())) };
        let lo = _mm_blend_ps::<0b1000>(lo, _mm_setzero_ps());
        _mm256_mul_pd(
            _mm256_set1_pd(0.5),
            _mm256_add_pd(_mm256_cvtps_pd(lo), _mm256_cvtps_pd(hi)),
        )
    }

    /// The binning's origin and scale as lanes (lane 3: 0).
    #[target_feature(enable = "avx2")]
    #[inline]
    fn lanes(b: &Binning) -> (__m256d, __m256d) {
        (
            _mm256_setr_pd(b.min[0], b.min[1], b.min[2], 0.0),
            _mm256_setr_pd(b.scale[0], b.scale[1], b.scale[2], 0.0),
        )
    }

    /// The bins of centroid `c` on the three axes, as [`Binning::bin`]
    /// gives them: the `min` keeps 15 when the product is NaN, like the
    /// portable comparison, and the truncation's out-of-range value
    /// (`i32::MIN`) becomes 0.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn bins(c: __m256d, min: __m256d, scale: __m256d) -> [i32; 4] {
        let x = _mm256_mul_pd(_mm256_sub_pd(c, min), scale);
        let x = _mm256_min_pd(x, _mm256_set1_pd((BINS - 1) as f64));
        let b = _mm_max_epi32(_mm256_cvttpd_epi32(x), _mm_setzero_si128());
        let mut out = [0i32; 4];
        // SAFETY: four writable i32s; unaligned store.
        unsafe { _mm_storeu_si128(out.as_mut_ptr().cast(), b) };
        out
    }

    /// [`Grow::area`]: the extents' products in one pass of four lanes,
    /// summed in the portable order.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) fn area(g: &Grow) -> f64 {
        let e = _mm256_sub_pd(_mm256_cvtps_pd(g.max.m128()), _mm256_cvtps_pd(g.min.m128()));
        // (e1, e2, e0, e3): the products e0·e1, e1·e2, e2·e0.
        let p = _mm256_mul_pd(e, _mm256_permute4x64_pd::<0b11_00_10_01>(e));
        let (p01, p2) = (_mm256_castpd256_pd128(p), _mm256_extractf128_pd::<1>(p));
        let sum = _mm_add_sd(_mm_add_sd(p01, _mm_unpackhi_pd(p01, p01)), p2);
        2.0 * _mm_cvtsd_f64(sum)
    }

    #[target_feature(enable = "avx2")]
    pub(super) fn sweep(bins: &Bins, bounds: &Box32, binning: &Binning, leaf: LeafCost) -> Option<Split> {
        super::sweep::<true>(bins, bounds, binning, leaf)
    }

    #[target_feature(enable = "avx2")]
    pub(super) fn bin_items(items: &[BuildItem], binning: &Binning) -> Bins {
        let mut bin_box = [[Grow::empty(); BINS]; 3];
        let mut bin_count = [[0u32; BINS]; 3];
        let (min, scale) = lanes(binning);
        for it in items {
            let b = bins(centroid(it), min, scale);
            for axis in 0..3 {
                let b = b[axis] as usize & (BINS - 1);
                bin_box[axis][b].add(it);
                bin_count[axis][b] += 1;
            }
        }
        (bin_box, bin_count)
    }

    #[target_feature(enable = "avx2")]
    pub(super) fn partition(items: &mut [BuildItem], binning: &Binning, axis: usize, bin: usize) -> Parts {
        let (min, scale) = lanes(binning);
        let (mut left_min, mut left_max) = (_mm256_set1_pd(f64::INFINITY), _mm256_set1_pd(f64::NEG_INFINITY));
        let (mut right_min, mut right_max) = (left_min, left_max);
        let mut i = 0;
        for j in 0..items.len() {
            let c = centroid(&items[j]);
            // `c` first: a tie keeps what the bounds held, as
            // `CentroidBounds::include` does.
            if bins(c, min, scale)[axis] as usize <= bin {
                (left_min, left_max) = (_mm256_min_pd(c, left_min), _mm256_max_pd(c, left_max));
                items.swap(i, j);
                i += 1;
            } else {
                (right_min, right_max) = (_mm256_min_pd(c, right_min), _mm256_max_pd(c, right_max));
            }
        }
        let bounds = |lo: __m256d, hi: __m256d| {
            let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
            // SAFETY: four writable f64s each; unaligned stores.
            unsafe {
                _mm256_storeu_pd(a.as_mut_ptr(), lo);
                _mm256_storeu_pd(b.as_mut_ptr(), hi);
            }
            CentroidBounds {
                min: [a[0], a[1], a[2]],
                max: [b[0], b[1], b[2]],
            }
        };
        (i, bounds(left_min, left_max), bounds(right_min, right_max))
    }
}

/// Where to split `items` of `span` (sorted in place so that the first
/// part comes first), with the two parts' spans; `None` for a leaf. A
/// leaf is kept when it is cheaper than any split and holds at most
/// `MAX_LEAF` primitives.
fn split(items: &mut [BuildItem], span: &Span, depth: usize, cost: LeafCost) -> Option<(usize, Span, Span)> {
    let n = items.len();
    if n <= 1 || depth + 1 >= MAX_DEPTH {
        return None;
    }
    // A split costs at least one traversal step, so a leaf that costs no
    // more is kept whatever the bins would say: no need to bin. (This
    // ends most small nodes: four spheres are one test.)
    if n <= MAX_LEAF && cost.leaf(n) <= TRAVERSAL_COST {
        return None;
    }
    let binning = Binning::new(&span.centroids);
    let by_count = |items: &mut [BuildItem]| {
        let (l, r) = items.split_at(n / 2);
        Some((n / 2, Span::of(l), Span::of(r)))
    };
    match best_split(items, &span.bounds, &binning, cost) {
        Some(s) if s.cost < cost.leaf(n) || n > MAX_LEAF => {
            let (mid, lc, rc) = partition(items, &binning, s.axis, s.bin);
            if mid == 0 || mid == n {
                return by_count(items);
            }
            let left = Span {
                bounds: s.left,
                centroids: lc,
            };
            let right = Span {
                bounds: s.right,
                centroids: rc,
            };
            Some((mid, left, right))
        }
        // All centroids coincide: split the list in half.
        None if n > MAX_LEAF => by_count(items),
        _ => None,
    }
}

/// The build's binary tree: slots of which the reachable ones are written.
pub(super) struct BuildTree<'a> {
    slots: &'a [MaybeUninit<Node>],
}

impl BuildTree<'_> {
    /// Node `i`, which must be reachable from the root.
    #[inline]
    pub fn node(&self, i: usize) -> &Node {
        // SAFETY: `build_subtree` writes every node it links: the root of
        // each subtree, and a child index only after building that child.
        unsafe { self.slots[i].assume_init_ref() }
    }

    /// The children of inner node `i`.
    #[inline]
    pub fn children(&self, i: usize) -> [usize; 2] {
        [i + 1, self.node(i).first as usize]
    }
}

/// Builds the binary tree over `items` (reordered in place into the order
/// in which the caller must store its primitives) and hands it to `use_tree`
/// with its node count.
pub(super) fn build<R>(items: &mut [BuildItem], cost: LeafCost, use_tree: impl FnOnce(&BuildTree, usize) -> R) -> R {
    debug_assert!(!items.is_empty());
    // A binary tree over n primitives has at most 2n − 1 nodes: each
    // subtree gets exactly that many slots, so that the two halves of a
    // split fill disjoint parts of one array, in parallel, with no copy.
    // Subtrees built sequentially pack their nodes at the start of their
    // share (`build_compact`): the slots left over by leaves of several
    // primitives are never written, and their pages never become resident.
    let mut slots: Vec<MaybeUninit<Node>> = Vec::with_capacity(2 * items.len() - 1);
    // SAFETY: `MaybeUninit` needs no initialisation.
    unsafe { slots.set_len(2 * items.len() - 1) };
    let span = Span::of(items);
    let count = build_subtree(items, &span, 0, 0, &mut slots, 0, cost);
    use_tree(&BuildTree { slots: &slots }, count)
}

/// Builds the subtree over `items` (of `span`, whose first primitive will
/// sit at `offset`) into `slots` (exactly `2 · items.len() − 1` of them,
/// the first being global slot `base`): its root in the first slot, the
/// left subtree right after it, the right subtree after the left one's
/// share. Subtrees of at least `PARALLEL_BUILD` primitives build their
/// halves in parallel; smaller ones are built sequentially by
/// [`build_compact`]. Returns the number of nodes made.
fn build_subtree(
    items: &mut [BuildItem],
    span: &Span,
    offset: usize,
    depth: usize,
    slots: &mut [MaybeUninit<Node>],
    base: usize,
    cost: LeafCost,
) -> usize {
    debug_assert_eq!(slots.len(), 2 * items.len() - 1);
    if items.len() < PARALLEL_BUILD {
        let mut used = 0;
        build_compact(items, span, offset, depth, slots, base, &mut used, cost);
        return used;
    }
    let Some((mid, ls, rs)) = split(items, span, depth, cost) else {
        slots[0] = Node::leaf(span.bounds, offset, items.len());
        return 1;
    };
    let right_base = base + 2 * mid;
    slots[0] = Node::inner(span.bounds, right_base);
    let (l, r) = items.split_at_mut(mid);
    let (left_slots, right_slots) = slots[1..].split_at_mut(2 * mid - 1);
    let (nl, nr) = rayon::join(
        move || build_subtree(l, &ls, offset, depth + 1, left_slots, base + 1, cost),
        move || build_subtree(r, &rs, offset + mid, depth + 1, right_slots, right_base, cost),
    );
    1 + nl + nr
}

/// Builds the subtree over `items` (of `span`) sequentially into the first
/// slots of `slots` (global slot `base` on), in depth-first order from
/// slot `*used`, which it advances past the nodes it makes: a node's left
/// child follows it, its right child follows the left subtree. Unlike the
/// fixed shares of [`build_subtree`] (which let parallel halves write
/// disjoint slots), the nodes are packed, so the unused rest of the share
/// is never written and its pages never become resident: with leaves of
/// four primitives that is three quarters of the slots.
#[allow(clippy::too_many_arguments)]
fn build_compact(
    items: &mut [BuildItem],
    span: &Span,
    offset: usize,
    depth: usize,
    slots: &mut [MaybeUninit<Node>],
    base: usize,
    used: &mut usize,
    cost: LeafCost,
) {
    let me = *used;
    *used += 1;
    let Some((mid, ls, rs)) = split(items, span, depth, cost) else {
        slots[me] = Node::leaf(span.bounds, offset, items.len());
        return;
    };
    let (l, r) = items.split_at_mut(mid);
    build_compact(l, &ls, offset, depth + 1, slots, base, used, cost);
    let right = base + *used;
    build_compact(r, &rs, offset + mid, depth + 1, slots, base, used, cost);
    slots[me] = Node::inner(span.bounds, right);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;

    /// The tree as nested values: leaves (first, count) and inner nodes,
    /// each with its box's bits.
    #[derive(Debug, PartialEq)]
    enum Tree {
        Leaf([u32; 6], usize, usize),
        Inner([u32; 6], Box<Tree>, Box<Tree>),
    }

    fn bits(b: &Box32) -> [u32; 6] {
        [b.min[0], b.min[1], b.min[2], b.max[0], b.max[1], b.max[2]].map(f32::to_bits)
    }

    fn nested(tree: &BuildTree, i: usize) -> Tree {
        let n = tree.node(i);
        if n.count > 0 {
            return Tree::Leaf(bits(&n.bounds), n.first as usize, n.count as usize);
        }
        let [l, r] = tree.children(i);
        Tree::Inner(bits(&n.bounds), Box::new(nested(tree, l)), Box::new(nested(tree, r)))
    }

    /// The build as first written, plainly: every node folds its items'
    /// boxes and centroids, bins them into all sixteen bins of each axis
    /// in `f64`, and sweeps every bin. The lean build must make exactly
    /// this tree, with its items in exactly this order.
    fn reference(items: &mut [BuildItem], offset: usize, depth: usize, cost: LeafCost) -> Tree {
        let aabb = |it: &BuildItem| {
            Box32 {
                min: [it.min[0], it.min[1], it.min[2]],
                max: [it.max[0], it.max[1], it.max[2]],
            }
            .to_aabb()
        };
        let bounds = items.iter().fold(Aabb::EMPTY, |b, it| b.union(aabb(it)));
        let leaf = |items: &[BuildItem]| Tree::Leaf(bits(&Box32::outward(&bounds)), offset, items.len());
        let n = items.len();
        if n <= 1 || depth + 1 >= MAX_DEPTH {
            return leaf(items);
        }
        let centroids = Aabb::from_points(items.iter().map(|it| aabb(it).center()));
        let e = centroids.extent();
        let scale = [e.x, e.y, e.z].map(|x| if x > 0.0 { BINS as f64 / x } else { 0.0 });
        let bin = |it: &BuildItem, axis: usize| {
            (((aabb(it).center()[axis] - centroids.min[axis]) * scale[axis]) as usize).min(BINS - 1)
        };
        let mut bin_bounds = [[Aabb::EMPTY; BINS]; 3];
        let mut bin_count = [[0usize; BINS]; 3];
        for it in items.iter() {
            for axis in 0..3 {
                let b = bin(it, axis);
                bin_bounds[axis][b] = bin_bounds[axis][b].union(aabb(it));
                bin_count[axis][b] += 1;
            }
        }
        let mut best: Option<(usize, usize, f64)> = None;
        for axis in 0..3 {
            if scale[axis] == 0.0 {
                continue;
            }
            for b in 0..BINS - 1 {
                let side = |bins: std::ops::Range<usize>| {
                    bins.fold((Aabb::EMPTY, 0), |(a, c), k| {
                        (a.union(bin_bounds[axis][k]), c + bin_count[axis][k])
                    })
                };
                let ((la, lc), (ra, rc)) = (side(0..b + 1), side(b + 1..BINS));
                if lc == 0 || rc == 0 {
                    continue;
                }
                let c = TRAVERSAL_COST
                    + (la.surface_area() * cost.leaf(lc) + ra.surface_area() * cost.leaf(rc))
                        / bounds.surface_area().max(f64::MIN_POSITIVE);
                if best.is_none_or(|(_, _, bc)| c < bc) {
                    best = Some((axis, b, c));
                }
            }
        }
        let mid = match best {
            Some((axis, b, c)) if c < cost.leaf(n) || n > MAX_LEAF => {
                let mut i = 0;
                for j in 0..n {
                    if bin(&items[j], axis) <= b {
                        items.swap(i, j);
                        i += 1;
                    }
                }
                if i == 0 || i == n {
                    n / 2
                } else {
                    i
                }
            }
            None if n > MAX_LEAF => n / 2,
            _ => return leaf(items),
        };
        let (l, r) = items.split_at_mut(mid);
        let left = reference(l, offset, depth + 1, cost);
        let right = reference(r, offset + mid, depth + 1, cost);
        Tree::Inner(bits(&Box32::outward(&bounds)), Box::new(left), Box::new(right))
    }

    fn same_as_reference(boxes: &[Aabb], cost: LeafCost) {
        let items: Vec<BuildItem> = boxes
            .iter()
            .enumerate()
            .map(|(i, b)| BuildItem::new(b, i as u32))
            .collect();
        let mut expected_items = items.clone();
        let expected = reference(&mut expected_items, 0, 0, cost);
        let mut got_items = items;
        let got = build(&mut got_items, cost, |tree, _| nested(tree, 0));
        assert!(got == expected, "{} boxes: the trees differ", boxes.len());
        let order = |v: &[BuildItem]| v.iter().map(BuildItem::index).collect::<Vec<_>>();
        assert_eq!(order(&got_items), order(&expected_items));
    }

    fn rng(mut s: u64) -> impl FnMut() -> f64 {
        move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// The AVX2 binning, partition and sweep give the portable code's bits
    /// (the test above runs only whichever copy this CPU picks).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_paths_match_the_portable_ones() {
        if !super::super::bvh::has_avx2() {
            return;
        }
        let grow_bits = |g: &Grow| {
            let (lo, hi) = (g.min.to_array(), g.max.to_array());
            [lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]].map(f32::to_bits)
        };
        let bins_bits = |(boxes, counts): &Bins| {
            let b: Vec<_> = boxes.iter().flatten().map(grow_bits).collect();
            (b, *counts)
        };
        let cb_bits = |c: &CentroidBounds| [c.min, c.max].concat().iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let mut rnd = rng(11);
        let cube = |c: Vec3, r: f64| Aabb::new(c - Vec3::splat(r), c + Vec3::splat(r));
        let sets: Vec<Vec<Aabb>> = vec![
            (0..3000)
                .map(|_| cube(Vec3::new(rnd(), rnd(), rnd()) * 50.0 - Vec3::splat(25.0), 0.2 * rnd()))
                .collect(),
            (0..729)
                .map(|i| cube(Vec3::new((i % 9) as f64, -(((i / 9) % 9) as f64), (i / 81) as f64), 0.5))
                .collect(),
            (0..1000)
                .map(|i| {
                    let s = if i % 3 == 0 { 1e-30 } else { 1e30 };
                    cube(Vec3::new(rnd(), -rnd(), rnd()) * s, s * 1e-2)
                })
                .collect(),
        ];
        for boxes in &sets {
            let items: Vec<BuildItem> = boxes
                .iter()
                .enumerate()
                .map(|(i, b)| BuildItem::new(b, i as u32))
                .collect();
            let span = Span::of(&items);
            let binning = Binning::new(&span.centroids);
            let portable = bin_items_portable(&items, &binning);
            // SAFETY: the CPU has AVX2 (checked above).
            let fast = unsafe { avx2::bin_items(&items, &binning) };
            assert!(bins_bits(&portable) == bins_bits(&fast), "bins differ");
            for cost in [LeafCost { block: 4, test: 1.0 }, LeafCost { block: 3, test: 2.5 }] {
                let slow = sweep::<false>(&portable, &span.bounds, &binning, cost).unwrap();
                // SAFETY: as above.
                let quick = unsafe { avx2::sweep(&portable, &span.bounds, &binning, cost) }.unwrap();
                assert_eq!(
                    (slow.axis, slow.bin, slow.cost.to_bits()),
                    (quick.axis, quick.bin, quick.cost.to_bits())
                );
                assert_eq!(
                    (bits(&slow.left), bits(&slow.right)),
                    (bits(&quick.left), bits(&quick.right))
                );
            }
            for axis in 0..3 {
                for bin in [0, 7, BINS - 2] {
                    let (mut a, mut b) = (items.clone(), items.clone());
                    let (na, la, ra) = partition_portable(&mut a, &binning, axis, bin);
                    // SAFETY: as above.
                    let (nb, lb, rb) = unsafe { avx2::partition(&mut b, &binning, axis, bin) };
                    assert_eq!(na, nb);
                    assert_eq!((cb_bits(&la), cb_bits(&ra)), (cb_bits(&lb), cb_bits(&rb)));
                    let order = |v: &[BuildItem]| v.iter().map(BuildItem::index).collect::<Vec<_>>();
                    assert_eq!(order(&a), order(&b));
                }
            }
        }
    }

    #[test]
    fn makes_the_plain_builds_tree() {
        let cube = |c: Vec3, r: f64| Aabb::new(c - Vec3::splat(r), c + Vec3::splat(r));
        let mut rnd = rng(7);
        // Random spheres, more than PARALLEL_BUILD so that the parallel
        // path runs, with leaves costed as the scenes cost them.
        let spheres: Vec<_> = (0..3 * PARALLEL_BUILD)
            .map(|_| cube(Vec3::new(rnd(), rnd(), rnd()) * 20.0, 0.01 + 0.3 * rnd()))
            .collect();
        for cost in [(1, 1.0), (4, 1.0), (8, 1.0), (1, 20.0), (3, 1.5)] {
            same_as_reference(
                &spheres,
                LeafCost {
                    block: cost.0,
                    test: cost.1,
                },
            );
        }
        // A lattice: centroids on bin boundaries, many ties, zero extents
        // on some axes, and coordinates that are exactly 0 and −0.
        let lattice: Vec<_> = (0..1000)
            .map(|i| {
                let c = Vec3::new((i % 10) as f64, ((i / 10) % 10) as f64, -((i / 100) as f64));
                cube(c * 0.5, 0.25)
            })
            .collect();
        same_as_reference(&lattice, LeafCost { block: 4, test: 1.0 });
        let flat: Vec<_> = (0..500)
            .map(|i| {
                let x = (i as f64 * 0.37).sin() * 1e6;
                Aabb::new(Vec3::new(x, 0.0, -1.0), Vec3::new(x + 1e-3, 0.0, 1.0))
            })
            .collect();
        same_as_reference(&flat, LeafCost { block: 1, test: 1.0 });
        // All boxes the same: split by count, never by bins.
        let same = vec![cube(Vec3::splat(3.0), 1.0); 100];
        same_as_reference(&same, LeafCost { block: 4, test: 1.0 });
        // Tiny and huge coordinates together.
        let mixed: Vec<_> = (0..2000)
            .map(|i| {
                let s = if i % 2 == 0 { 1e-30 } else { 1e30 };
                cube(Vec3::new(rnd(), rnd(), rnd()) * s, s * 1e-3)
            })
            .collect();
        same_as_reference(&mixed, LeafCost { block: 4, test: 1.0 });
    }
}
