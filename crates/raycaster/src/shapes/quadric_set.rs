//! Many quadrics of one material with a BVH of their own, tested four at a
//! time: the scene builder gathers a group's plain [`Quadric`]s into one
//! set (see `scene/group.rs`), as an NFF file's spheres make a
//! [`super::SphereSet`]. A quadric's test is one long dependency chain;
//! testing the quadrics of a leaf side by side in AVX2 lanes lets four
//! chains share the latency of one (`quadric_lanes.rs`), and the SAH,
//! charging a leaf one test per started four, makes leaves of four.
//!
//! Each member keeps its own object and primitive number. The walk keeps a
//! [`Candidate`] (its slot); the winner's full hit is solved once more by
//! [`Quadric`]'s own code, so hits, normals and error bounds are the
//! quadric's. Both walks (portable: one member at a time; AVX2: four)
//! give the same roots, bit for bit, for the same `t_max`.

#[cfg(target_arch = "x86_64")]
use super::quadric_lanes::{closest4, crosses4, first_smallest, QuadricBlock, RayLanes4};
use super::{Candidate, Quadric, Shape};
#[cfg(target_arch = "x86_64")]
use crate::accel::bvh::has_avx2_fma;
use crate::accel::bvh::LeafCost;
use crate::accel::Bvh;
use crate::geometry::{Aabb, Hit, Ray};
#[cfg(target_arch = "x86_64")]
use crate::math::Vec3;
#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::__m256d;

/// Quadrics tested together (AVX2 lanes of `f64`).
const LANES: usize = 4;

/// A set of quadrics (see the module docs).
#[derive(Clone, Debug)]
pub struct QuadricSet {
    /// The quadrics in BVH leaf order, each leaf in whole blocks of four; a
    /// padding slot repeats its block's first quadric.
    members: Vec<Quadric>,
    /// Per slot: the member's (object, primitive) numbers; `None` for padding.
    ids: Vec<Option<(u32, u32)>>,
    /// The members four by four, lane by lane (padding lanes empty).
    #[cfg(target_arch = "x86_64")]
    blocks: Vec<QuadricBlock>,
    bvh: Bvh,
}

impl QuadricSet {
    /// The set of `members`, each with its (object, primitive) numbers;
    /// `None` when there are none.
    pub fn new(members: Vec<(Quadric, (u32, u32))>) -> Option<Self> {
        if members.is_empty() {
            return None;
        }
        // A block test costs about one quadric test (the lanes run side by
        // side): what `Surface::test_cost` charges a quadric.
        let cost = LeafCost {
            block: LANES,
            test: 2.0,
        };
        let (mut bvh, order) = Bvh::build_costed(members.len(), cost, |i| members[i].0.bounds());
        let layout = bvh.pad_leaves(LANES);
        let file: Vec<Option<usize>> = layout
            .iter()
            .map(|&k| (k != u32::MAX).then(|| order[k as usize] as usize))
            .collect();
        let ids = file.iter().map(|f| f.map(|i| members[i].1)).collect();
        let mut quadrics = Vec::with_capacity(file.len());
        for (j, f) in file.iter().enumerate() {
            // Padding ends a leaf, which starts a block: its first slot is real.
            let i = f.or(file[j - j % LANES]).expect("a block starts with a member");
            quadrics.push(members[i].0.clone());
        }
        #[cfg(target_arch = "x86_64")]
        let blocks = file
            .chunks(LANES)
            .zip(quadrics.chunks(LANES))
            .map(|(f, q)| {
                let mut b = QuadricBlock::default();
                for k in 0..LANES {
                    if f[k].is_some() {
                        b.set(k, &q[k]);
                    }
                }
                b
            })
            .collect();
        Some(Self {
            members: quadrics,
            ids,
            #[cfg(target_arch = "x86_64")]
            blocks,
            bvh,
        })
    }

    /// Number of quadrics.
    pub fn len(&self) -> usize {
        self.ids.iter().filter(|i| i.is_some()).count()
    }

    /// Whether the set is empty (never, once built).
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// The (object, primitive) numbers of the member a candidate names.
    #[inline]
    pub fn ids_of(&self, c: &Candidate) -> (u32, u32) {
        self.ids[c.slot as usize].expect("candidates name members")
    }

    /// The candidate of member `slot`'s root `t`, its clipped interval
    /// starting at `lo` (kept for the hit: see `hit_from`).
    #[inline(always)]
    fn candidate(slot: usize, t: f64, lo: f64) -> Candidate {
        let mut c = Candidate::at(t);
        c.slot = slot as u32;
        c.barycentrics[0] = lo;
        c
    }

    /// The closest hit, one member at a time (the reference the AVX2 walk
    /// must equal).
    fn closest_portable(&self, ray: &Ray) -> Option<Candidate> {
        let mut best = None;
        // (A leaf's slots `first .. first + count` are all members: its
        // padding lies after them.)
        self.bvh
            .traverse(&mut ray.clone(), false, |k, r| match self.members[k].intersect_t(r) {
                Some(t) => {
                    r.t_max = t;
                    best = Some((k, t));
                    true
                }
                None => false,
            });
        // The winner's interval start, once (it does not depend on `t_max`).
        let (k, t) = best?;
        Some(Self::candidate(k, t, self.members[k].interval_start(ray)?))
    }

    fn occluded_portable(&self, ray: &Ray) -> bool {
        self.bvh
            .traverse(&mut ray.clone(), true, |k, r| self.members[k].occluded(r))
    }

    /// Whether any member lies along `ray`, trying member `hint` (a slot,
    /// as [`QuadricSet::occluded_hinted`] notes it) first, alone; notes in
    /// `hint` the member that blocked. Neighbouring shadow rays are mostly
    /// blocked by the same member.
    #[inline]
    pub fn occluded_hinted(&self, ray: &Ray, hint: &mut u32) -> bool {
        if let Some(q) = self.members.get(*hint as usize) {
            if q.occluded(ray) {
                return true;
            }
        }
        #[cfg(target_arch = "x86_64")]
        if has_avx2_fma() && ray.dir != Vec3::ZERO {
            // SAFETY: the CPU has what the copy is compiled for.
            return unsafe { self.occluded_noting_avx2(ray, hint) };
        }
        let mut r = *ray;
        self.bvh.traverse(&mut r, true, |k, r| {
            let hit = self.members[k].occluded(r);
            if hit {
                *hint = k as u32;
            }
            hit
        })
    }

    /// Tests the blocks of leaf `first .. first + count`, shortening `ray`
    /// to the closest hit; returns its slot and t. With `any_hit` it
    /// returns the first member found to cross the ray (by
    /// [`crosses4`], which finds no distance: `t` is then the ray's end).
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn leaf_avx2(
        &self,
        lanes: &RayLanes4,
        first: usize,
        count: usize,
        ray: &mut Ray,
        any_hit: bool,
    ) -> Option<(usize, f64, f64)> {
        let mut best = None;
        for block in Bvh::leaf_blocks(first, count, LANES) {
            // SAFETY: leaves name whole blocks (`Bvh::pad_leaves`); the CPU
            // has AVX2 and FMA (caller).
            let b = unsafe { self.blocks.get_unchecked(block) };
            if any_hit {
                // Any member will do, and no distance is needed.
                // SAFETY: as above.
                let mask = unsafe { crosses4(b, lanes, ray.t_max) };
                if mask != 0 {
                    return Some((block * LANES + mask.trailing_zeros() as usize, ray.t_max, 0.0));
                }
                continue;
            }
            // SAFETY: as above.
            let (mask, t, lo) = unsafe { closest4(b, lanes, ray.t_max) };
            if mask == 0 {
                continue;
            }
            // The first of the closest, as testing one by one would keep.
            // SAFETY: as above.
            let j = unsafe { first_smallest(t) };
            // SAFETY: `j` is a lane (0..4).
            let (tj, loj) = unsafe {
                let lane = |v: __m256d| *std::mem::transmute::<__m256d, [f64; LANES]>(v).get_unchecked(j);
                (lane(t), lane(lo))
            };
            ray.t_max = tj;
            best = Some((block * LANES + j, tj, loj));
        }
        best
    }

    /// [`QuadricSet::closest_portable`] with the AVX2 walk and blocks.
    ///
    /// # Safety
    /// The CPU must have AVX2, FMA, BMI1 and POPCNT.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,popcnt")]
    unsafe fn closest_avx2(&self, ray: &Ray) -> Option<Candidate> {
        let lanes = RayLanes4::new(ray);
        let mut best = None;
        // SAFETY: the CPU has what the walk and the blocks need (caller).
        unsafe {
            self.bvh.walk_avx2(
                &mut ray.clone(),
                false,
                |first: usize, count: usize, r: &mut Ray| match self.leaf_avx2(&lanes, first, count, r, false) {
                    Some((k, t, lo)) => {
                        best = Some(Self::candidate(k, t, lo));
                        true
                    }
                    None => false,
                },
            )
        };
        best
    }

    /// Whether any member lies along `ray`, four at a time.
    ///
    /// # Safety
    /// As for [`QuadricSet::closest_avx2`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,popcnt")]
    unsafe fn occluded_avx2(&self, ray: &Ray) -> bool {
        let mut blocker = u32::MAX;
        // SAFETY: as above.
        unsafe { self.occluded_noting_avx2(ray, &mut blocker) }
    }

    /// [`QuadricSet::occluded_avx2`], noting the blocking member's slot.
    ///
    /// # Safety
    /// As for [`QuadricSet::closest_avx2`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,popcnt")]
    unsafe fn occluded_noting_avx2(&self, ray: &Ray, blocker: &mut u32) -> bool {
        let lanes = RayLanes4::new(ray);
        // SAFETY: as above.
        unsafe {
            self.bvh.walk_avx2(
                &mut ray.clone(),
                true,
                |first: usize, count: usize, r: &mut Ray| match self.leaf_avx2(&lanes, first, count, r, true) {
                    Some((k, _, _)) => {
                        *blocker = k as u32;
                        true
                    }
                    None => false,
                },
            )
        }
    }
}

impl Shape for QuadricSet {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let c = self.intersect_candidate(ray)?;
        self.hit_from(ray, &c)
    }

    #[inline]
    fn intersect_candidate(&self, ray: &Ray) -> Option<Candidate> {
        #[cfg(target_arch = "x86_64")]
        if has_avx2_fma() && ray.dir != Vec3::ZERO {
            // SAFETY: the CPU has what the copy is compiled for.
            return unsafe { self.closest_avx2(ray) };
        }
        self.closest_portable(ray)
    }

    #[inline]
    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.intersect_candidate(ray).map(|c| c.t)
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        #[cfg(target_arch = "x86_64")]
        if has_avx2_fma() && ray.dir != Vec3::ZERO {
            // SAFETY: as above.
            return unsafe { self.occluded_avx2(ray) };
        }
        self.occluded_portable(ray)
    }

    /// Every member's crossings, added up.
    fn crossings(&self, ray: &Ray) -> u32 {
        let mut n = 0;
        self.bvh.traverse(&mut ray.clone(), false, |k, r| {
            n += self.members[k].crossings(r);
            false
        });
        n
    }

    fn hit_from(&self, ray: &Ray, c: &Candidate) -> Option<Hit> {
        Some(self.members[c.slot as usize].hit_from_start(ray, c.t, c.barycentrics[0]))
    }

    fn bounds(&self) -> Aabb {
        self.bvh.bounds()
    }

    fn is_closed(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;
    use crate::render::sampling::PixelRng;

    /// A grid of the five quadric kinds of examples/surfaces/quadrics and
    /// three more (a plane, two general quadrics),
    /// scaled and moved, tightly packed so that rays cross many boxes.
    fn field() -> Vec<Quadric> {
        let kinds: [[f64; 10]; 8] = [
            [1.0, -1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.2],
            [1.0, -1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [1.0, -1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.1],
            [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0],
            [1.0, 2.0, 1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, -0.8],
            // A plane through the box: the linear case.
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 1.0, 0.0, 0.1],
            // General quadrics: every coefficient in play.
            [0.7, -0.3, 0.5, 0.4, -0.6, 0.35, 0.1, -0.2, 0.3, -0.15],
            [-0.45, 0.8, 0.25, -0.7, 0.3, -0.55, -0.3, 0.15, -0.1, 0.05],
        ];
        let bounds = Aabb::new(Vec3::splat(-0.9), Vec3::splat(0.9));
        let mut out = Vec::new();
        for i in 0..9 {
            for j in 0..9 {
                let q = Quadric::new(kinds[(i * 9 + j) % kinds.len()], bounds).unwrap();
                let offset = Vec3::new(i as f64 * 0.45 - 2.0, 0.0, j as f64 * 0.45 - 2.0);
                out.push(q.scaled_and_moved(Vec3::splat(0.5), offset));
            }
        }
        out
    }

    fn set(quadrics: &[Quadric]) -> QuadricSet {
        QuadricSet::new(
            quadrics
                .iter()
                .enumerate()
                .map(|(i, q)| (q.clone(), (i as u32, 0)))
                .collect(),
        )
        .unwrap()
    }

    fn random_ray(rng: &mut PixelRng) -> Ray {
        let mut u = || rng.next_f64();
        let origin = Vec3::new(u() * 6.0 - 3.0, u() * 4.0 - 2.0, u() * 6.0 - 3.0);
        // Some rays parallel to an axis: the slab test's infinities, and
        // rays along the paraboloids' axes (the linear case).
        let dir = match (u() * 8.0) as u32 {
            0 => Vec3::Y,
            1 => -Vec3::X,
            _ => Vec3::new(u() - 0.5, u() - 0.5, u() - 0.5),
        };
        Ray::new(origin, if dir == Vec3::ZERO { Vec3::Z } else { dir })
    }

    #[test]
    fn agrees_with_its_quadrics_one_by_one() {
        let quadrics = field();
        let set = set(&quadrics);
        assert_eq!(set.len(), quadrics.len());
        let mut rng = PixelRng::from_state(7);
        let mut hits = 0;
        for _ in 0..20_000 {
            let ray = random_ray(&mut rng);
            // Brute force: the closest over all members, first on ties.
            let mut best: Option<(f64, usize)> = None;
            for (i, q) in quadrics.iter().enumerate() {
                if let Some(t) = q.intersect_t(&ray) {
                    if best.is_none_or(|(b, _)| t < b) {
                        best = Some((t, i));
                    }
                }
            }
            let got = set.intersect_candidate(&ray);
            assert_eq!(got.map(|c| c.t), best.map(|b| b.0), "{ray:?}");
            assert_eq!(set.occluded(&ray), best.is_some(), "{ray:?}");
            if let (Some(c), Some((t, i))) = (got, best) {
                hits += 1;
                // Ties aside, the same member, and its own full hit.
                if quadrics.iter().filter(|q| q.intersect_t(&ray) == Some(t)).count() == 1 {
                    assert_eq!(set.ids_of(&c), (i as u32, 0));
                    let h = set.hit_from(&ray, &c).unwrap();
                    assert_eq!(h.t, t);
                    assert_eq!(
                        h.geometric_normal,
                        quadrics[i].intersect(&ray).unwrap().geometric_normal
                    );
                }
            }
        }
        assert!(hits > 2000, "only {hits} rays hit: the test rays miss the field");
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_walk_equals_the_portable_one() {
        if !has_avx2_fma() {
            return;
        }
        let set = set(&field());
        let mut rng = PixelRng::from_state(11);
        for _ in 0..20_000 {
            let mut ray = random_ray(&mut rng);
            if rng.next_f64() < 0.3 {
                // Short segments: the clip against t_max.
                ray.t_max = rng.next_f64() * 2.0;
            }
            // SAFETY: the CPU has AVX2 and FMA (checked above).
            let (fast, fast_any) = unsafe { (set.closest_avx2(&ray), set.occluded_avx2(&ray)) };
            let slow = set.closest_portable(&ray);
            assert_eq!(
                fast.map(|c| (c.t.to_bits(), c.slot)),
                slow.map(|c| (c.t.to_bits(), c.slot)),
                "{ray:?}"
            );
            assert_eq!(fast_any, set.occluded_portable(&ray), "{ray:?}");
        }
    }

    #[test]
    fn hinted_occlusion_answers_as_plain_and_notes_a_blocker() {
        let set = set(&field());
        let mut rng = PixelRng::from_state(5);
        // Shadow-like rays: from points near one another towards one light,
        // so that the hint is often right (and sometimes wrong).
        let light = Vec3::new(1.0, 6.0, 2.0);
        let mut hint = u32::MAX;
        let (mut blocked, mut hinted_right) = (0, 0);
        for _ in 0..5000 {
            let p = Vec3::new(rng.next_f64() * 4.0 - 2.0, -0.2, rng.next_f64() * 4.0 - 2.0);
            let ray = Ray::segment(p, light - p, 1.0);
            let before = hint;
            let got = set.occluded_hinted(&ray, &mut hint);
            assert_eq!(got, set.occluded(&ray), "{ray:?}");
            if got {
                blocked += 1;
                hinted_right += usize::from(hint == before);
                assert!(set.members[hint as usize].occluded(&ray), "the noted member blocks");
                assert!(set.ids[hint as usize].is_some(), "the noted slot is a member");
            }
        }
        assert!(
            blocked > 500 && hinted_right > 50,
            "{blocked} blocked, {hinted_right} by the hint"
        );
    }
}
