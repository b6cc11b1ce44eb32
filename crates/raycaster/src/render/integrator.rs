//! What one ray sees: the closest hit, shaded with Phong illumination from
//! every light (with shadow rays), plus mirror reflection and refraction
//! while the ray depth allows (Whitted 1980).
//!
//! Conventions:
//! - The eye ray has depth 1; secondary rays are spawned while
//!   `depth < max_depth`, so `max_depth = 1` is pure ray casting.
//! - The ray tree is bounded twice over: a branch whose weight (the product
//!   of the `reflect`/`transmit` factors along its path) falls below
//!   [`MIN_PATH_WEIGHT`] is not traced, and no camera ray spawns more than
//!   [`MAX_SECONDARY_RAYS`] secondary rays: at each hit the budget left is
//!   shared between its two branches in proportion to their weights.
//! - Every surface is two-sided (pbrt-v4's convention): the geometric normal
//!   is turned to face the incoming ray, and the shading normal is then put
//!   in the same hemisphere as the geometric one. The shading normal lights
//!   the point; the geometric one decides the side, the shadow test and the
//!   ray offsets. Whether a refracted ray enters or leaves a solid is decided
//!   by the shape's outward geometric normal (it enters when it meets it
//!   head-on).
//! - Media nest: each ray path carries a small stack of the transparent
//!   materials it is inside ([`MediumStack`]), and the relative index at an
//!   interface is taken from it, so glass in glass of the same `ior` does not
//!   refract and water in a glass bends by 1.5/1.33. Outside everything the
//!   index is 1. Only closed surfaces (solids, meshes) are entered and left;
//!   a sheet bends the ray against the medium around it.
//! - Shadow rays pass through transparent surfaces: every interface between
//!   the point and the light multiplies the light by its material's
//!   `transmit` — the same rule as for camera rays, so with `ior = 1` a
//!   clear sphere darkens its shadow exactly as much as what is seen through
//!   it. Shadow rays are not refracted.
//! - Total internal reflection sends the transmitted weight along the mirror
//!   ray.
//! - Secondary rays start at [`Hit::spawn_origin`], the hit point moved by
//!   its error bound along the geometric normal: no self-intersection at
//!   any scene scale and no fixed epsilon.

use crate::geometry::{Hit, Ray};
use crate::math::{Color, Vec3};
use crate::scene::{Blocker, Scene};
use crate::shading::phong;

/// Branches whose weight falls below this are not traced: 1/512 of one
/// step of an 8-bit display value (1/255), for a unit radiance. Cut branches
/// together change a pixel by far less than one 8-bit level unless hundreds
/// of them are cut under one pixel, and then the ray budget caps the work.
pub const MIN_PATH_WEIGHT: f64 = 1.0 / (255.0 * 512.0);

/// Most secondary (reflection and refraction) rays one camera ray may
/// spawn, however deep and wide its ray tree: no scene can hang the renderer.
pub const MAX_SECONDARY_RAYS: u32 = 1024;

/// How many nested transparent media a ray path keeps track of.
pub const MAX_NESTED_MEDIA: usize = 8;

/// Rays cast, by kind (counted per tile, summed at the end).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCounts {
    /// Camera rays.
    pub primary: u64,
    /// Shadow rays.
    pub shadow: u64,
    /// Reflection and refraction rays.
    pub secondary: u64,
}

impl RayCounts {
    /// All rays.
    pub fn total(&self) -> u64 {
        self.primary + self.shadow + self.secondary
    }

    /// Adds `o` to these counts.
    pub fn add(&mut self, o: &RayCounts) {
        self.primary += o.primary;
        self.shadow += o.shadow;
        self.secondary += o.secondary;
    }
}

/// Ray depths with a shadow cache of their own (deeper ones share the
/// last): a mirror's shadow rays interleave with the eye rays' and would
/// evict each other's blockers from one cache per light (counted at 512²:
/// 14 % more cache hits on the tori scene, 7 % on the quadrics).
const CACHED_DEPTHS: usize = 4;

/// Per-thread state of the integrator: ray counts, the secondary-ray budget
/// of the current camera ray and, per light and ray depth, the surface that
/// blocked the last shadow ray (see [`Scene::occluded_cached`]).
#[derive(Clone, Debug)]
pub struct TraceContext {
    /// Rays cast so far.
    pub counts: RayCounts,
    shadow_cache: Vec<Blocker>,
    rays_left: u32,
}

impl TraceContext {
    /// A fresh context for `scene`.
    pub fn new(scene: &Scene) -> Self {
        Self {
            counts: RayCounts::default(),
            shadow_cache: vec![Blocker::NONE; scene.lights.len() * CACHED_DEPTHS],
            rays_left: MAX_SECONDARY_RAYS,
        }
    }
}

/// The transparent materials a ray path is inside, innermost last: a
/// fixed-size array (no allocation), copied into each refracted branch.
///
/// A medium is named by its material, so the faces of one closed solid made
/// of separate surfaces (an NFF polyhedron, a mesh) are one medium, and so
/// are two touching solids of the same glass. Entering pushes the material;
/// leaving removes its innermost entry. Beyond [`MAX_NESTED_MEDIA`] levels
/// further media are not recorded (leaving one then counts as leaving into
/// the medium around it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MediumStack {
    len: u8,
    materials: [u32; MAX_NESTED_MEDIA],
}

impl Default for MediumStack {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl MediumStack {
    /// Outside every solid.
    pub const EMPTY: Self = Self {
        len: 0,
        materials: [0; MAX_NESTED_MEDIA],
    };

    fn entries(&self) -> &[u32] {
        &self.materials[..self.len as usize]
    }

    /// The material of the innermost medium, if any.
    pub fn innermost(&self) -> Option<u32> {
        self.entries().last().copied()
    }

    /// The stack after entering `material`.
    pub fn entered(mut self, material: u32) -> Self {
        if (self.len as usize) < MAX_NESTED_MEDIA {
            self.materials[self.len as usize] = material;
            self.len += 1;
        }
        self
    }

    /// The stack after leaving `material` (its innermost entry removed), and
    /// whether it was the innermost medium.
    pub fn left(mut self, material: u32) -> (Self, bool) {
        match self.entries().iter().rposition(|&m| m == material) {
            Some(i) => {
                let innermost = i + 1 == self.len as usize;
                self.materials.copy_within(i + 1..self.len as usize, i);
                self.len -= 1;
                // Unused slots stay zero, so equal stacks compare equal.
                self.materials[self.len as usize] = 0;
                (self, innermost)
            }
            None => (self, false),
        }
    }

    /// The relative index n_from / n_to at an interface of `material`
    /// (index `ior`) that the ray `entering`s or leaves, and the media of
    /// the refracted ray. `ior_of` gives a material's index.
    pub fn interface(&self, material: u32, ior: f64, entering: bool, ior_of: impl Fn(u32) -> f64) -> (f64, Self) {
        let around = |s: &Self| s.innermost().map_or(1.0, &ior_of);
        if entering {
            (around(self) / ior, self.entered(material))
        } else {
            let (inside, was_innermost) = self.left(material);
            if was_innermost || self.entries().len() == inside.entries().len() {
                // Leaving the medium the ray is in (or one it was never
                // recorded in): into the medium around it.
                (ior / around(&inside), inside)
            } else {
                // Leaving an outer medium while inside an inner one: the ray
                // stays in the inner medium, so this is no optical interface.
                (1.0, inside)
            }
        }
    }

    /// The relative index at a sheet of index `ior` (a surface that bounds
    /// no solid: a triangle, polygon, plane, open tube or open mesh): it
    /// bends the ray against the medium around it, and the ray stays in
    /// that medium.
    pub fn sheet(&self, ior: f64, entering: bool, ior_of: impl Fn(u32) -> f64) -> f64 {
        let around = self.innermost().map_or(1.0, ior_of);
        if entering {
            around / ior
        } else {
            ior / around
        }
    }
}

/// Where a ray path stands: its depth, its weight (the product of the
/// `reflect`/`transmit` factors so far) and the media it is inside.
#[derive(Clone, Copy, Debug)]
struct PathState {
    depth: u32,
    weight: f64,
    media: MediumStack,
}

/// The colour seen along a camera ray. Returns the first hit as well, for
/// the AOVs.
pub fn trace_primary(scene: &Scene, ray: &Ray, ctx: &mut TraceContext) -> (Color, Option<Hit>) {
    ctx.counts.primary += 1;
    ctx.rays_left = MAX_SECONDARY_RAYS;
    let path = PathState {
        depth: 1,
        weight: 1.0,
        media: MediumStack::EMPTY,
    };
    match scene.intersect(ray) {
        None => (scene.settings.background, None),
        Some(hit) => (shade(scene, ray, &hit, path, ctx), Some(hit)),
    }
}

/// The colour seen along a secondary ray.
fn trace(scene: &Scene, ray: &Ray, path: PathState, ctx: &mut TraceContext) -> Color {
    ctx.counts.secondary += 1;
    // Borrowed where the scene built it (see `Hit::material`).
    match &scene.intersect(ray) {
        None => scene.settings.background,
        Some(hit) => shade(scene, ray, hit, path, ctx),
    }
}

/// Mirror direction of `d` about unit normal `n`.
#[inline]
fn reflect(d: Vec3, n: Vec3) -> Vec3 {
    d - 2.0 * d.dot(n) * n
}

/// Snell's law: refraction of unit `d` through unit `n` (facing against `d`)
/// with relative index `eta` = n_from / n_to; `None` on total internal
/// reflection.
#[inline]
fn refract(d: Vec3, n: Vec3, eta: f64) -> Option<Vec3> {
    if eta == 1.0 {
        // Exactly straight through: an index-matched object is invisible.
        return Some(d);
    }
    let cos_i = -d.dot(n);
    let k = 1.0 - eta * eta * (1.0 - cos_i * cos_i);
    (k >= 0.0).then(|| (eta * d + (eta * cos_i - k.sqrt()) * n).normalize())
}

/// The normals of `hit` as the integrator uses them, for a ray along `d`:
/// the geometric normal turned to the ray's side, and the shading normal in
/// the same hemisphere as it (pbrt-v4's convention). Turning the shading
/// normal by the ray instead would put it below the surface wherever an
/// interpolated normal leans away from a viewer the surface faces.
#[inline]
pub fn oriented_normals(hit: &Hit, d: Vec3) -> (Vec3, Vec3) {
    let ng = if hit.geometric_normal.dot(d) < 0.0 {
        hit.geometric_normal
    } else {
        -hit.geometric_normal
    };
    let ns = if hit.shading_normal.dot(ng) < 0.0 {
        -hit.shading_normal
    } else {
        hit.shading_normal
    };
    (ng, ns)
}

fn shade(scene: &Scene, ray: &Ray, hit: &Hit, path: PathState, ctx: &mut TraceContext) -> Color {
    let material = hit.material;
    let m = &scene.materials[material as usize];
    let s = &scene.settings;
    let d = ray.dir;
    let entering = hit.geometric_normal.dot(d) < 0.0;
    let (ng, ns) = oriented_normals(hit, d);
    let base = hit.vertex_color.unwrap_or_else(|| m.texture.color(hit.uv, m.color));
    let view = -d;

    let mut color = phong::ambient(s.ambient, m, base);
    if m.diffuse > 0.0 || m.specular > 0.0 {
        for (li, light) in scene.lights.iter().enumerate() {
            let (l, dist) = light.direction_from(hit.point);
            // A light behind the surface (geometrically) casts no shadow ray.
            // Written so that a NaN direction (a point light exactly at the
            // hit point) also skips the light.
            if !(ng.dot(l) > 0.0 && ns.dot(l) > 0.0) {
                continue;
            }
            let visibility = if s.shadows {
                ctx.counts.shadow += 1;
                let depth = (path.depth as usize - 1).min(CACHED_DEPTHS - 1);
                let cache = &mut ctx.shadow_cache[li * CACHED_DEPTHS + depth];
                light_visibility(scene, li, hit, l, dist, cache)
            } else {
                1.0
            };
            if visibility > 0.0 {
                color += visibility * phong::direct(m, base, light.radiance(), ns, l, view);
            }
        }
    }

    if path.depth >= s.max_depth {
        return color;
    }
    // The two branches: (weight, direction, media of the new ray).
    let mut mirror_weight = m.reflect;
    let mut refracted = None;
    if m.transmit > 0.0 {
        let materials = &scene.materials;
        let ior_of = |k: u32| materials[k as usize].ior;
        let (eta, media) = if hit.closed {
            path.media.interface(material, m.ior, entering, ior_of)
        } else {
            (path.media.sheet(m.ior, entering, ior_of), path.media)
        };
        // Refract about the shading normal when it faces the ray (total
        // internal reflection about it stands); about the true normal when
        // it does not, or when the refracted ray would leave on the viewer's
        // side.
        let dir = if ns.dot(d) < 0.0 {
            match refract(d, ns, eta) {
                Some(t) if t.dot(ng) < 0.0 => Some(t),
                Some(_) => refract(d, ng, eta),
                None => None,
            }
        } else {
            refract(d, ng, eta)
        };
        match dir {
            Some(t) => refracted = Some((m.transmit, t, media)),
            None => mirror_weight += m.transmit,
        }
    }
    let mirrored = (mirror_weight > 0.0).then(|| {
        // Mirror about the shading normal unless that would send the ray
        // into the surface; then about the true normal.
        let mut r = reflect(d, ns);
        if r.dot(ng) <= 0.0 {
            r = reflect(d, ng);
        }
        (mirror_weight, r, path.media)
    });
    // The heavier branch first: it takes the larger share of the budget
    // before the lighter one.
    let mut branches = [refracted, mirrored];
    if let [Some(a), Some(b)] = branches {
        if b.0 > a.0 {
            branches.swap(0, 1);
        }
    }
    // The budget left is shared between the branches in proportion to
    // their weights (what one leaves unused goes on to the next), so a deep
    // first branch cannot starve a heavy sibling.
    let traced = branches.map(|b| b.filter(|&(factor, _, _)| path.weight * factor >= MIN_PATH_WEIGHT));
    let mut weight_left: f64 = traced.iter().flatten().map(|b| b.0).sum();
    let mut budget = ctx.rays_left;
    for (factor, dir, media) in traced.into_iter().flatten() {
        if budget == 0 {
            break;
        }
        let share = ((budget as f64 * factor / weight_left).ceil() as u32).clamp(1, budget);
        weight_left -= factor;
        ctx.rays_left = share - 1;
        let next = PathState {
            depth: path.depth + 1,
            weight: path.weight * factor,
            media,
        };
        let r = Ray::new(hit.spawn_origin(dir), dir);
        color += factor * trace(scene, &r, next, ctx);
        budget = budget - share + ctx.rays_left;
    }
    ctx.rays_left = budget;
    color
}

/// Fraction of the light arriving along `l` from distance `dist`: 0 behind
/// an opaque surface, the product of `transmit` over the transparent
/// interfaces crossed. Inlined into `shade`: called, it read `l` back
/// from the stack with loads that straddled the stores that wrote it (no
/// store-to-load forwarding), a stall per shadow ray that took 2–3 % of
/// the quadrics scene's time.
#[inline(always)]
fn light_visibility(scene: &Scene, light: usize, hit: &Hit, l: Vec3, dist: f64, last_blocker: &mut Blocker) -> f64 {
    let origin = hit.spawn_origin(l);
    // Shorten the segment by the offset so it never reaches past the light,
    // by the offset's L1 length: at least its Euclidean length, with no
    // square root on the way to the walk.
    let offset = (origin - hit.point).abs().element_sum();
    let t_max = dist - offset;
    let ray = Ray::segment(origin, l, t_max);
    if scene.has_transmissive() {
        scene.transmittance(&ray, last_blocker)
    } else if scene.occluded_towards(light, &ray, dist + offset, last_blocker) {
        0.0
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec2;

    #[test]
    fn refraction_obeys_snell_and_total_internal_reflection() {
        let n = Vec3::Z;
        let d = Vec3::new(0.5f64.sqrt(), 0.0, -0.5f64.sqrt());
        let t = refract(d, n, 1.0 / 1.5).unwrap();
        let sin_i = d.x;
        let sin_t = t.x;
        assert!((sin_i - 1.5 * sin_t).abs() < 1e-12);
        assert!(t.z < 0.0);
        // From glass to air at 45° (critical angle 41.8°): reflects.
        assert!(refract(d, n, 1.5).is_none());
        assert_eq!(refract(d, n, 1.0), Some(d));
    }

    #[test]
    fn mirror_reflection() {
        assert_eq!(reflect(Vec3::new(1.0, -1.0, 0.0), Vec3::Y), Vec3::new(1.0, 1.0, 0.0));
    }

    /// Materials 1 (glass, 1.5), 2 (water, 1.33), 3 (another glass, 1.5).
    fn ior_of(k: u32) -> f64 {
        [1.0, 1.5, 1.33, 1.5][k as usize]
    }

    #[test]
    fn nested_media_take_eta_from_the_stack() {
        let air = MediumStack::EMPTY;
        // Air → glass → water → glass → air.
        let (eta, in_glass) = air.interface(1, 1.5, true, ior_of);
        assert_eq!(eta, 1.0 / 1.5);
        let (eta, in_water) = in_glass.interface(2, 1.33, true, ior_of);
        assert_eq!(eta, 1.5 / 1.33);
        let (eta, back) = in_water.interface(2, 1.33, false, ior_of);
        assert_eq!((eta, back), (1.33 / 1.5, in_glass));
        let (eta, out) = back.interface(1, 1.5, false, ior_of);
        assert_eq!((eta, out), (1.5, air));
        // Glass in the same glass: no interface either way.
        let (eta, twice) = in_glass.interface(1, 1.5, true, ior_of);
        assert_eq!(eta, 1.0);
        assert_eq!(twice.interface(1, 1.5, false, ior_of), (1.0, in_glass));
        // Leaving a medium never entered (an open surface, a camera inside
        // glass): into the medium around, as before.
        assert_eq!(air.interface(3, 1.5, false, ior_of), (1.5, air));
        // Leaving the outer of two overlapping media while inside the inner
        // one: the ray stays in the inner one.
        let both = in_glass.entered(2);
        let (eta, only_water) = both.interface(1, 1.5, false, ior_of);
        assert_eq!((eta, only_water), (1.0, air.entered(2)));
        // A sheet bends against the medium around it, in water as in air.
        assert_eq!(air.sheet(1.5, true, ior_of), 1.0 / 1.5);
        assert_eq!(in_water.sheet(1.5, false, ior_of), 1.5 / 1.33);
    }

    #[test]
    fn medium_stack_is_bounded() {
        let mut s = MediumStack::EMPTY;
        for k in 0..20 {
            s = s.entered(k);
        }
        assert_eq!(s.entries().len(), MAX_NESTED_MEDIA);
        assert_eq!(s.innermost(), Some(MAX_NESTED_MEDIA as u32 - 1));
    }

    #[test]
    fn shading_normal_joins_the_geometric_normals_side() {
        let mut hit = Hit::new(1.0, Vec3::ZERO, 0.0, Vec3::Z, Vec2::ZERO);
        // Seen from the front at a grazing angle; the shading normal leans
        // away from the viewer but stays above the surface.
        let d = Vec3::new(1.0, 0.0, -0.05).normalize();
        hit.shading_normal = Vec3::new(0.3, 0.0, 1.0).normalize();
        assert!(hit.shading_normal.dot(d) > 0.0);
        let (ng, ns) = oriented_normals(&hit, d);
        assert_eq!((ng, ns), (Vec3::Z, hit.shading_normal));
        // Seen from the back: both flip.
        let (ng, ns) = oriented_normals(&hit, -d);
        assert_eq!((ng, ns), (-Vec3::Z, -hit.shading_normal));
        // A shading normal that disagrees with the winding is turned over.
        hit.shading_normal = -hit.shading_normal;
        assert_eq!(oriented_normals(&hit, d).1, -hit.shading_normal);
    }
}
