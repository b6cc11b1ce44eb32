//! A group: surfaces in flat arrays with their BVH and tags. The scene's
//! own geometry is one; each `[define]` is another, shared by its
//! instances (the lower level of a two-level BVH).

use super::SurfaceTag;
use crate::accel::bvh::{LeafCost, RayBoxTest};
use crate::accel::light_buffer::Listed;
use crate::accel::Bvh;
use crate::geometry::{Aabb, Hit, Ray};
use crate::shading::Material;
use crate::shapes::{Candidate, QuadricSet, Shape, Surface};
use std::collections::BTreeMap;
use std::sync::Arc;

/// Groups of at most this many bounded surfaces test each in turn rather
/// than walk their BVH (see [`Group::is_few`]).
const FEW_SURFACES: usize = 3;

/// Groups with at least this many plain quadrics of one material hold
/// them as one [`QuadricSet`] (tested four at a time).
const QUADRIC_SET_MIN: usize = 8;

/// Surfaces with their BVH (bounded ones) or tested by every ray (planes).
#[derive(Debug, Default)]
pub struct Group {
    /// Bounded surfaces in BVH order.
    surfaces: Vec<Surface>,
    tags: Vec<SurfaceTag>,
    bvh: Bvh,
    /// Infinite surfaces (planes), tested by every ray.
    unbounded: Vec<(Surface, SurfaceTag)>,
    /// For a group of few surfaces, the order its closest-hit test takes
    /// them in: smallest box first (see [`Group::new`]).
    few_order: Vec<u32>,
    /// How many primitives the group numbers (see [`Group::with_primitive_count`]).
    primitive_count: u32,
}

/// What blocked the last shadow ray towards a light: a bounded surface
/// and, in a [`QuadricSet`], its member's slot (`u32::MAX`: none), tried
/// first for the next (see [`Group::occluded_cached`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Blocker {
    surface: u32,
    member: u32,
}

impl Blocker {
    /// Nothing blocked yet.
    pub const NONE: Blocker = Blocker {
        surface: u32::MAX,
        member: u32::MAX,
    };
}

/// Whether `s` lies along `ray`; a quadric set tries `member` first and
/// notes there the member that blocked.
#[inline]
fn occluded_noting(s: &Surface, ray: &Ray, member: &mut u32) -> bool {
    match s {
        Surface::Quadrics(set) => set.occluded_hinted(ray, member),
        s => s.occluded(ray),
    }
}

/// Where a shadow search notes the surface that blocked it (see
/// `Group::occluded_remembering`).
struct BlockerNote<'a> {
    surfaces: &'a [Surface],
    last: &'a mut Blocker,
}

impl BlockerNote<'_> {
    /// Passes `hit` (surface `i`'s answer) on, noting `i` when it blocked.
    #[inline(always)]
    fn hit(&mut self, i: usize, hit: bool) -> bool {
        if hit && worth_caching(&self.surfaces[i]) {
            *self.last = Blocker {
                surface: i as u32,
                member: u32::MAX,
            };
        }
        hit
    }
}

/// Which surface of a group a candidate belongs to: an index into the
/// bounded surfaces, or `u32::MAX - i` for unbounded surface `i`.
pub type Member = u32;

impl Group {
    /// Builds the BVH over the bounded surfaces (in the current rayon pool)
    /// and keeps them in its order.
    pub fn new(bounded: Vec<(Surface, SurfaceTag)>, unbounded: Vec<(Surface, SurfaceTag)>) -> Group {
        let bounded = gather_quadrics(bounded);
        // The SAH charges each leaf the group's mean test cost: one number
        // for the whole tree, so scenes of one kind of surface get the tree
        // their kind calls for (spheres and polygons: the plain SAH).
        let mean_cost = bounded.iter().map(|(s, _)| s.test_cost()).sum::<f64>() / bounded.len().max(1) as f64;
        let cost = LeafCost {
            block: 1,
            test: mean_cost,
        };
        let (bvh, order) = Bvh::build_costed(bounded.len(), cost, |i| bounded[i].0.bounds());
        // Into BVH order in place, then the surfaces keep the list's own
        // allocation: ten thousand instances hold no second copy.
        let mut bounded = bounded;
        permute(&mut bounded, order);
        let tags: Vec<SurfaceTag> = bounded.iter().map(|&(_, tag)| tag).collect();
        let surfaces: Vec<Surface> = bounded.into_iter().map(|(s, _)| s).collect();
        // The closest hit does not depend on the order (but for exact ties
        // in t); its cost does: a surface tested after a nearer hit is
        // culled by t early. Small things usually stand in front of large
        // ones (a model on its floor, balls.nff), so the smallest box
        // goes first.
        let mut few_order: Vec<u32> = if surfaces.len() <= FEW_SURFACES {
            (0..surfaces.len() as u32).collect()
        } else {
            Vec::new()
        };
        few_order.sort_by(|&a, &b| {
            let area = |i: u32| surfaces[i as usize].bounds().surface_area();
            area(a).total_cmp(&area(b))
        });
        Group {
            surfaces,
            tags,
            bvh,
            unbounded,
            few_order,
            primitive_count: 0,
        }
    }

    /// The same group, numbering `n` primitives (a definition's triangles,
    /// spheres, ... in order: what an instance of it counts for in the
    /// definition around it).
    pub fn with_primitive_count(mut self, n: u32) -> Group {
        self.primitive_count = n;
        self
    }

    /// How many primitives the group numbers.
    pub fn primitive_count(&self) -> u32 {
        self.primitive_count
    }

    /// The candidate of the closest hit along `ray`, naming in
    /// `surface` the member hit.
    #[inline(always)]
    pub fn closest(&self, ray: &Ray) -> Option<Candidate> {
        if let Some(only) = self.only_surface() {
            // The aggregates go straight to their walks: the generic
            // dispatch is one large function, whose frame (kilobytes of
            // stack for its inlined surfaces) every call would pay.
            let candidate = match only {
                Surface::Mesh(m) => m.intersect_candidate(ray),
                Surface::Spheres(s) => s.intersect_candidate(ray),
                Surface::Quadrics(s) => s.intersect_candidate(ray),
                s => s.intersect_candidate(ray),
            };
            // Shapes leave `surface` 0 (see `Candidate::surface`).
            return candidate;
        }
        self.closest_of_many(ray)
    }

    /// [`Group::closest`] for a group of several surfaces: apart, so that
    /// the one-surface case inlined into callers carries none of its stack.
    #[inline(never)]
    fn closest_of_many(&self, ray: &Ray) -> Option<Candidate> {
        let mut r = *ray;
        let mut best: Option<Candidate> = None;
        for (i, (s, _)) in self.unbounded.iter().enumerate() {
            if let Some(c) = s.intersect_candidate(&r) {
                r.t_max = c.t;
                best = Some(Candidate {
                    surface: u32::MAX - i as u32,
                    ..c
                });
            }
        }
        let surfaces = &self.surfaces;
        let mut test = |i: usize, r: &mut Ray| match surfaces[i].intersect_candidate(r) {
            Some(c) => {
                r.t_max = c.t;
                best = Some(Candidate { surface: i as u32, ..c });
                true
            }
            None => false,
        };
        if self.is_few() {
            for &i in &self.few_order {
                test(i as usize, &mut r);
            }
        } else {
            self.bvh.traverse(&mut r, false, test);
        }
        best
    }

    /// Whether the bounded surfaces are so few that testing each costs
    /// less than walking their BVH: a walk's set-up (the ray's `f32`
    /// lanes, the root's test) costs more than a polygon's test, and a
    /// sphere set or a mesh tests its own root box anyway. Embree, too,
    /// runs a scene's few acceleration structures (one per primitive
    /// type) one after another. The order does not matter for the
    /// closest hit, only for exact ties in `t`.
    #[inline(always)]
    fn is_few(&self) -> bool {
        self.surfaces.len() <= FEW_SURFACES
    }

    /// The group's one surface, when it has a single bounded one and no
    /// unbounded ones: the BVH's single leaf needs no walk (its box test
    /// would repeat the surface's own culls, e.g. a mesh's first node).
    #[inline(always)]
    fn only_surface(&self) -> Option<&Surface> {
        match (&self.surfaces[..], self.unbounded.is_empty()) {
            ([only], true) => Some(only),
            _ => None,
        }
    }

    /// The group's one surface and its tag where that is a mesh whose
    /// triangles are primitives of one object: the case where a
    /// closest-hit query is the mesh's walk alone (see
    /// [`crate::scene::Scene::intersect_primitive`]).
    #[inline(always)]
    pub fn only_plain_mesh(&self) -> Option<(&crate::shapes::Mesh, SurfaceTag)> {
        match self.only_surface() {
            Some(Surface::Mesh(m)) if !self.tags[0].objects_per_primitive => Some((m, self.tags[0])),
            _ => None,
        }
    }

    /// The primitive number and barycentrics of a candidate of
    /// [`Group::closest`] (for the same ray), where the candidate alone
    /// gives them (a mesh's triangles, a sphere set's spheres, a plain
    /// polygon's plane coordinates, with no instance in between);
    /// `None` where only the full [`Group::hit`] can tell.
    #[inline]
    pub fn primitive_of(&self, ray: &Ray, member: Member, candidate: &Candidate) -> Option<(u32, [f64; 2])> {
        let (surface, tag) = self.entry(member);
        // The number `hit` gives.
        let (_, primitive) = tag.ids(candidate.primitive);
        match surface {
            Surface::Mesh(_) if !tag.objects_per_primitive => Some((primitive, candidate.barycentrics)),
            // A sphere has no barycentrics: (0, 0), as Embree reports for
            // its sphere points.
            Surface::Spheres(_) => Some((primitive, [0.0; 2])),
            // A plain polygon's (u, v) are its plane coordinates.
            Surface::Polygon(p) => p.plain_uv_at(ray, candidate.t).map(|uv| (primitive, [uv.x, uv.y])),
            _ => None,
        }
    }

    /// The surface and tag that [`Group::closest`] names.
    #[inline]
    pub fn entry(&self, member: Member) -> (&Surface, SurfaceTag) {
        match self.surfaces.get(member as usize) {
            Some(s) => (s, self.tags[member as usize]),
            None => {
                let (s, tag) = &self.unbounded[(u32::MAX - member) as usize];
                (s, *tag)
            }
        }
    }

    /// The full hit for a candidate of [`Group::closest`] (same ray), with
    /// its object, primitive, closedness and material (`Hit::material`).
    /// Material 0 (the default) means "none given", which an instance's
    /// own material fills.
    #[inline]
    pub fn hit(&self, ray: &Ray, member: Member, candidate: &Candidate) -> Option<Hit> {
        let (surface, tag) = self.entry(member);
        // The shape's hit is completed where it was built, the value
        // returned (no copy into a new one; see `Hit::material`).
        let mut found = match surface {
            Surface::Instance(instance) => instance.hit(ray, candidate),
            Surface::Quadrics(set) => set.hit_from(ray, candidate),
            _ => surface.hit_from(ray, candidate),
        };
        if let Some(h) = &mut found {
            // A quadric set's members keep their own numbers.
            (h.object, h.primitive) = match surface {
                Surface::Quadrics(set) => set.ids_of(candidate),
                _ => tag.ids(candidate.primitive),
            };
            match surface {
                Surface::Instance(_) => {
                    if h.material == 0 {
                        h.material = tag.material;
                    }
                }
                Surface::Mesh(mesh) => {
                    h.closed = mesh.closed();
                    h.material = mesh.material(candidate).unwrap_or(tag.material);
                }
                Surface::Quadrics(_) => {
                    h.closed = false;
                    h.material = tag.material;
                }
                _ => {
                    h.closed = surface.is_closed();
                    h.material = tag.material;
                }
            }
        }
        found
    }

    /// Whether anything lies along `ray` within its interval.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        if let Some(only) = self.only_surface() {
            return only.occluded(ray);
        }
        self.occluded_by_many(ray)
    }

    /// [`Group::occluded`] for a group of several surfaces (apart, as
    /// [`Group::closest_of_many`]).
    #[inline(never)]
    fn occluded_by_many(&self, ray: &Ray) -> bool {
        if self.unbounded.iter().any(|(s, _)| s.occluded(ray)) {
            return true;
        }
        let surfaces = &self.surfaces;
        if self.is_few() {
            return surfaces.iter().any(|s| s.occluded(ray));
        }
        let mut r = *ray;
        self.bvh.traverse(&mut r, true, |i, r| surfaces[i].occluded(r))
    }

    /// [`Group::occluded_cached`] with the bounded surfaces to test given
    /// by a light buffer cell instead of the BVH (see `accel::light_buffer`):
    /// `always`, then `listed` (nearest first) up to the first surface
    /// farther than `limit` from the light (at least the distance from the
    /// light to the ray's origin), each behind a test of its box (`bounds`,
    /// one per surface) against the segment. The same answer as the walk.
    #[inline]
    pub fn occluded_listed(
        &self,
        ray: &Ray,
        (always, listed): (&[u32], &[Listed]),
        bounds: &[Aabb],
        limit: f64,
        last: &mut Blocker,
    ) -> bool {
        self.occluded_remembering(ray, last, |tried, note| {
            let segment = RayBoxTest::new(ray);
            let near_enough = listed.iter().take_while(|e| f64::from(e.near) <= limit);
            always.iter().copied().chain(near_enough.map(|e| e.surface)).any(|i| {
                let i = i as usize;
                // SAFETY: the buffer lists only indices of these surfaces,
                // and `bounds` holds one box for each.
                let (s, b) = unsafe { (self.surfaces.get_unchecked(i), bounds.get_unchecked(i)) };
                i != tried && segment.entry(b, ray.t_max).is_some() && note.hit(i, s.occluded(ray))
            })
        })
    }

    /// The boxes of the bounded surfaces, in the order their indices name
    /// them (what a light buffer is built over), and their mean
    /// [`Surface::test_cost`]; nothing for a group of few surfaces.
    pub fn surface_bounds(&self) -> (Vec<Aabb>, f64) {
        if self.is_few() {
            return (Vec::new(), 0.0);
        }
        let cost = self.surfaces.iter().map(Surface::test_cost).sum::<f64>() / self.surfaces.len() as f64;
        (self.surfaces.iter().map(|s| s.bounds()).collect(), cost)
    }

    /// Like [`Group::occluded`], trying first the surface that blocked the
    /// previous shadow ray towards the same light (`last`, updated here):
    /// neighbouring pixels are usually shadowed by the same object
    /// (Haines and Greenberg's light buffer idea in its simplest form). A
    /// ray that nothing blocks clears it: the next is then most likely lit
    /// too, and would pay a test of the old blocker for nothing. A quadric
    /// set is kept: it gathers all the quadrics of a material, so the walk
    /// reaches it for nearly every ray anyway, and its noted member, tried
    /// first, most often blocks the next shadowed ray without the set's
    /// own walk (the quadrics scene 6 % faster).
    #[inline]
    pub fn occluded_cached(&self, ray: &Ray, last: &mut Blocker) -> bool {
        let surfaces = &self.surfaces;
        self.occluded_remembering(ray, last, |tried, note| {
            let mut test = |i: usize, r: &mut Ray| i != tried && note.hit(i, surfaces[i].occluded(r));
            // As in `occluded_by_many`: few surfaces are tested without a walk.
            if self.is_few() {
                (0..surfaces.len()).any(|i| test(i, &mut ray.clone()))
            } else {
                self.bvh.traverse(&mut ray.clone(), true, test)
            }
        })
    }

    /// The shadow cache around a search of the bounded surfaces: the
    /// cached surface first, then the unbounded ones, then `search(tried,
    /// note)`, which must skip surface `tried` (a miss costs no more than
    /// the walk would anyway, and a dear surface, e.g. an implicit one, is
    /// not tested twice) and pass each test's answer through `note(i,
    /// hit)`, which remembers a blocker. A set's blocking member is noted
    /// by the next ray's first test (`occluded_noting`), not here: the
    /// search's tests stay the plain ones. A lit ray forgets the blocker,
    /// unless it is a quadric set (see [`Group::occluded_cached`]).
    #[inline(always)]
    fn occluded_remembering(
        &self,
        ray: &Ray,
        last: &mut Blocker,
        search: impl FnOnce(usize, &mut BlockerNote) -> bool,
    ) -> bool {
        let surfaces = &self.surfaces;
        let tried = last.surface as usize;
        if let Some(s) = surfaces.get(tried) {
            if occluded_noting(s, ray, &mut last.member) {
                return true;
            }
        }
        if self.unbounded.iter().any(|(s, _)| s.occluded(ray)) {
            return true;
        }
        let blocked = search(tried, &mut BlockerNote { surfaces, last });
        if !blocked && !matches!(surfaces.get(tried), Some(Surface::Quadrics(_))) {
            // (See the doc: only a quadric set outlives a lit ray.)
            *last = Blocker::NONE;
        }
        blocked
    }

    /// Fraction of light that passes along the segment `ray`: 0 when an
    /// opaque surface blocks it, else the product of `transmit` over every
    /// interface it crosses (twice through a sphere: each surface is asked
    /// for its [`Shape::crossings`]), the same rule as for camera rays. One
    /// walk, in any order, stopping at the first opaque surface. Members
    /// with the default material take `fallback` (an instance's material).
    /// `last` is the opaque surface that blocked the previous such ray
    /// (tried first, and updated here), as in [`Group::occluded_cached`].
    #[inline]
    pub fn transmittance(&self, ray: &Ray, materials: &[Material], fallback: u32, last: &mut Blocker) -> f64 {
        let (surfaces, tags) = (&self.surfaces, &self.tags);
        let transmit = |m: u32| {
            let m = if m == 0 { fallback } else { m };
            materials[m as usize].transmit.min(1.0)
        };
        // As in `occluded_cached`, a cached blocker that missed is not
        // tested again (it is opaque, so it changes nothing it misses).
        let tried = last.surface as usize;
        if let Some(s) = surfaces.get(tried) {
            if occluded_noting(s, ray, &mut last.member) {
                return 0.0;
            }
        }
        let mut through = 1.0;
        for (s, tag) in &self.unbounded {
            through *= match s {
                Surface::Instance(instance) => {
                    instance.transmittance(ray, materials, effective(tag.material, fallback))
                }
                _ if s.occluded(ray) => transmit(tag.material),
                _ => 1.0,
            };
        }
        if through == 0.0 {
            return 0.0;
        }
        let mut r = *ray;
        let blocked = self.bvh.traverse(&mut r, true, |i, r| {
            if i == tried {
                return false;
            }
            match &surfaces[i] {
                Surface::Instance(instance) => {
                    through *= instance.transmittance(r, materials, effective(tags[i].material, fallback));
                    return through == 0.0;
                }
                Surface::Mesh(mesh) if mesh.has_triangle_materials() => {
                    // Each triangle's own material; never cached, since the
                    // mesh may be opaque in one place and clear in another.
                    through *= mesh.transmittance(r, |k| materials[k as usize].transmit.min(1.0));
                    return through == 0.0;
                }
                _ => {}
            }
            let t = transmit(tags[i].material);
            if t == 0.0 {
                let blocks = surfaces[i].occluded(r);
                if blocks && worth_caching(&surfaces[i]) {
                    // Only opaque surfaces are remembered: a cached
                    // transparent one would wrongly block the next ray.
                    *last = Blocker {
                        surface: i as u32,
                        member: u32::MAX,
                    };
                }
                return blocks;
            }
            through *= t.powi(surfaces[i].crossings(r) as i32);
            false
        });
        if blocked {
            0.0
        } else {
            // As in `occluded_cached`: a ray no opaque surface blocks clears it.
            *last = Blocker::NONE;
            through
        }
    }

    /// Number of surfaces, bounded and unbounded.
    pub fn surface_count(&self) -> usize {
        self.surfaces.len() + self.unbounded.len()
    }

    /// The triangles of the group's own meshes and the bytes those
    /// meshes hold with their BVHs (`Mesh::memory_bytes`; a mesh reached
    /// through an instance is not counted).
    pub fn mesh_memory(&self) -> (usize, usize) {
        let meshes = self.surfaces.iter().filter_map(|s| match s {
            Surface::Mesh(m) => Some(m),
            _ => None,
        });
        meshes.fold((0, 0), |(n, bytes), m| {
            (n + m.triangle_count(), bytes + m.memory_bytes())
        })
    }

    /// Number of unbounded surfaces (planes).
    pub fn unbounded_count(&self) -> usize {
        self.unbounded.len()
    }

    /// Number of BVH nodes.
    pub fn bvh_node_count(&self) -> usize {
        self.bvh.node_count()
    }

    /// Threads of the pool the BVH was built in.
    pub fn build_threads(&self) -> usize {
        self.bvh.build_threads()
    }

    /// Bounds of the bounded surfaces; infinite when there is an unbounded one.
    pub fn bounds(&self) -> Aabb {
        if self.unbounded.is_empty() {
            self.bvh.bounds()
        } else {
            Aabb::new(glam::DVec3::splat(f64::NEG_INFINITY), glam::DVec3::splat(f64::INFINITY))
        }
    }

    /// Bounds of the bounded surfaces only.
    pub fn bounded_bounds(&self) -> Aabb {
        self.bvh.bounds()
    }
}

/// Whether a surface that blocked a shadow ray is worth trying first for
/// the next: not a sphere set, whose test is a walk of its own BVH that a
/// ray it misses would then repeat (its blocker was one of its spheres). A
/// quadric set is, since it tries its blocking member first.
#[inline]
fn worth_caching(s: &Surface) -> bool {
    !matches!(s, Surface::Spheres(_))
}

/// Reorders `items` so that `items[k]` becomes the old `items[order[k]]`,
/// following the permutation's cycles with swaps.
fn permute<T>(items: &mut [T], mut order: Vec<u32>) {
    debug_assert_eq!(items.len(), order.len());
    for start in 0..order.len() {
        let mut k = start;
        while order[k] != u32::MAX {
            let from = order[k] as usize;
            order[k] = u32::MAX;
            if from == start {
                break;
            }
            items.swap(k, from);
            k = from;
        }
    }
}

/// `bounded` with the plain quadrics of each material that has at least
/// [`QUADRIC_SET_MIN`] of them gathered into one [`QuadricSet`], which
/// keeps each member's object and primitive numbers. The closest hit is
/// the same either way (up to exact ties in t).
fn gather_quadrics(bounded: Vec<(Surface, SurfaceTag)>) -> Vec<(Surface, SurfaceTag)> {
    let mut per_material: BTreeMap<u32, usize> = BTreeMap::new();
    for (s, tag) in &bounded {
        if matches!(s, Surface::Quadric(_)) {
            *per_material.entry(tag.material).or_default() += 1;
        }
    }
    if per_material.values().all(|&n| n < QUADRIC_SET_MIN) {
        return bounded;
    }
    let mut out = Vec::with_capacity(bounded.len());
    let mut sets: BTreeMap<u32, Vec<_>> = BTreeMap::new();
    for (s, tag) in bounded {
        match s {
            Surface::Quadric(q) if per_material[&tag.material] >= QUADRIC_SET_MIN => {
                sets.entry(tag.material).or_default().push((*q, tag.ids(0)));
            }
            s => out.push((s, tag)),
        }
    }
    for (material, members) in sets {
        let set = QuadricSet::new(members).expect("a set has members");
        let tag = SurfaceTag {
            object: 0,
            primitive: 0,
            material,
            objects_per_primitive: false,
        };
        out.push((Surface::Quadrics(Arc::new(set)), tag));
    }
    out
}

/// A member's material, or the enclosing instance's when it has none.
#[inline]
fn effective(material: u32, fallback: u32) -> u32 {
    if material == 0 {
        fallback
    } else {
        material
    }
}

#[cfg(test)]
mod tests {
    use crate::formats;
    use crate::geometry::Ray;
    use crate::math::Vec3;
    use crate::render::sampling::PixelRng;
    use std::path::Path;

    #[test]
    fn permuting_in_place_follows_every_cycle() {
        // Cycles of lengths 1, 2 and 4, and the identity and reversal.
        let orders: [&[u32]; 3] = [&[0, 2, 1, 4, 5, 6, 3], &[0, 1, 2], &[4, 3, 2, 1, 0]];
        for order in orders {
            let mut items: Vec<u32> = (10..10 + order.len() as u32).collect();
            super::permute(&mut items, order.to_vec());
            let want: Vec<u32> = order.iter().map(|&i| 10 + i).collect();
            assert_eq!(items, want);
        }
    }

    /// A floor polygon under a run of spheres (one sphere set), as
    /// balls.nff is: few surfaces, tested one after another. Some spheres
    /// sit on the floor.
    fn few() -> String {
        let mut nff = String::from(
            "v\nfrom 3 2 2\nat 0 0 0\nup 0 0 1\nangle 40\nhither 0.01\nresolution 32 32\n\
             l 4 3 2\nf 1 0.5 0.2 0.8 0 10 0 1\np 4\n5 5 -0.5\n-5 5 -0.5\n-5 -5 -0.5\n5 -5 -0.5\n",
        );
        for i in 0..40 {
            let a = i as f64 * 0.7;
            nff += &format!(
                "s {:.3} {:.3} {:.3} {:.3}\n",
                2.0 * a.cos(),
                2.0 * a.sin(),
                (i % 5) as f64 * 0.3 - 0.5,
                0.1 + 0.01 * (i % 7) as f64
            );
        }
        nff
    }

    fn rays(n: usize) -> Vec<Ray> {
        let mut rng = PixelRng::from_state(3);
        let mut u = move || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        (0..n)
            .map(|_| {
                let o = Vec3::new(u() * 8.0 - 4.0, u() * 8.0 - 4.0, u() * 3.0 - 0.4);
                let d = Vec3::new(u() - 0.5, u() - 0.5, u() - 0.5).normalize();
                Ray::new(o, d)
            })
            .collect()
    }

    #[test]
    fn few_surfaces_give_the_closest_hit_and_what_the_full_hit_says() {
        let loaded = formats::parse(few(), Path::new("few.nff")).unwrap();
        let scene = loaded.build().unwrap();
        let group = &scene.geometry;
        assert!(group.is_few(), "{} surfaces", group.surfaces.len());
        let (mut hits, mut floor, mut spheres) = (0, 0, 0);
        for ray in rays(20_000) {
            // Every surface on its own: the closest of them.
            let brute = group
                .surfaces
                .iter()
                .filter_map(|s| crate::shapes::Shape::intersect_t(s, &ray))
                .min_by(f64::total_cmp);
            let found = group.closest(&ray);
            assert_eq!(found.map(|c| c.t), brute);
            let occluded = group.occluded(&ray);
            assert_eq!(occluded, brute.is_some());
            let Some(h) = scene.intersect(&ray) else { continue };
            hits += 1;
            let (t, prim, uv) = scene.intersect_primitive(&ray).unwrap();
            assert_eq!((t, prim), (h.t, h.primitive));
            if h.object == 0 {
                // The polygon (the file's first object): its plane coordinates.
                floor += 1;
                assert_eq!(uv, [h.barycentrics.x, h.barycentrics.y]);
            } else {
                spheres += 1;
                assert_eq!(uv, [0.0; 2]);
            }
        }
        assert!(hits > 1000 && floor > 100 && spheres > 100, "{hits} {floor} {spheres}");
    }

    /// A bare mesh file takes the prepared query's mesh path, and its
    /// answers are the full hit's: distance, triangle number (the file's
    /// face order) and barycentrics.
    #[test]
    fn a_bare_mesh_answers_by_its_walk_alone() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/meshes/cube.obj");
        let scene = formats::read(&path).unwrap().build().unwrap();
        assert!(matches!(
            scene.primitive_query(),
            crate::scene::PrimitiveQuery::Mesh(..)
        ));
        let mut rng = PixelRng::from_state(8);
        let mut u = move || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let (mut hits, mut triangles) = (0, std::collections::BTreeSet::new());
        for i in 0..5_000 {
            let origin = Vec3::new(u() * 6.0 - 2.5, u() * 6.0 - 2.5, u() * 6.0 - 2.5);
            // Most rays aimed into the cube, some anywhere.
            let target = Vec3::new(u(), u(), u()) * if i % 4 == 0 { 5.0 } else { 1.0 };
            let ray = Ray::new(origin, (target - origin).normalize());
            let full = scene.intersect(&ray);
            let quick = scene.intersect_primitive(&ray);
            assert_eq!(quick.is_some(), full.is_some(), "{ray:?}");
            let (Some(h), Some((t, prim, b))) = (full, quick) else {
                continue;
            };
            assert_eq!((t, prim, b), (h.t, h.primitive, [h.barycentrics.x, h.barycentrics.y]));
            hits += 1;
            triangles.insert(prim);
        }
        assert!(
            hits > 2000 && triangles.len() == 12,
            "{hits} hits on {} triangles",
            triangles.len()
        );
    }

    /// Tori (three objects in five, so that the lights get buffers), boxes
    /// and cylinders on a floor under four lights (one among the objects,
    /// one far above, one level with them, one directional): shadow rays
    /// from the surfaces' hit points give the same answer through the
    /// light buffers as by the BVH walk, with the cache kept from ray to
    /// ray as the renderer keeps it.
    #[test]
    fn light_buffers_answer_as_the_walk_does() {
        let mut toml = String::from(
            "[camera]\neye = [0, 6, 12]\nlook_at = [0, 0, 0]\nfov = 50\n\
             [image]\nwidth = 8\nheight = 8\n\
             [[lights]]\ntype = \"point\"\nposition = [0.3, 0.8, 0.2]\n\
             [[lights]]\ntype = \"point\"\nposition = [5, 30, -4]\n\
             [[lights]]\ntype = \"point\"\nposition = [9, 0.5, 9]\n\
             [[lights]]\ntype = \"directional\"\ndirection = [-1, -2, -1]\n\
             [[objects]]\ntype = \"plane\"\npoint = [0, -1, 0]\nnormal = [0, 1, 0]\n",
        );
        let mut rng = PixelRng::from_state(21);
        let mut u = move |lo: f64, hi: f64| lo + (hi - lo) * rng.next_f64();
        for i in 0..120 {
            let (x, z, y) = (u(-6.0, 6.0), u(-6.0, 6.0), u(-0.8, 1.5));
            toml += &match i % 5 {
                0..=2 => format!(
                    "[[objects]]\ntype = \"torus\"\nmajor_radius = {:.3}\nminor_radius = {:.3}\n\
                     transform = [{{ rotate = {{ axis = [1, 0.3, 0], degrees = {:.1} }} }}, {{ translate = [{x:.3}, {y:.3}, {z:.3}] }}]\n",
                    u(0.2, 0.7),
                    u(0.05, 0.3),
                    u(0.0, 180.0)
                ),
                3 => format!(
                    "[[objects]]\ntype = \"box\"\nmin = [{x:.3}, {y:.3}, {z:.3}]\nmax = [{:.3}, {:.3}, {:.3}]\n",
                    x + u(0.05, 0.8),
                    y + u(0.05, 0.8),
                    z + u(0.05, 0.8)
                ),
                _ => format!(
                    "[[objects]]\ntype = \"cylinder\"\nbase = [{x:.3}, {y:.3}, {z:.3}]\napex = [{:.3}, {:.3}, {:.3}]\nradius = {:.3}\n",
                    x + u(-0.5, 0.5),
                    y + u(0.2, 1.5),
                    z + u(-0.5, 0.5),
                    u(0.05, 0.3)
                ),
            };
        }
        let scene = formats::parse(toml, Path::new("lb.toml")).unwrap().build().unwrap();
        assert_eq!(scene.light_buffer_memory().0, 3, "the point lights have buffers");
        let mut caches = vec![super::Blocker::NONE; scene.lights.len()];
        let (mut blocked, mut lit) = (0, 0);
        for ray in rays(40_000) {
            // From a point on a surface, spawned as a shadow ray is.
            let Some(start) = scene.intersect(&ray) else { continue };
            for (li, light) in scene.lights.iter().enumerate() {
                let (l, dist) = light.direction_from(start.point);
                let origin = start.spawn_origin(l);
                let offset = (origin - start.point).abs().element_sum();
                let shadow = Ray::segment(origin, l, dist - offset);
                let walk = scene.geometry.occluded(&shadow);
                let listed = scene.occluded_towards(li, &shadow, dist + offset, &mut caches[li]);
                assert_eq!(listed, walk, "light {li}, {shadow:?}");
                if walk {
                    blocked += 1;
                } else {
                    lit += 1;
                }
            }
        }
        assert!(blocked > 5000 && lit > 5000, "{blocked} {lit}");
    }
}
