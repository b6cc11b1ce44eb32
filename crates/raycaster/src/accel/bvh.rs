//! Bounding volume hierarchy: binned SAH build, flat node array, ordered
//! traversal.
//!
//! Build (Wald, "On fast construction of SAH-based BVHs", 2007): at each
//! node the primitive centroids are binned into 16 buckets along each axis,
//! and the split with the least surface-area-heuristic cost is taken when it
//! beats making a leaf. The two halves of large subtrees are built in
//! parallel, in the current rayon pool (the tree is the same whatever the
//! thread count). Nodes live in one `Vec`; an inner node's two
//! children sit side by side at `first` and `first + 1`, a leaf's primitives
//! are the range `first .. first + count` of the caller's primitive array,
//! which the build reorders (no indirection when traversing).
//!
//! For traversal the binary tree is collapsed into 8-wide nodes
//! (`Node8`). The walk keeps a fixed-size stack on the machine stack,
//! tests a node's eight boxes in one slab test with the ray's precomputed
//! reciprocal direction, visits the nearest child first, and skips any
//! child whose entry distance is beyond the closest hit found so far.
//! Shadow rays stop at the first hit. Each slab distance is one fused
//! multiply–add, `plane · inv − origin · inv`, with the ray's terms
//! rounded outwards (see `RayLanes`). The walk is compiled twice: the
//! AVX2 one (chosen at run time by [`has_avx2_fma`]) tests a node's eight
//! lanes in one register with FMA; the portable one computes the same
//! distances in `f64` and rounds them once more, as conservatively.

use crate::geometry::{Aabb, Ray};
use crate::math::Vec3;
use rayon::prelude::*;
use std::mem::MaybeUninit;

use super::sah_build::{BuildItem, BuildTree, Node, MAX_DEPTH};
pub use super::sah_build::{LeafCost, PARALLEL_BUILD};

/// Whether the CPU has what the AVX2 walks are compiled for (every CPU
/// with AVX2 has BMI1 and POPCNT too; checked all the same).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub fn has_avx2() -> bool {
    cpu_level() >= CPU_AVX2
}

/// [`has_avx2`] and FMA: what the mesh and sphere-set leaf tests are
/// compiled for.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub fn has_avx2_fma() -> bool {
    cpu_level() >= CPU_AVX2_FMA
}

/// [`has_avx2_fma`] and AVX-512 (F and VL): what the mesh walks' third
/// copy is compiled for. It runs the AVX2 code with 32 vector registers
/// instead of 16, which keeps the ray's terms out of the stack.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub fn has_avx512() -> bool {
    cpu_level() >= CPU_AVX512
}

#[cfg(target_arch = "x86_64")]
const CPU_AVX2: u8 = 2;
#[cfg(target_arch = "x86_64")]
const CPU_AVX2_FMA: u8 = 3;
#[cfg(target_arch = "x86_64")]
const CPU_AVX512: u8 = 4;

/// What the CPU offers, detected once: 1 baseline, [`CPU_AVX2`],
/// [`CPU_AVX2_FMA`], [`CPU_AVX512`]; 0 until the first call. One relaxed load per query
/// (the standard library's own cache costs a few checks per feature, and
/// the shapes ask once per test).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn cpu_level() -> u8 {
    use std::sync::atomic::{AtomicU8, Ordering};
    static LEVEL: AtomicU8 = AtomicU8::new(0);
    let level = LEVEL.load(Ordering::Relaxed);
    if level != 0 {
        return level;
    }
    detect_cpu_level(&LEVEL)
}

/// The first call's detection for [`cpu_level`], out of line so that the
/// query inlined into every walk's caller is one load and one compare.
#[cfg(target_arch = "x86_64")]
#[cold]
#[inline(never)]
fn detect_cpu_level(cache: &std::sync::atomic::AtomicU8) -> u8 {
    use std::arch::is_x86_feature_detected as has;
    use std::sync::atomic::Ordering;
    let avx2 = has!("avx2") && has!("bmi1") && has!("popcnt");
    let avx512 = has!("avx512f") && has!("avx512vl");
    let level = match (avx2, has!("fma"), avx512) {
        (true, true, true) => CPU_AVX512,
        (true, true, false) => CPU_AVX2_FMA,
        (true, false, _) => CPU_AVX2,
        _ => 1,
    };
    cache.store(level, Ordering::Relaxed);
    level
}

/// Children of one traversal node.
const WIDTH: usize = 8;

/// An inner node as traversal sees it: the boxes of up to eight children,
/// lane by lane, so that one visit tests all eight with one SIMD slab test
/// (Embree's BVH8 layout; the binary build tree is collapsed into it, each
/// node absorbing the grandchildren of its largest inner child). 256
/// bytes, four cache lines. With AVX2 the eight lanes are one register;
/// the portable test takes them as two halves of four. The boxes are the
/// build's `f32` boxes, rounded outwards; unused lanes hold an empty box,
/// which no ray meets.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Node8 {
    /// Min x, max x, min y, max y, min z, max z; lane `k` is child `k`.
    planes: [[f32; WIDTH]; 6],
    /// Per child, one word: the index of its `Node8` (inner) or of its
    /// first primitive (leaf) in the low half; in the high half 0 for an
    /// inner node (or an unused lane), else its number of primitives. One
    /// load gives the walk both, and one store pushes both.
    refs: [u64; WIDTH],
}

impl Node8 {
    const EMPTY: Self = Self {
        planes: [
            [f32::INFINITY; WIDTH],
            [f32::NEG_INFINITY; WIDTH],
            [f32::INFINITY; WIDTH],
            [f32::NEG_INFINITY; WIDTH],
            [f32::INFINITY; WIDTH],
            [f32::NEG_INFINITY; WIDTH],
        ],
        refs: [0; WIDTH],
    };

    /// Child `k`: (index, primitive count), as [`Node8::refs`] packs them.
    #[inline(always)]
    fn child(&self, k: usize) -> (u32, u32) {
        unpack(self.refs[k])
    }

    /// Sets child `k` to (index, count).
    fn set_child(&mut self, k: usize, index: u32, count: u32) {
        self.refs[k] = pack(index, count);
    }
}

/// A child reference: index in the low half, count in the high half.
#[inline(always)]
fn pack(index: u32, count: u32) -> u64 {
    (count as u64) << 32 | index as u64
}

/// [`pack`]'s inverse.
#[inline(always)]
fn unpack(r: u64) -> (u32, u32) {
    (r as u32, (r >> 32) as u32)
}

/// The largest `f32` not above `x` (−∞ below the `f32` range).
///
/// Branch-free (the ray setup calls it for each origin component, and the
/// comparison goes either way at random): rounded to nearest, then moved
/// one step down where that rounded up. One step down is one less on the
/// bits of a positive value and one more on those of a negative one (from
/// −0, which a small negative `x` rounds to, that gives the smallest
/// negative subnormal; from +∞ it gives `f32::MAX`).
#[inline(always)]
fn f32_down(x: f64) -> f32 {
    let y = x as f32;
    let step = u32::from((y as f64) > x);
    let negative = y.to_bits() >> 31;
    f32::from_bits(y.to_bits().wrapping_sub(step).wrapping_add((negative * step) << 1))
}

/// The smallest `f32` not below `x` (+∞ above the `f32` range); the mirror
/// of [`f32_down`] (from +0, which a small positive `x` rounds to, one step
/// up is the smallest subnormal; from −∞ it is `−f32::MAX`).
#[inline(always)]
fn f32_up(x: f64) -> f32 {
    let y = x as f32;
    let step = u32::from((y as f64) < x);
    let negative = y.to_bits() >> 31;
    f32::from_bits(y.to_bits().wrapping_add(step).wrapping_sub((negative * step) << 1))
}

/// A BVH over primitives given by their bounding boxes.
#[derive(Clone, Debug, Default)]
pub struct Bvh {
    /// The root as built: the whole tree's bounds (and, when the tree is a
    /// single leaf, its primitives). The build's other nodes are freed.
    root: Option<Node>,
    /// How many nodes the build made.
    node_count: usize,
    /// The inner nodes in traversal layout, depth first; the root is 0.
    nodes: Vec<Node8>,
    /// Threads of the rayon pool the build ran in.
    build_threads: usize,
}

/// A box in `f32`, rounded outwards from its `f64` original, so that it
/// still holds everything the original held. The build and the traversal
/// nodes store boxes this way (half the bytes); the arithmetic is `f64`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Box32 {
    pub min: [f32; 3],
    pub max: [f32; 3],
}

impl Box32 {
    #[inline]
    pub fn outward(b: &Aabb) -> Self {
        Self {
            min: [0, 1, 2].map(|k| f32_down(b.min[k])),
            max: [0, 1, 2].map(|k| f32_up(b.max[k])),
        }
    }

    #[inline(always)]
    pub fn to_aabb(self) -> Aabb {
        Aabb {
            min: Vec3::new(self.min[0] as f64, self.min[1] as f64, self.min[2] as f64),
            max: Vec3::new(self.max[0] as f64, self.max[1] as f64, self.max[2] as f64),
        }
    }
}

impl Bvh {
    /// Builds a BVH over `bounds` (all finite). Returns the tree and the
    /// order in which the caller must store its primitives: position `i`
    /// of the reordered array holds primitive `order[i]`.
    ///
    /// Large subtrees are built in parallel in the current rayon pool: the
    /// one installed with `ThreadPool::install` around the call, else the
    /// global pool. The tree is the same for any number of threads.
    pub fn build(bounds: &[Aabb]) -> (Bvh, Vec<u32>) {
        Self::build_with(bounds.len(), |i| bounds[i])
    }

    /// Like [`Bvh::build`], over `count` primitives whose boxes
    /// `bounds_of(i)` gives, so that callers need not hold a box array.
    /// Only the traversal nodes are kept once the tree is packed.
    pub fn build_with(count: usize, bounds_of: impl Fn(usize) -> Aabb + Sync) -> (Bvh, Vec<u32>) {
        Self::build_blocked(count, 1, bounds_of)
    }

    /// Like [`Bvh::build_with`], for primitives tested `block` at a time
    /// (SIMD lanes): the SAH charges a leaf one test per started block, so
    /// that it prefers leaves that fill their blocks.
    pub fn build_blocked(count: usize, block: usize, bounds_of: impl Fn(usize) -> Aabb + Sync) -> (Bvh, Vec<u32>) {
        Self::build_costed(count, LeafCost { block, test: 1.0 }, bounds_of)
    }

    /// Like [`Bvh::build_with`], with the leaf cost model `cost`: for
    /// primitives much dearer to test than a box (a torus, an implicit
    /// surface), the SAH then keeps fewer of them per leaf.
    pub fn build_costed(count: usize, cost: LeafCost, bounds_of: impl Fn(usize) -> Aabb + Sync) -> (Bvh, Vec<u32>) {
        // In parallel (as the order below): at two threads, these serial
        // passes were a quarter of a million spheres' build.
        let mut items: Vec<BuildItem> = (0..count)
            .into_par_iter()
            .map(|i| BuildItem::new(&bounds_of(i), i as u32))
            .collect();
        let mut bvh = Bvh {
            root: None,
            node_count: 0,
            nodes: Vec::new(),
            build_threads: rayon::current_num_threads(),
        };
        if items.is_empty() {
            return (bvh, Vec::new());
        }
        (bvh.root, bvh.node_count, bvh.nodes) = super::sah_build::build(&mut items, cost, |tree, count| {
            (Some(*tree.node(0)), count, collapsed(tree))
        });
        let order: Vec<u32> = items.par_iter().map(BuildItem::index).collect();
        (bvh, order)
    }

    /// The blocks of `width` slots that a leaf `first .. first + count`
    /// occupies once [`Bvh::pad_leaves`] has laid it out (its first block
    /// starts with it; the last may end in padding).
    #[inline(always)]
    pub fn leaf_blocks(first: usize, count: usize, width: usize) -> std::ops::Range<usize> {
        first / width..(first + count).div_ceil(width)
    }

    /// Moves every leaf to start at a multiple of `width` in the primitive
    /// array, so that a caller can store a leaf's primitives in whole
    /// blocks of `width` (SIMD lanes). Returns the new array's layout:
    /// entry `j` is the (build-order) position whose primitive goes to `j`,
    /// or `u32::MAX` for a padding slot. Leaves keep their counts.
    pub fn pad_leaves(&mut self, width: usize) -> Vec<u32> {
        let Some(root) = &self.root else {
            return Vec::new();
        };
        let pad = |count: usize| count.div_ceil(width) * width;
        // Leaves partition 0..n in the order of their first primitive.
        let mut leaves: Vec<(u32, u32, u32)> = Vec::new();
        if root.count > 0 {
            leaves.push((root.first, root.count, u32::MAX));
        }
        for (n, node) in self.nodes.iter().enumerate() {
            for k in 0..WIDTH {
                let (child, count) = node.child(k);
                if count > 0 {
                    leaves.push((child, count, (n * WIDTH + k) as u32));
                }
            }
        }
        leaves.sort_unstable_by_key(|l| l.0);
        let total = leaves.iter().map(|l| pad(l.1 as usize)).sum();
        let mut layout = Vec::with_capacity(total);
        for (first, count, lane) in leaves {
            let new_first = layout.len() as u32;
            layout.extend(first..first + count);
            layout.resize(layout.len() + pad(count as usize) - count as usize, u32::MAX);
            if lane != u32::MAX {
                self.nodes[lane as usize / WIDTH].set_child(lane as usize % WIDTH, new_first, count);
            }
        }
        layout
    }

    /// After [`Bvh::pad_leaves`]`(width)`: names every leaf by its blocks
    /// instead of its primitives, `(first block, number of blocks)` (what
    /// [`Bvh::leaf_blocks`] gives), so that a walk's leaf test takes its
    /// block range as it comes, with no division or rounding per leaf.
    pub fn name_leaves_by_block(&mut self, width: usize) {
        let by_block = |first: u32, count: u32| {
            let blocks = Self::leaf_blocks(first as usize, count as usize, width);
            (blocks.start as u32, blocks.len() as u32)
        };
        if let Some(root) = &mut self.root {
            if root.count > 0 {
                (root.first, root.count) = by_block(root.first, root.count);
            }
        }
        for node in &mut self.nodes {
            for k in 0..WIDTH {
                let (child, count) = node.child(k);
                if count > 0 {
                    let (first, blocks) = by_block(child, count);
                    node.set_child(k, first, blocks);
                }
            }
        }
    }

    /// Number of threads in the rayon pool the build ran in (0 for a
    /// default, unbuilt tree).
    pub fn build_threads(&self) -> usize {
        self.build_threads
    }

    /// Bytes held by the tree (both node arrays).
    pub fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Self>() + std::mem::size_of_val(&self.nodes[..])
    }

    /// Number of nodes.
    pub fn node_count(&self) -> usize {
        self.node_count
    }

    /// Bounds of everything in the tree.
    pub fn bounds(&self) -> Aabb {
        self.root.map_or(Aabb::EMPTY, |n| n.bounds.to_aabb())
    }

    /// Walks the tree for `ray`. `test(i, ray)` must test primitive `i` of
    /// the reordered array and, on a hit, shorten `ray.t_max` to it and
    /// return true. With `any_hit` the walk stops at the first hit.
    /// Returns whether anything was hit.
    #[inline]
    pub fn traverse<F: FnMut(usize, &mut Ray) -> bool>(&self, ray: &mut Ray, any_hit: bool, mut test: F) -> bool {
        self.traverse_leaves(ray, any_hit, |first, count, ray| {
            let mut hit = false;
            for i in first..first + count {
                if test(i, ray) {
                    hit = true;
                    if any_hit {
                        break;
                    }
                }
            }
            hit
        })
    }

    /// Like [`Bvh::traverse`], handing over whole leaves: `test(first,
    /// count, ray)` must test primitives `first .. first + count` (at most
    /// `MAX_LEAF`), shorten `ray.t_max` to the closest hit among them and
    /// return whether there was one, so that a leaf's primitives can be
    /// tested together (SIMD).
    #[inline(always)]
    pub fn traverse_leaves<F: FnMut(usize, usize, &mut Ray) -> bool>(
        &self,
        ray: &mut Ray,
        any_hit: bool,
        test: F,
    ) -> bool {
        #[cfg(target_arch = "x86_64")]
        if has_avx2_fma() {
            // SAFETY: the CPU has the features the copy is compiled for.
            return unsafe { self.walk_avx2_outlined(ray, any_hit, test) };
        }
        self.walk(ray, any_hit, test)
    }

    /// The walk compiled for AVX2, with `test` inlined into it (a function
    /// with fewer target features may be inlined into one with more).
    ///
    /// # Safety
    /// The CPU must have AVX2, FMA, BMI1 and POPCNT.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,popcnt")]
    unsafe fn walk_avx2_outlined<T: LeafTest>(&self, ray: &mut Ray, any_hit: bool, test: T) -> bool {
        // SAFETY: this function is compiled for (and called only on CPUs
        // with) what `RayLanes8` needs.
        unsafe { self.walk_with::<T, RayLanes8>(ray, any_hit, test) }
    }

    /// [`Bvh::traverse_leaves`] with any [`LeafTest`]. Always inlined, so
    /// that the leaf test is inlined into the walk.
    #[inline(always)]
    pub fn walk<T: LeafTest>(&self, ray: &mut Ray, any_hit: bool, test: T) -> bool {
        // SAFETY: the portable node test needs nothing of the CPU.
        unsafe { self.walk_with::<T, RayLanes>(ray, any_hit, test) }
    }

    /// [`Bvh::walk`] testing a node's eight boxes in one AVX2 register.
    /// Meant to be inlined into a caller compiled with
    /// `#[target_feature(enable = "avx2,fma")]` (see `shapes::mesh`), so
    /// that the walk and the leaf test are compiled for AVX2 too.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA ([`has_avx2_fma`]).
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub unsafe fn walk_avx2<T: LeafTest>(&self, ray: &mut Ray, any_hit: bool, test: T) -> bool {
        // SAFETY: the caller guarantees AVX2 and FMA.
        unsafe { self.walk_with::<T, RayLanes8>(ray, any_hit, test) }
    }

    /// The walk; `L` is the node test (both conservative; they may differ
    /// in an entry distance's last bit).
    ///
    /// # Safety
    /// The CPU must have what `L` needs.
    #[inline(always)]
    unsafe fn walk_with<T: LeafTest, L: NodeTest>(&self, ray: &mut Ray, any_hit: bool, mut test: T) -> bool {
        let Some(root) = &self.root else {
            return false;
        };
        // The child to visit next: (index, count); count 0 means a Node8.
        // An inner root's box needs no test (its node tests its children's);
        // a tree that is one leaf has its box as its only cull.
        let (mut index, mut count) = (0u32, root.count);
        if count > 0 {
            if RayBoxTest::new(ray).entry(&root.bounds.to_aabb(), ray.t_max).is_none() {
                return false;
            }
            index = root.first;
        }
        let mut hit = false;
        // SAFETY: the caller guarantees what `L` needs.
        let lanes = unsafe { L::prepare(ray) };
        // A popped child is skipped when its entry distance is not below
        // `cut`, the closest hit's distance rounded up to `f32` (comparing
        // in `f32` visits at most a child that the `f64` test would skip).
        // A ray without an end (a camera ray) needs no rounding.
        let (mut t_max, mut cut) = if ray.t_max == f64::INFINITY {
            (f32::INFINITY, f32::INFINITY)
        } else {
            (lanes_t_max(ray.t_max), f32_up(ray.t_max))
        };
        // Pending children (packed child reference, entry distance): a popped
        // child is skipped when the closest hit found meanwhile lies before it.
        // (The leaf test is called from one place only, which lets the
        // compiler inline it.)
        let mut stack = Stack::new();
        loop {
            if count == 0 {
                // SAFETY: the build stores only indices of existing nodes.
                let node = unsafe { self.nodes.get_unchecked(index as usize) };
                // The children's line (the node's fourth) is read only once
                // the boxes are tested: ask for it with the boxes' lines, so
                // that a node missing the cache costs one miss, not two.
                prefetch(node.refs.as_ptr().cast());
                // SAFETY: as for `prepare`.
                let (mask, near) = unsafe { lanes.entries(node, t_max) };
                // SAFETY (all child reads): `k` is a set bit of the eight-bit mask.
                let packed = |k: usize| unsafe { *node.refs.get_unchecked(k) };
                let child = |k: usize| unpack(packed(k));
                let near_of = |k: usize| unsafe { *near.get_unchecked(k) };
                match mask.count_ones() {
                    0 => {}
                    1 => {
                        (index, count) = child(mask.trailing_zeros() as usize);
                        continue;
                    }
                    2 => {
                        // Go on with the nearer child, push the farther.
                        let a = mask.trailing_zeros() as usize;
                        let b = (mask & (mask - 1)).trailing_zeros() as usize;
                        let (near_k, far_k) = if near_of(b) < near_of(a) { (b, a) } else { (a, b) };
                        stack.push((packed(far_k), near_of(far_k)));
                        (index, count) = child(near_k);
                        continue;
                    }
                    _ => {
                        // Push every child met, nearest last, and go on with it.
                        let base = stack.len;
                        let mut m = mask;
                        while m != 0 {
                            let k = m.trailing_zeros() as usize;
                            m &= m - 1;
                            stack.push((packed(k), near_of(k)));
                        }
                        if !any_hit {
                            stack.sort_top_far_to_near(base);
                        }
                        let (r, _) = stack.pop().expect("just pushed");
                        (index, count) = unpack(r);
                        continue;
                    }
                }
            } else if test.test(index as usize, count as usize, ray) {
                if any_hit {
                    return true;
                }
                hit = true;
                t_max = lanes_t_max(ray.t_max);
                cut = f32_up(ray.t_max);
            }
            loop {
                let Some((r, entry)) = stack.pop() else {
                    return hit;
                };
                if entry < cut {
                    (index, count) = unpack(r);
                    break;
                }
            }
        }
    }
}

/// Asks for the cache line at `p` (a hint; no effect on results).
#[inline(always)]
fn prefetch(p: *const i8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch never faults, whatever the address.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// What a walk does at a leaf (see [`Bvh::traverse_leaves`]); any
/// `FnMut(first, count, ray) -> bool` is one. A type of its own can mark
/// its method `#[inline(always)]`, which a closure cannot.
pub trait LeafTest {
    /// Tests primitives `first .. first + count` against `ray`.
    fn test(&mut self, first: usize, count: usize, ray: &mut Ray) -> bool;
}

impl<F: FnMut(usize, usize, &mut Ray) -> bool> LeafTest for F {
    #[inline(always)]
    fn test(&mut self, first: usize, count: usize, ray: &mut Ray) -> bool {
        self(first, count, ray)
    }
}

/// The traversal nodes of the built binary tree `nodes`, depth first: each
/// 4-wide node takes its binary node's two children and, while it has room,
/// replaces its inner child of largest surface area by that child's two.
fn collapsed(tree: &BuildTree) -> Vec<Node8> {
    fn area(b: &Box32) -> f32 {
        let e = [0, 1, 2].map(|k| b.max[k] - b.min[k]);
        e[0] * e[1] + e[1] * e[2] + e[2] * e[0]
    }
    /// The up to eight binary nodes that become node `n`'s children.
    fn children(tree: &BuildTree, n: usize) -> ([usize; WIDTH], usize) {
        let [l, r] = tree.children(n);
        let mut kids = [0; WIDTH];
        [kids[0], kids[1]] = [l, r];
        let mut len = 2;
        while len < WIDTH {
            let widest = (0..len)
                .filter(|&k| tree.node(kids[k]).count == 0)
                .max_by(|&a, &b| area(&tree.node(kids[a]).bounds).total_cmp(&area(&tree.node(kids[b]).bounds)));
            let Some(k) = widest else { break };
            [kids[k], kids[len]] = tree.children(kids[k]);
            len += 1;
        }
        (kids, len)
    }
    /// How many 8-wide nodes the subtree of inner node `n` becomes.
    fn count(tree: &BuildTree, n: usize) -> usize {
        let (kids, len) = children(tree, n);
        1 + kids[..len]
            .iter()
            .filter(|&&c| tree.node(c).count == 0)
            .map(|&c| count(tree, c))
            .sum::<usize>()
    }
    fn visit(tree: &BuildTree, out: &mut Vec<Node8>, n: usize) -> u32 {
        let (kids, len) = children(tree, n);
        let index = out.len();
        let mut node = Node8::EMPTY;
        for (k, &c) in kids[..len].iter().enumerate() {
            let b = tree.node(c).bounds;
            for axis in 0..3 {
                node.planes[2 * axis][k] = b.min[axis];
                node.planes[2 * axis + 1][k] = b.max[axis];
            }
        }
        out.push(node);
        for (k, &c) in kids[..len].iter().enumerate() {
            let node = tree.node(c);
            let (child, count) = if node.count > 0 {
                (node.first, node.count)
            } else {
                (visit(tree, out, c), 0)
            };
            out[index].set_child(k, child, count);
        }
        index as u32
    }
    if tree.node(0).count > 0 {
        return Vec::new();
    }
    // Counted first, so that the array is allocated once, exactly: growing
    // it would briefly hold twice its size next to the binary tree.
    let mut out = super::huge_pages::vec_with_capacity(count(tree, 0));
    visit(tree, &mut out, 0);
    out
}

/// Deepest traversal stack: every level of the (at most `MAX_DEPTH` deep)
/// tree leaves at most seven children pending.
const STACK_SIZE: usize = (WIDTH - 1) * MAX_DEPTH + WIDTH;

/// The traversal stack: pending (packed child reference, entry distance).
///
/// It lives on the machine stack and is deliberately left uninitialised: a
/// zeroed 1 KiB array cost a `memset` per ray, about 8 % of a render.
struct Stack {
    items: [MaybeUninit<(u64, f32)>; STACK_SIZE],
    len: usize,
}

impl Stack {
    #[inline(always)]
    fn new() -> Self {
        Self {
            items: [const { MaybeUninit::uninit() }; STACK_SIZE],
            len: 0,
        }
    }

    /// Pushes an item. The stack cannot overflow: a walk pushes at most
    /// seven children per level of a tree at most `MAX_DEPTH` deep (see
    /// [`STACK_SIZE`]), so the index is not checked in release builds (the
    /// check kept `len` in memory, a load and a store per push and pop).
    #[inline(always)]
    fn push(&mut self, item: (u64, f32)) {
        debug_assert!(self.len < STACK_SIZE);
        // SAFETY: `len < STACK_SIZE` by the depth bound above.
        unsafe { *self.items.get_unchecked_mut(self.len) = MaybeUninit::new(item) };
        self.len += 1;
    }

    #[inline(always)]
    fn pop(&mut self) -> Option<(u64, f32)> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        // SAFETY: every slot below `len` was written by `push`, and `len`
        // only decreases past slots that were written.
        Some(unsafe { self.items.get_unchecked(self.len).assume_init() })
    }

    /// Sorts the items from `base` up (at most eight) by entry distance,
    /// farthest first, so that the nearest is popped first.
    #[inline(always)]
    fn sort_top_far_to_near(&mut self, base: usize) {
        for i in base + 1..self.len {
            // SAFETY: slots below `len` were written by `push`.
            // SAFETY (all three accesses): `base <= j <= i < len <= STACK_SIZE`.
            let item = unsafe { self.items.get_unchecked(i).assume_init() };
            let mut j = i;
            while j > base && unsafe { self.items.get_unchecked(j - 1).assume_init() }.1 < item.1 {
                unsafe { *self.items.get_unchecked_mut(j) = *self.items.get_unchecked(j - 1) };
                j -= 1;
            }
            unsafe { *self.items.get_unchecked_mut(j) = MaybeUninit::new(item) };
        }
    }
}

/// `1 + 2γ₃` in `f32` (pbrt-v4): widening a box's exit distance by it
/// covers the rounding of the three `f32` operations behind each slab
/// distance (the reciprocal, the difference, the product) at both ends.
const WIDEN_F32: f32 = 1.0 + 2.0 * (3.0 * f32::EPSILON / 2.0) / (1.0 - 3.0 * f32::EPSILON / 2.0);

/// `1 / WIDEN_F32` in `f64`, rounded to nearest.
const INV_WIDEN: f64 = 1.0 / WIDEN_F32 as f64;

/// Bytes of one plane row of a [`Node8`] (eight `f32` lanes).
const ROW: usize = WIDTH * std::mem::size_of::<f32>();

/// The first lane of the plane row at byte offset `off` of `n` (a
/// multiple of [`ROW`] below `6 · ROW`).
#[inline(always)]
fn plane_row(n: &Node8, off: usize) -> *const f32 {
    debug_assert!(off.is_multiple_of(ROW) && off < 6 * ROW);
    // SAFETY (for the caller's reads): `planes` is the node's first field
    // and `off` names one of its rows.
    unsafe { n.planes.as_ptr().cast::<u8>().add(off).cast::<f32>() }
}

/// A ray prepared for 8-wide `f32` slab tests in the fused form
/// `plane · inv − origin · inv` (one FMA per slab distance, Embree's
/// form). Per axis: which of a node's planes is the near one (by the
/// ray's sign, Williams et al.), the reciprocal direction rounded to
/// `f32`, and the product `origin · inv` bracketed in `f32`
/// ([`f32_bracket`]): the upper end for the near distances and the lower
/// for the far ones, so that converting the `f64` ray never culls a box
/// it meets.
///
/// Why that is conservative: with `inv` the `f32` reciprocal,
/// `plane · inv − o · inv` is exactly `(plane − o) · inv`, the slab
/// distance with a relative error of one rounding; subtracting a product
/// rounded up gives at most that, and the FMA rounds once more. Both are
/// relative errors, which [`WIDEN_F32`] covers as for the unfused form.
/// The product's own rounding is an absolute error of an `f32` ulp of
/// `o · inv`, taken up by the bracket (it only makes the near distance
/// smaller and the far one larger).
///
/// An axis the ray runs parallel to (a zero direction component) gets a
/// huge stand-in reciprocal and guarded offsets ([`PARALLEL_INV`]), which
/// keep the exact test's culling there; one whose reciprocal is zero or
/// subnormal (a component beyond 10³⁷) gets `inv = 0` and offsets ±∞:
/// near −∞, far +∞, so that axis culls nothing.
///
/// Kept as scalars: the portable test's form. The AVX2 walk uses
/// `RayLanes8`, the same terms broadcast once per ray.
struct RayLanes {
    /// Byte offsets, within a node, of each axis's near and far plane row
    /// (an offset rather than an index: the node test adds it to the
    /// node's address, with no shift per visit).
    near_plane: [usize; 3],
    far_plane: [usize; 3],
    inv: [f32; 3],
    /// `origin · inv`, rounded up (for near distances) and down (far).
    near_offset: [f32; 3],
    far_offset: [f32; 3],
    t_min: f32,
}

/// The node tests' `t_max` for `t`, pre-divided by [`WIDEN_F32`] (see
/// [`RayLanes::entries`]): `t` times `1 / WIDEN_F32` (a constant), in
/// `f64`, then rounded up to `f32` — no division per ray or per hit, and
/// never below `t / WIDEN_F32` by more than two parts in 2⁵³ (the `f32`
/// division it replaces could be a part in 2²⁴ below).
#[inline(always)]
fn lanes_t_max(t: f64) -> f32 {
    f32_up(t * INV_WIDEN)
}

/// A ray prepared for a walk's node tests: [`RayLanes`] (portable) or, on
/// x86-64, `RayLanes8` (AVX2 and FMA).
trait NodeTest: Sized {
    /// # Safety
    /// The CPU must have what the implementation is compiled for.
    unsafe fn prepare(ray: &Ray) -> Self;

    /// The mask of the children of `n` met before `t_max` (from
    /// [`lanes_t_max`]) and their entry distances.
    ///
    /// # Safety
    /// As for [`Self::prepare`].
    unsafe fn entries(&self, n: &Node8, t_max: f32) -> (u32, [f32; WIDTH]);
}

impl NodeTest for RayLanes {
    #[inline(always)]
    unsafe fn prepare(ray: &Ray) -> Self {
        Self::new(ray)
    }

    #[inline(always)]
    unsafe fn entries(&self, n: &Node8, t_max: f32) -> (u32, [f32; WIDTH]) {
        RayLanes::entries(self, n, t_max)
    }
}

/// The reciprocal that stands in for `1 / 0` on an axis the ray runs
/// parallel to (or nearly: `1 / d` beyond the `f32` range): 2¹⁰⁰, with
/// the zero's sign, and [`PARALLEL_GUARD`] added to and taken from the
/// offsets. The "distances" of that axis are then
/// `(plane − origin) · 2¹⁰⁰ ∓ 2⁶⁰`: below −2⁶⁰ at the near plane and above
/// 2⁶⁰ at the far one when the origin lies in the slab (its face planes
/// included), so the axis keeps every box the ray runs through, and, for
/// an origin more than 2⁻⁴⁰ outside the slab, beyond 2⁶⁰ on the wrong
/// side, so it culls the boxes the ray runs past, as the exact test does
/// (for any `t` below 2⁶⁰ ≈ 10¹⁸).
const PARALLEL_INV: f32 = f32::from_bits((127 + 100) << 23); // 2^100

/// See [`PARALLEL_INV`].
const PARALLEL_GUARD: f32 = f32::from_bits((127 + 60) << 23); // 2^60

/// Relative margin of [`f32_bracket`]: 2⁻²².
const BRACKET_MARGIN: f32 = f32::from_bits((127 - 22) << 23);

/// `x` rounded to `f32` and moved out by a margin on either side:
/// `(below, above)` with `below ≤ X ≤ above` for every real `X` within
/// `2⁻⁵¹·|x|` of `x` (the rounding of the `f64` product the ray set-up
/// rounds), in a few `f32` operations and no branch (cheaper than the
/// directed roundings [`f32_down`] and [`f32_up`], which the set-up of
/// every ray used to pay twice per axis).
///
/// Why: `y = fl₃₂(x)`, clamped to `±f32::MAX`, is within 2⁻²⁴·|y| of `x`
/// (2⁻¹⁵⁰ below the normal range); the margin `m = |y|·2⁻²² + 2⁻¹²⁶` is
/// at least 4 of those 2⁻²⁴ steps; `y ± m` rounded to nearest loses at
/// most one, so `above ≥ y + 2⁻²³·|y| ≥ X` (near 0, `above ≥ y + 2⁻¹²⁶`
/// less half an ulp there, far past 2⁻¹⁵⁰). The floor is the smallest
/// normal, not the smallest subnormal: subnormal arithmetic in the set-up
/// made every ray 11 % slower. Beyond the `f32` range the clamp keeps the sides right:
/// `x > f32::MAX` gives `above = ∞`, `x < −f32::MAX` gives `below = −∞`.
/// A NaN gives the bracket of `f32::MAX` (as `minps` and `maxps` do).
#[inline(always)]
fn f32_bracket(x: f64) -> (f32, f32) {
    let y = x as f32;
    // `minps`/`maxps` semantics (the AVX2 set-up's), NaN included.
    let y = if y < f32::MAX { y } else { f32::MAX };
    let y = if y > -f32::MAX { y } else { -f32::MAX };
    let margin = y.abs() * BRACKET_MARGIN + f32::MIN_POSITIVE;
    (y - margin, y + margin)
}

impl RayLanes {
    #[inline(always)]
    fn new(ray: &Ray) -> Self {
        let mut s = Self {
            near_plane: [0, 2 * ROW, 4 * ROW],
            far_plane: [ROW, 3 * ROW, 5 * ROW],
            inv: [0.0; 3],
            near_offset: [f32::INFINITY; 3],
            far_offset: [f32::NEG_INFINITY; 3],
            t_min: f32_bracket(ray.t_min).0,
        };
        for axis in 0..3 {
            // One rounding: the reciprocal in f64, then to f32.
            let inv = (1.0 / ray.dir[axis]) as f32;
            let (inv, guard) = if inv.is_normal() {
                (inv, 0.0)
            } else if inv.is_infinite() {
                (PARALLEL_INV.copysign(inv), PARALLEL_GUARD)
            } else {
                // A direction component beyond 10³⁷: this axis culls nothing.
                continue;
            };
            let o = ray.origin[axis];
            let negative = usize::from(inv.is_sign_negative()) << axis;
            s.near_plane[axis] = plane_offset(negative, axis, true);
            s.far_plane[axis] = plane_offset(negative, axis, false);
            s.inv[axis] = inv;
            // `o · inv` is exact in f64 but for one rounding; the guard
            // goes on after the bracket (a sum with a positive term rounds
            // to no less than the bracket's side, so the sides stay right).
            let (below, above) = f32_bracket(o * inv as f64);
            s.near_offset[axis] = above + guard;
            s.far_offset[axis] = below - guard;
        }
        s
    }

    /// [`Self::new`] through [`avx2_setup`]: the same bits.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(all(test, target_arch = "x86_64"))]
    #[target_feature(enable = "avx2")]
    unsafe fn new_avx2(ray: &Ray) -> Self {
        use std::arch::x86_64::*;
        let (inv, near, far, negative) = avx2_setup(ray);
        let mut out = [[0.0f32; 4]; 3];
        // SAFETY: each row is four writable f32s; unaligned stores.
        unsafe {
            _mm_storeu_ps(out[0].as_mut_ptr(), inv);
            _mm_storeu_ps(out[1].as_mut_ptr(), near);
            _mm_storeu_ps(out[2].as_mut_ptr(), far);
        }
        let t_min = out[2][3];
        let [inv, near, far] = out.map(|row| [row[0], row[1], row[2]]);
        Self {
            near_plane: [0, 1, 2].map(|axis| plane_offset(negative, axis, true)),
            far_plane: [0, 1, 2].map(|axis| plane_offset(negative, axis, false)),
            inv,
            near_offset: near,
            far_offset: far,
            t_min,
        }
    }

    /// [`lanes_t_max`].
    #[cfg(test)]
    fn t_max(&self, t: f64) -> f32 {
        lanes_t_max(t)
    }

    /// For the eight children of `n`: the mask of those the ray meets
    /// before `t_max` (from [`lanes_t_max`]), and their entry distances
    /// (lower bounds within a few `f32` ulps of the distance and of
    /// `origin · inv`; they only order the children and skip a popped one
    /// that lies beyond the closest hit, which can drop nothing but hits
    /// tied with it to a few ulps). A NaN slab distance (`∞ · 0` on an
    /// empty lane of an axis that culls nothing) leaves the interval
    /// unchanged on that axis: conservative.
    ///
    /// The portable test: each distance `plane · inv − offset` in `f64`
    /// (the product is exact there), then rounded to `f32` — one more
    /// rounding than the FMA's, which [`WIDEN_F32`] also covers, so its
    /// bits may differ from the AVX2 test's (`RayLanes8`) in the last place.
    #[inline(always)]
    fn entries(&self, n: &Node8, t_max: f32) -> (u32, [f32; WIDTH]) {
        let mut near = [self.t_min; WIDTH];
        let mut far = [t_max; WIDTH];
        // The accumulator is the second operand of `max`/`min`: a NaN loses.
        let raise = |acc: f32, t: f32| if t > acc { t } else { acc };
        let lower = |acc: f32, t: f32| if t < acc { t } else { acc };
        for axis in (0..3).rev() {
            // SAFETY: the plane offsets are those of the six rows by
            // construction, each row eight lanes.
            let row = |off: usize| unsafe { &*plane_row(n, off).cast::<[f32; WIDTH]>() };
            let (near_row, far_row) = (row(self.near_plane[axis]), row(self.far_plane[axis]));
            let inv = self.inv[axis] as f64;
            let (near_c, far_c) = (self.near_offset[axis] as f64, self.far_offset[axis] as f64);
            for k in 0..WIDTH {
                near[k] = raise(near[k], (near_row[k] as f64 * inv - near_c) as f32);
                far[k] = lower(far[k], (far_row[k] as f64 * inv - far_c) as f32);
            }
        }
        let mut mask = 0;
        for k in 0..WIDTH {
            mask |= u32::from(near[k] <= far[k] * WIDEN_F32) << k;
        }
        (mask, near)
    }
}

/// The byte offset of axis `axis`'s near (or far) plane row, for the sign
/// bits `negative` of the reciprocal direction.
#[inline(always)]
fn plane_offset(negative: usize, axis: usize, near: bool) -> usize {
    let flip = negative >> axis & 1;
    (2 * axis + if near { flip } else { 1 - flip }) * ROW
}

/// [`RayLanes::new`]'s arithmetic with the three axes in one pass of
/// SSE/AVX2 lanes (the compiler makes a poor job of vectorizing it): the
/// same roundings, so the same bits. Returns the reciprocals, the near
/// and far offsets (lane 3 of the far ones is the lower end of `t_min`'s
/// bracket, the same steps) and the reciprocals' sign bits.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn avx2_setup(
    ray: &Ray,
) -> (
    std::arch::x86_64::__m128,
    std::arch::x86_64::__m128,
    std::arch::x86_64::__m128,
    usize,
) {
    use std::arch::x86_64::*;
    // Field by field (`Ray::read_fields`): a camera ray has just been
    // written, and the compiler merged the reads into one 32-byte load,
    // which missed store-to-load forwarding (primary rays 11 % slower).
    let fields = ray.read_fields();
    let (o, d) = (fields.origin, fields.dir);
    let inv = _mm256_cvtpd_ps(_mm256_div_pd(_mm256_set1_pd(1.0), _mm256_set_pd(1.0, d.z, d.y, d.x)));
    // The three kinds of lane, as in `RayLanes::new`: a normal reciprocal;
    // an infinite one (a parallel axis), replaced by ±PARALLEL_INV with
    // its guard; anything else, an axis that culls nothing.
    let sign = _mm_set1_ps(-0.0);
    let magnitude = _mm_andnot_ps(sign, inv);
    let normal = _mm_and_ps(
        _mm_cmpge_ps(magnitude, _mm_set1_ps(f32::MIN_POSITIVE)),
        _mm_cmplt_ps(magnitude, _mm_set1_ps(f32::INFINITY)),
    );
    let parallel = _mm_cmpeq_ps(magnitude, _mm_set1_ps(f32::INFINITY));
    let inv = _mm_or_ps(
        _mm_and_ps(inv, normal),
        _mm_and_ps(parallel, _mm_or_ps(_mm_and_ps(inv, sign), _mm_set1_ps(PARALLEL_INV))),
    );
    let guard = _mm_and_ps(parallel, _mm_set1_ps(PARALLEL_GUARD));
    let normal = _mm_or_ps(normal, parallel);
    // `f32_bracket` of `o · inv` in four lanes; lane 3 carries t_min (its
    // reciprocal is 1, so the product is t_min itself).
    let c = _mm256_mul_pd(_mm256_set_pd(fields.t_min, o.z, o.y, o.x), _mm256_cvtps_pd(inv));
    let y = _mm_max_ps(
        _mm_min_ps(_mm256_cvtpd_ps(c), _mm_set1_ps(f32::MAX)),
        _mm_set1_ps(-f32::MAX),
    );
    let margin = _mm_add_ps(
        _mm_mul_ps(_mm_andnot_ps(sign, y), _mm_set1_ps(BRACKET_MARGIN)),
        _mm_set1_ps(f32::MIN_POSITIVE),
    );
    let near = _mm_add_ps(_mm_add_ps(y, margin), guard);
    let far = _mm_sub_ps(_mm_sub_ps(y, margin), guard);
    let near = _mm_blendv_ps(_mm_set1_ps(f32::INFINITY), near, normal);
    // Lane 3 (t_min) has a normal reciprocal (1), so it keeps its bracket.
    let far = _mm_blendv_ps(_mm_set1_ps(f32::NEG_INFINITY), far, normal);
    (inv, near, far, _mm_movemask_ps(inv) as usize & 0b111)
}

/// [`RayLanes`] for the AVX2 node test: each per-ray term broadcast to
/// eight lanes once per ray, straight from the setup's registers.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct RayLanes8 {
    near_plane: [usize; 3],
    far_plane: [usize; 3],
    inv: [std::arch::x86_64::__m256; 3],
    near_offset: [std::arch::x86_64::__m256; 3],
    far_offset: [std::arch::x86_64::__m256; 3],
    t_min: std::arch::x86_64::__m256,
}

#[cfg(target_arch = "x86_64")]
impl NodeTest for RayLanes8 {
    #[inline(always)]
    unsafe fn prepare(ray: &Ray) -> Self {
        // SAFETY: the caller guarantees AVX2 and FMA.
        unsafe { Self::new(ray) }
    }

    #[inline(always)]
    unsafe fn entries(&self, n: &Node8, t_max: f32) -> (u32, [f32; WIDTH]) {
        // SAFETY: as for `prepare`.
        unsafe { self.entries_avx2(n, t_max) }
    }
}

#[cfg(target_arch = "x86_64")]
impl RayLanes8 {
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn new(ray: &Ray) -> Self {
        use std::arch::x86_64::*;
        // SAFETY: the caller guarantees AVX2.
        let (inv, near, far, negative) = unsafe { avx2_setup(ray) };
        let lane = |x: __m128, k: i32| _mm256_permutevar8x32_ps(_mm256_castps128_ps256(x), _mm256_set1_epi32(k));
        Self {
            near_plane: [0, 1, 2].map(|axis| plane_offset(negative, axis, true)),
            far_plane: [0, 1, 2].map(|axis| plane_offset(negative, axis, false)),
            inv: [lane(inv, 0), lane(inv, 1), lane(inv, 2)],
            near_offset: [lane(near, 0), lane(near, 1), lane(near, 2)],
            far_offset: [lane(far, 0), lane(far, 1), lane(far, 2)],
            t_min: lane(far, 3),
        }
    }

    /// [`RayLanes::entries`] in one AVX2 pass over the eight lanes, each
    /// distance one FMA.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn entries_avx2(&self, n: &Node8, t_max: f32) -> (u32, [f32; WIDTH]) {
        use std::arch::x86_64::*;
        // SAFETY: the plane offsets are those of the six rows by
        // construction; the node is 64-byte aligned, so each row (32
        // bytes) is too.
        let plane = |off: usize| unsafe { _mm256_load_ps(plane_row(n, off)) };
        let near_t =
            |axis: usize| _mm256_fmsub_ps(plane(self.near_plane[axis]), self.inv[axis], self.near_offset[axis]);
        let far_t = |axis: usize| _mm256_fmsub_ps(plane(self.far_plane[axis]), self.inv[axis], self.far_offset[axis]);
        // `_mm256_max_ps(a, b)` returns `b` when either is NaN, like SSE:
        // the accumulator is the second operand.
        let near = _mm256_max_ps(
            near_t(0),
            _mm256_max_ps(near_t(1), _mm256_max_ps(near_t(2), self.t_min)),
        );
        let far = _mm256_mul_ps(
            _mm256_min_ps(
                far_t(0),
                _mm256_min_ps(far_t(1), _mm256_min_ps(far_t(2), _mm256_set1_ps(t_max))),
            ),
            _mm256_set1_ps(WIDEN_F32),
        );
        let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(near, far)) as u32;
        let mut out = [0.0; WIDTH];
        // SAFETY: `out` is eight writable f32s; unaligned store.
        unsafe { _mm256_storeu_ps(out.as_mut_ptr(), near) };
        (mask, out)
    }
}

/// A ray prepared for many slab tests: its reciprocal direction (computed
/// once) and, per axis, whether the ray runs towards −∞ so that the near
/// and far slab planes are chosen by the ray's sign, not by comparing the
/// two distances (Williams et al. 2005).
///
/// A ray lying exactly in a slab's plane computes `0 · ∞ = NaN` for that
/// plane; every comparison below is written so that a NaN loses, which
/// leaves the ray's interval unchanged on that axis — the box counts as hit,
/// which is conservative.
pub(crate) struct RayBoxTest {
    origin: Vec3,
    inv_dir: Vec3,
    neg: [bool; 3],
    t_min: f64,
}

/// Keeps `acc` unless `t` is larger (a NaN `t` never wins).
#[inline(always)]
fn raise(acc: f64, t: f64) -> f64 {
    if t > acc {
        t
    } else {
        acc
    }
}

/// Keeps `acc` unless `t` is smaller (a NaN `t` never wins).
#[inline(always)]
fn lower(acc: f64, t: f64) -> f64 {
    if t < acc {
        t
    } else {
        acc
    }
}

impl RayBoxTest {
    #[inline]
    pub(crate) fn new(ray: &Ray) -> Self {
        let inv_dir = ray.dir.recip();
        Self {
            origin: ray.origin,
            inv_dir,
            neg: [inv_dir.x < 0.0, inv_dir.y < 0.0, inv_dir.z < 0.0],
            t_min: ray.t_min,
        }
    }

    /// Entry distance into `b` when the ray meets it before `t_max`. Exit
    /// distances are widened by 2γ₃ (pbrt) so that rounding never culls a
    /// box the ray grazes.
    #[inline(always)]
    pub(crate) fn entry(&self, b: &Aabb, t_max: f64) -> Option<f64> {
        const WIDEN: f64 = 1.0 + 4.0 * f64::EPSILON;
        let (o, inv, neg) = (self.origin, self.inv_dir, self.neg);
        let (x0, x1) = ((b.min.x - o.x) * inv.x, (b.max.x - o.x) * inv.x);
        let (y0, y1) = ((b.min.y - o.y) * inv.y, (b.max.y - o.y) * inv.y);
        let (z0, z1) = ((b.min.z - o.z) * inv.z, (b.max.z - o.z) * inv.z);
        let (xn, xf) = if neg[0] { (x1, x0) } else { (x0, x1) };
        let (yn, yf) = if neg[1] { (y1, y0) } else { (y0, y1) };
        let (zn, zf) = if neg[2] { (z1, z0) } else { (z0, z1) };
        let near = raise(raise(raise(self.t_min, xn), yn), zn);
        let far = lower(lower(lower(t_max, xf * WIDEN), yf * WIDEN), zf * WIDEN);
        (near <= far).then_some(near)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Ray;
    use crate::shapes::{AaBox, Shape, Sphere};

    /// Spheres on a jittered grid; the BVH must agree with a plain loop.
    #[test]
    fn dearer_tests_make_smaller_leaves() {
        // Clusters of 6 overlapping boxes: with cheap tests the SAH keeps a
        // cluster in one leaf; with tests 20 times dearer it splits them.
        let bounds: Vec<_> = (0..600)
            .map(|i| {
                let c = Vec3::new((i / 6) as f64 * 3.0, 0.0, 0.0) + Vec3::splat((i % 6) as f64 * 0.02);
                Aabb::new(c - Vec3::splat(0.5), c + Vec3::splat(0.5))
            })
            .collect();
        let largest_leaf = |test: f64| {
            let (bvh, _) = Bvh::build_costed(bounds.len(), LeafCost { block: 1, test }, |i| bounds[i]);
            let mut largest = 0;
            for i in 0..200 {
                let o = Vec3::new(i as f64 * 1.5 + 0.1, 0.05, -10.0);
                let mut r = Ray::new(o, Vec3::Z);
                bvh.traverse_leaves(&mut r, false, |_, count, _| {
                    largest = largest.max(count);
                    false
                });
            }
            largest
        };
        let (cheap, dear) = (largest_leaf(1.0), largest_leaf(20.0));
        assert!(cheap >= 6 && dear < cheap, "{cheap} vs {dear}");
    }

    #[test]
    fn padded_leaves_start_on_blocks_and_keep_every_primitive_once() {
        let mut s = 99u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let spheres: Vec<_> = (0..2 * PARALLEL_BUILD + 37)
            .map(|_| Sphere::new(Vec3::new(rnd(), rnd(), rnd()) * 20.0, 0.05 + rnd() * 0.3))
            .collect();
        let bounds: Vec<_> = spheres.iter().map(|s| s.bounds()).collect();
        let (mut bvh, order) = Bvh::build_blocked(bounds.len(), 4, |i| bounds[i]);
        let layout = bvh.pad_leaves(4);
        assert_eq!(layout.len() % 4, 0);
        let mut seen: Vec<u32> = layout.iter().copied().filter(|&k| k != u32::MAX).collect();
        seen.sort_unstable();
        assert_eq!(seen, (0..bounds.len() as u32).collect::<Vec<_>>());
        // Every leaf starts on a block and names the primitives it held;
        // the walk, through the new layout, agrees with brute force.
        let mut leaves = 0;
        for _ in 0..300 {
            let o = Vec3::new(rnd(), rnd(), rnd()) * 30.0 - Vec3::splat(5.0);
            let ray = Ray::new(o, Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize());
            let brute = spheres
                .iter()
                .filter_map(|s| s.intersect_t(&ray))
                .fold(f64::INFINITY, f64::min);
            let (mut r, mut best) = (ray, f64::INFINITY);
            bvh.traverse_leaves(&mut r, false, |first, count, r| {
                leaves += 1;
                assert_eq!(first % 4, 0);
                assert!(layout[first..first + count].iter().all(|&k| k != u32::MAX));
                let mut hit = false;
                for &k in &layout[first..first + count] {
                    if let Some(t) = spheres[order[k as usize] as usize].intersect_t(r) {
                        (r.t_max, best, hit) = (t, t, true);
                    }
                }
                hit
            });
            assert_eq!(best, brute);
        }
        assert!(leaves > 0);
        // Named by blocks, the same walk meets the same leaves: each as
        // its blocks, the primitives of which give the same hits.
        let mut by_block = bvh.clone();
        by_block.name_leaves_by_block(4);
        for _ in 0..300 {
            let o = Vec3::new(rnd(), rnd(), rnd()) * 30.0 - Vec3::splat(5.0);
            let ray = Ray::new(o, Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize());
            let walk = |tree: &Bvh, blocks: bool| {
                let (mut r, mut met) = (ray, Vec::new());
                tree.traverse_leaves(&mut r, false, |first, count, r| {
                    let slots = if blocks {
                        first * 4..(first + count) * 4
                    } else {
                        first..first + count
                    };
                    met.push(slots.start);
                    let mut hit = false;
                    for &k in layout[slots].iter().filter(|&&k| k != u32::MAX) {
                        if let Some(t) = spheres[order[k as usize] as usize].intersect_t(r) {
                            (r.t_max, hit) = (t, true);
                        }
                    }
                    hit
                });
                (met, r.t_max)
            };
            assert_eq!(walk(&by_block, true), walk(&bvh, false));
        }
    }

    #[test]
    fn agrees_with_brute_force() {
        let mut spheres = Vec::new();
        let mut s = 12345u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        // More than PARALLEL_BUILD, so that the two-thread build is checked too.
        for _ in 0..3 * PARALLEL_BUILD {
            let c = Vec3::new(rnd() * 20.0 - 10.0, rnd() * 20.0 - 10.0, rnd() * 20.0 - 10.0);
            spheres.push(Sphere::new(c, 0.05 + rnd() * 0.5));
        }
        let bounds: Vec<_> = spheres.iter().map(|s| s.bounds()).collect();
        let (bvh, order) = Bvh::build(&bounds);
        let ordered: Vec<_> = order.iter().map(|&i| spheres[i as usize]).collect();
        for k in 0..500 {
            let o = Vec3::new(rnd() * 30.0 - 15.0, rnd() * 30.0 - 15.0, rnd() * 30.0 - 15.0);
            let d = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize();
            let ray = Ray::new(o, d);
            let brute = spheres
                .iter()
                .filter_map(|s| s.intersect(&ray))
                .map(|h| h.t)
                .fold(f64::INFINITY, f64::min);
            let mut r = ray;
            let mut best = f64::INFINITY;
            let hit = bvh.traverse(&mut r, false, |i, r| match ordered[i].intersect(r) {
                Some(h) => {
                    r.t_max = h.t;
                    best = h.t;
                    true
                }
                None => false,
            });
            assert_eq!(hit, brute.is_finite(), "ray {k}");
            if hit {
                assert_eq!(best, brute, "ray {k}");
            }
            let mut r = ray;
            assert_eq!(
                bvh.traverse(&mut r, true, |i, r| ordered[i].occluded(r)),
                brute.is_finite()
            );
            // The portable walk (what a CPU without AVX2 runs) finds the same.
            let (mut r, mut portable) = (ray, f64::INFINITY);
            bvh.walk(&mut r, false, |first: usize, count: usize, r: &mut Ray| {
                let mut hit = false;
                for s in &ordered[first..first + count] {
                    if let Some(h) = s.intersect(r) {
                        (r.t_max, portable, hit) = (h.t, h.t, true);
                    }
                }
                hit
            });
            assert_eq!(portable, brute, "ray {k}, portable walk");
        }
    }

    /// A large tree far from the origin (where `f32` rounding is coarse)
    /// finds exactly what testing every box finds.
    #[test]
    fn far_from_the_origin_agrees_with_brute_force() {
        let mut s = 42u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let far = Vec3::new(1e6, -2e6, 3e6);
        let boxes: Vec<AaBox> = (0..200_000)
            .map(|_| {
                let lo = far + Vec3::new(rnd(), rnd(), rnd()) * 100.0;
                AaBox::new(lo, lo + Vec3::new(rnd(), rnd(), rnd()) * 0.3 + Vec3::splat(1e-3))
            })
            .collect();
        let bounds: Vec<_> = boxes.iter().map(|b| b.bounds()).collect();
        let (bvh, order) = Bvh::build(&bounds);
        let ordered: Vec<_> = order.iter().map(|&i| boxes[i as usize]).collect();
        let mut hits = 0;
        for _ in 0..300 {
            let o = far + Vec3::new(rnd(), rnd(), rnd()) * 100.0;
            let d = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize();
            let ray = Ray::new(o, d);
            let brute = boxes
                .iter()
                .filter_map(|b| b.intersect_t(&ray))
                .fold(f64::INFINITY, f64::min);
            let (mut r, mut best) = (ray, f64::INFINITY);
            bvh.traverse(&mut r, false, |i, r| match ordered[i].intersect_t(r) {
                Some(t) => {
                    r.t_max = t;
                    best = t;
                    true
                }
                None => false,
            });
            assert_eq!(best, brute, "{ray:?}");
            hits += usize::from(brute.is_finite());
        }
        assert!(hits > 50, "only {hits} of 300 rays hit a box");
    }

    /// Boxes on a lattice of quarter units, two in three of them flat (zero
    /// thickness on one axis), and rays that lie in the lattice's planes,
    /// which are the slab planes of primitive and node boxes alike. More than
    /// PARALLEL_BUILD boxes, so that the parallel build path runs too.
    #[test]
    fn agrees_with_brute_force_on_flat_boxes_and_rays_in_slab_planes() {
        let mut s = 987654321u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        // Quarter units are exact, so lattice coordinates compare exactly.
        let quarter = |x: f64| (x * 4.0).round() / 4.0;
        let mut boxes = Vec::new();
        for k in 0..3 * PARALLEL_BUILD {
            let lo = Vec3::new(rnd(), rnd(), rnd()).map(|x| quarter(x * 40.0 - 20.0));
            let mut size = Vec3::new(rnd(), rnd(), rnd()).map(|x| quarter(0.25 + x));
            if k % 3 != 0 {
                size[k % 3] = 0.0;
            }
            boxes.push(AaBox::new(lo, lo + size));
        }
        assert!(boxes.len() > PARALLEL_BUILD);
        let bounds: Vec<_> = boxes.iter().map(|b| b.bounds()).collect();
        let (bvh, order) = Bvh::build(&bounds);
        let ordered: Vec<_> = order.iter().map(|&i| boxes[i as usize]).collect();
        let mut hits = 0;
        for k in 0..600 {
            let o = Vec3::new(rnd(), rnd(), rnd()).map(|x| quarter(x * 50.0 - 25.0));
            // Along an axis (in two lattice planes) or across a plane of one axis
            // (in one lattice plane), with either sign of zero.
            let mut d = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
            let zero = if k % 4 < 2 { 0.0 } else { -0.0 };
            d[k % 3] = zero;
            if k % 2 == 0 {
                d[(k + 1) % 3] = zero;
            }
            let ray = Ray::new(o, d.normalize());
            let brute = boxes
                .iter()
                .filter_map(|b| b.intersect_t(&ray))
                .fold(f64::INFINITY, f64::min);
            let mut r = ray;
            let mut best = f64::INFINITY;
            let hit = bvh.traverse(&mut r, false, |i, r| match ordered[i].intersect_t(r) {
                Some(t) => {
                    r.t_max = t;
                    best = t;
                    true
                }
                None => false,
            });
            assert_eq!(hit, brute.is_finite(), "ray {k}: {ray:?}");
            assert_eq!(best, brute, "ray {k}: {ray:?}");
            let mut r = ray;
            assert_eq!(
                bvh.traverse(&mut r, true, |i, r| ordered[i].occluded(r)),
                brute.is_finite(),
                "ray {k}: {ray:?}"
            );
            hits += usize::from(hit);
        }
        // Most rays cross the cloud of boxes: the comparison is not vacuous.
        assert!(hits > 200, "only {hits} of 600 rays hit");
    }

    #[test]
    fn slab_test_hits_misses_and_parallel_rays() {
        let b = Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0));
        let entry = |o: Vec3, d: Vec3, t_max: f64| RayBoxTest::new(&Ray::new(o, d)).entry(&b, t_max);
        let o = Vec3::new(0.0, 0.0, -5.0);
        assert_eq!(entry(o, Vec3::Z, f64::INFINITY), Some(4.0));
        assert_eq!(entry(o, -Vec3::Z, f64::INFINITY), None);
        assert_eq!(entry(o, Vec3::Z, 3.0), None);
        // Parallel to the x and y slabs: inside them, outside them, and
        // exactly in a slab's plane (0 · ∞ must not turn into a miss).
        assert!(entry(Vec3::new(0.5, 0.5, -5.0), Vec3::Z, f64::INFINITY).is_some());
        assert!(entry(Vec3::new(1.5, 0.5, -5.0), Vec3::Z, f64::INFINITY).is_none());
        assert!(entry(Vec3::new(1.0, -1.0, -5.0), Vec3::Z, f64::INFINITY).is_some());
        assert!(entry(Vec3::new(-1.0, 1.0, 5.0), -Vec3::Z, f64::INFINITY).is_some());
        // A ray grazing an edge diagonally is kept.
        let d = Vec3::new(1.0, 1.0, 0.0).normalize();
        assert!(entry(Vec3::new(-2.0, -4.0, 0.0), d, f64::INFINITY).is_some());
    }

    #[test]
    fn empty_and_identical_boxes() {
        let (bvh, order) = Bvh::build(&[]);
        assert!(order.is_empty());
        assert!(!bvh.traverse(&mut Ray::new(Vec3::ZERO, Vec3::X), false, |_, _| true));
        // 100 identical boxes: must still split (no infinite recursion) and find them.
        let b = vec![Aabb::new(Vec3::ZERO, Vec3::ONE); 100];
        let (bvh, order) = Bvh::build(&b);
        assert_eq!(order.len(), 100);
        let mut seen = 0;
        bvh.traverse(
            &mut Ray::new(Vec3::splat(-1.0), Vec3::ONE.normalize()),
            false,
            |_, _| {
                seen += 1;
                false
            },
        );
        assert_eq!(seen, 100);
    }
}

#[cfg(test)]
mod layout_tests {
    use super::*;

    #[test]
    fn a_node_is_four_cache_lines() {
        assert_eq!(std::mem::size_of::<Node8>(), 256);
        assert_eq!(std::mem::align_of::<Node8>(), 64);
    }

    /// Rounding outwards keeps every f64 box inside its f32 copy, also far
    /// from the origin and beyond the f32 range.
    #[test]
    fn f32_boxes_round_outwards() {
        for x in [0.1, -0.1, 1e6 + 0.3, -1e6 - 0.3, 1e-30, 3.0, 1e300, -1e300] {
            assert!((f32_down(x) as f64) <= x && (f32_up(x) as f64) >= x, "{x}");
            assert!(f32_up(x) as f64 - f32_down(x) as f64 <= (x.abs() * 2.5e-7).max(1e-44) || x.abs() > 3e38);
        }
        assert_eq!(f32_down(3.0), 3.0);
        assert_eq!(f32_up(1e300), f32::INFINITY);
        assert_eq!(f32_down(-1e300), f32::NEG_INFINITY);
    }
}

#[cfg(test)]
mod node_test_tests {
    /// A ray parallel to two axes still culls on them: along x through a
    /// 64 × 64 grid of boxes it meets the 64 of its row (and, lying in
    /// the face plane two rows share, the 128 of both), not all 4096.
    #[test]
    fn rays_parallel_to_axes_cull_on_those_axes() {
        let mut boxes = Vec::new();
        for i in 0..64 {
            for j in 0..64 {
                let min = Vec3::new(i as f64, j as f64, 0.0);
                boxes.push(Aabb {
                    min,
                    max: min + Vec3::new(1.0, 1.0, 1.0),
                });
            }
        }
        let (bvh, order) = Bvh::build(&boxes);
        for (y, rows) in [(10.5, vec![10]), (10.0, vec![9, 10])] {
            for walk in ["portable", "AVX2"] {
                let mut met = Vec::new();
                let mut ray = Ray::new(Vec3::new(-1.0, y, 0.5), Vec3::X);
                let count = |first: usize, count: usize, _: &mut Ray| {
                    met.extend((first..first + count).map(|i| order[i] as usize));
                    false
                };
                if walk == "portable" {
                    bvh.walk(&mut ray, false, count);
                } else {
                    #[cfg(target_arch = "x86_64")]
                    if has_avx2_fma() {
                        // SAFETY: just checked.
                        unsafe { bvh.walk_avx2(&mut ray, false, count) };
                    }
                }
                if met.is_empty() && walk == "AVX2" {
                    continue; // no AVX2 here
                }
                // Every box of the rows the ray runs along is met ...
                for j in &rows {
                    for i in 0..64 {
                        assert!(met.contains(&(i * 64 + j)), "{walk} y {y}: box {i},{j} culled");
                    }
                }
                // ... and few others (leaves hold neighbours of the row; a
                // walk that did not cull on y and z would meet all 4096).
                assert!(met.len() <= 512 * rows.len(), "{walk} y {y}: {} boxes met", met.len());
            }
        }
    }

    /// The lanes' `t_max` is `t / WIDEN_F32` rounded up to `f32`, give or
    /// take two `f64` roundings, over the whole range of `t`.
    #[test]
    fn t_max_lanes_are_the_widened_quotient() {
        let lanes = RayLanes::new(&Ray::new(Vec3::ZERO, Vec3::X));
        let mut t = 1e-40f64;
        while t < 1e38 {
            for x in [t, t * 1.000_000_1, t * 3.3] {
                let got = lanes.t_max(x) as f64;
                let exact = x / WIDEN_F32 as f64;
                assert!(got >= exact * (1.0 - 4.0 * f64::EPSILON), "{x}: {got} < {exact}");
                assert!(
                    got <= exact * (1.0 + 2.0 * f32::EPSILON as f64) + 3e-45,
                    "{x}: {got} > {exact}"
                );
            }
            t *= 1.7;
        }
        assert_eq!(lanes.t_max(f64::INFINITY), f32::INFINITY);
    }

    use super::*;
    use proptest::prelude::*;

    /// The obvious rounding, with the standard library's `next_up`/`next_down`.
    fn reference_down(x: f64) -> f32 {
        let y = x as f32;
        if (y as f64) > x {
            y.next_down()
        } else {
            y
        }
    }

    fn reference_up(x: f64) -> f32 {
        let y = x as f32;
        if (y as f64) < x {
            y.next_up()
        } else {
            y
        }
    }

    /// Values at the edges of the `f32` range (zeros, subnormals, the
    /// largest finite values and past them, infinities), and a few inside:
    /// what the roundings to `f32` are checked on.
    const EDGES: [f64; 21] = [
        0.0,
        -0.0,
        f32::from_bits(1) as f64 / 3.0,
        -(f32::from_bits(1) as f64) / 3.0,
        f32::from_bits(1) as f64,
        -(f32::from_bits(1) as f64),
        1e-40,
        -1e-40,
        f32::MIN_POSITIVE as f64,
        f32::MAX as f64,
        -(f32::MAX as f64),
        f32::MAX as f64 * 1.0000001,
        -(f32::MAX as f64) * 1.0000001,
        1e300,
        -1e300,
        f64::INFINITY,
        f64::NEG_INFINITY,
        0.1,
        -0.1,
        1.0,
        -1.0,
    ];

    #[test]
    fn branch_free_rounding_matches_next_up_and_next_down_at_the_edges() {
        for x in EDGES {
            assert_eq!(f32_down(x).to_bits(), reference_down(x).to_bits(), "down {x:e}");
            assert_eq!(f32_up(x).to_bits(), reference_up(x).to_bits(), "up {x:e}");
        }
        assert!(f32_down(f64::NAN).is_nan() && f32_up(f64::NAN).is_nan());
    }

    /// `f32_bracket` holds every real within 2⁻⁵¹ of its argument (checked
    /// on the argument and its neighbours that far off, which exceed the
    /// `f64` product's rounding), at the range's edges and on 200 000
    /// values over every binade, and is tight: within 2⁻²⁰ of the value
    /// (plus 2⁻¹²⁴) inside the `f32` range. It fails with a margin of
    /// 2⁻²⁴, which rounding to nearest can give back.
    #[test]
    fn brackets_hold_what_they_round() {
        let mut rng = crate::render::sampling::PixelRng::from_state(11);
        let random = (0..200_000).map(|_| {
            let sign = if rng.next_f64() < 0.5 { -1.0 } else { 1.0 };
            sign * (1.0 + rng.next_f64()) * 2f64.powi((rng.next_f64() * 300.0) as i32 - 150)
        });
        let step = 2f64.powi(-51);
        for x in EDGES.into_iter().chain(random) {
            let (below, above) = f32_bracket(x);
            for near in [x, x * (1.0 - step), x * (1.0 + step)] {
                assert!(
                    below as f64 <= near && near <= above as f64,
                    "{x:e}: [{below:e}, {above:e}]"
                );
            }
            if x.abs() < f32::MAX as f64 / 2.0 {
                let width = above as f64 - below as f64;
                assert!(
                    width <= x.abs() * 2f64.powi(-20) + 2f64.powi(-124),
                    "{x:e}: width {width:e}"
                );
            }
        }
        assert_eq!(f32_bracket(f64::INFINITY).1, f32::INFINITY);
        assert_eq!(f32_bracket(f64::NEG_INFINITY).0, f32::NEG_INFINITY);
    }

    /// A node with random boxes in the first `used` lanes (the rest empty),
    /// some of them flat, some sharing the ray's slab planes.
    fn node(boxes: &[([f32; 3], [f32; 3])]) -> Node8 {
        let mut n = Node8::EMPTY;
        for (k, (lo, ext)) in boxes.iter().enumerate().take(WIDTH) {
            for axis in 0..3 {
                n.planes[2 * axis][k] = lo[axis];
                n.planes[2 * axis + 1][k] = lo[axis] + ext[axis];
            }
        }
        n
    }

    fn coordinate() -> impl Strategy<Value = f32> {
        prop_oneof![-4.0f32..4.0, Just(0.0f32), Just(1.0f32), Just(-1.0f32)]
    }

    fn extent() -> impl Strategy<Value = f32> {
        prop_oneof![0.0f32..3.0, Just(0.0f32)]
    }

    /// The AVX2 ray setup equals the portable `lanes` bit for bit (where
    /// the CPU has AVX2).
    fn setups_agree(ray: &Ray, lanes: &RayLanes) -> Result<(), TestCaseError> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            let wide = unsafe { RayLanes::new_avx2(ray) };
            prop_assert_eq!(wide.near_plane, lanes.near_plane);
            prop_assert_eq!(wide.far_plane, lanes.far_plane);
            prop_assert_eq!(wide.t_min.to_bits(), lanes.t_min.to_bits());
            // Equal bits, or both NaN (an offset beyond the f64 range).
            let same = |a: f32, b: f32| a.to_bits() == b.to_bits() || a.is_nan() && b.is_nan();
            for axis in 0..3 {
                prop_assert_eq!(wide.inv[axis].to_bits(), lanes.inv[axis].to_bits());
                prop_assert!(same(wide.near_offset[axis], lanes.near_offset[axis]), "axis {}", axis);
                prop_assert!(same(wide.far_offset[axis], lanes.far_offset[axis]), "axis {}", axis);
            }
        }
        let _ = (ray, lanes);
        Ok(())
    }

    fn origin_component() -> impl Strategy<Value = f64> {
        prop_oneof![
            -1e3f64..1e3,
            -1e-3f64..1e-3,
            -1e40f64..1e40,
            Just(0.0),
            Just(-0.0),
            Just(1e-46),
            Just(-1e-46),
            Just(1e300),
            Just(-1e300),
        ]
    }

    fn direction_component() -> impl Strategy<Value = f64> {
        prop_oneof![-1.0f64..1.0, Just(0.0), Just(-0.0), Just(1e-300)]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// The AVX2 ray setup rounds exactly as the portable one.
        #[test]
        fn avx2_ray_setup_equals_the_portable_one(
            o in [origin_component(), origin_component(), origin_component()],
            d in [direction_component(), direction_component(), direction_component()],
            t_min in prop_oneof![origin_component(), Just(0.0), Just(1e-9)],
        ) {
            let ray = Ray { t_min, ..Ray::new(Vec3::from_array(o), Vec3::from_array(d)) };
            let lanes = RayLanes::new(&ray);
            for (axis, &o) in o.iter().enumerate() {
                // Directed roundings of origin · inv, as documented: exact
                // here by the product of the f64 origin and the f32
                // reciprocal as two f64s, with its error term.
                let inv = lanes.inv[axis] as f64;
                let c = o * inv;
                let error = o.mul_add(inv, -c);
                let (near, far) = (lanes.near_offset[axis] as f64, lanes.far_offset[axis] as f64);
                if inv == 0.0 {
                    prop_assert!(near == f64::INFINITY && far == f64::NEG_INFINITY);
                } else if c.is_finite() {
                    prop_assert!(near - c >= error, "near offset {} below {} + {}", near, c, error);
                    prop_assert!(far - c <= error, "far offset {} above {} + {}", far, c, error);
                }
            }
            setups_agree(&ray, &lanes)?;
        }

        /// Both node tests, portable and AVX2, meet every box the exact
        /// `f64` slab test meets and no empty lane, with entry distances
        /// within a few `f32` ulps of the distance and of `origin · inv`;
        /// also for rays parallel to an axis (an axis that culls nothing)
        /// and rays in a box's face plane.
        #[test]
        fn node_tests_keep_every_box_the_exact_test_meets(
            boxes in proptest::collection::vec(
                ([coordinate(), coordinate(), coordinate()], [extent(), extent(), extent()]), 1..=WIDTH),
            origin in [coordinate(), coordinate(), coordinate()],
            dir in [coordinate(), coordinate(), coordinate()],
            t_max in prop_oneof![0.1f64..20.0, Just(f64::INFINITY)],
        ) {
            prop_assume!(dir.iter().any(|&d| d != 0.0));
            let ray = Ray::new(
                Vec3::new(origin[0] as f64, origin[1] as f64, origin[2] as f64),
                Vec3::new(dir[0] as f64, dir[1] as f64, dir[2] as f64),
            );
            let n = node(&boxes);
            let lanes = RayLanes::new(&ray);
            setups_agree(&ray, &lanes)?;
            let t = lanes.t_max(t_max);
            // The offsets of the axes with a true reciprocal.
            let offsets = (0..3)
                .filter(|&k| lanes.inv[k].abs() < PARALLEL_INV)
                .map(|k| lanes.near_offset[k].abs())
                .filter(|c| c.is_finite())
                .fold(0.0f32, f32::max);
            let exact = RayBoxTest::new(&ray);
            let check = |(mask, near): (u32, [f32; WIDTH]), test: &str| -> Result<(), TestCaseError> {
                // Unused lanes are never met.
                prop_assert_eq!(mask >> boxes.len(), 0, "{}", test);
                for (k, (lo, ext)) in boxes.iter().enumerate() {
                    let b = Aabb {
                        min: Vec3::new(lo[0] as f64, lo[1] as f64, lo[2] as f64),
                        max: Vec3::new(
                            (lo[0] + ext[0]) as f64,
                            (lo[1] + ext[1]) as f64,
                            (lo[2] + ext[2]) as f64,
                        ),
                    };
                    if let Some(entry) = exact.entry(&b, t_max) {
                        prop_assert!(mask & (1 << k) != 0, "{}: lane {} culled", test, k);
                        let tolerance = 1e-6 * entry.abs() + 4e-7 * offsets as f64 + 1e-9;
                        prop_assert!(
                            (near[k] as f64 - entry).abs() <= tolerance,
                            "{}: entry {} against {}", test, near[k], entry
                        );
                    }
                }
                Ok(())
            };
            check(lanes.entries(&n, t), "portable")?;
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
                // SAFETY: the CPU has AVX2 and FMA.
                check(unsafe { RayLanes8::new(&ray).entries_avx2(&n, t) }, "AVX2")?;
            }
        }
    }
}
