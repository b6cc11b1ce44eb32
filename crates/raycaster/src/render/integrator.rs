//! What one ray sees: the closest hit, shaded with Phong illumination from
//! every light (with shadow rays), plus mirror reflection and refraction
//! while the ray depth allows (Whitted 1980).
//!
//! Conventions:
//! - The eye ray has depth 1; secondary rays are spawned while
//!   `depth < max_depth`, so `max_depth = 1` is pure ray casting.
//! - Every surface is two-sided: normals are turned to face the incoming
//!   ray. The geometric normal decides the side (and whether a refracted
//!   ray enters or leaves a solid: it enters when it meets the outward
//!   normal head-on); the shading normal is turned to the same side.
//! - No shadow ray is cast towards a light behind the surface.
//! - Shadow rays pass through transparent surfaces: each surface between
//!   the point and the light multiplies the light by its material's
//!   `transmit`, once per surface (no refraction of the shadow ray, no
//!   colour filtering), so glass casts a lighter shadow than stone.
//! - Refraction assumes the medium outside every solid has index 1. Total
//!   internal reflection sends the transmitted weight along the mirror ray.
//! - Secondary rays start at [`Hit::spawn_origin`], the hit point moved by
//!   its error bound along the geometric normal: no self-intersection at
//!   any scene scale and no fixed epsilon.

use crate::geometry::{Hit, Ray};
use crate::math::{Color, Vec3};
use crate::scene::Scene;
use crate::shading::phong;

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

/// Per-thread state of the integrator: ray counts and, per light, the
/// surface that blocked the last shadow ray (see [`Scene::occluded_cached`]).
#[derive(Clone, Debug)]
pub struct TraceContext {
    /// Rays cast so far.
    pub counts: RayCounts,
    shadow_cache: Vec<u32>,
}

impl TraceContext {
    /// A fresh context for `scene`.
    pub fn new(scene: &Scene) -> Self {
        Self {
            counts: RayCounts::default(),
            shadow_cache: vec![u32::MAX; scene.lights.len()],
        }
    }
}

/// The colour seen along a camera ray. Returns the first hit as well, for
/// the AOVs.
pub fn trace_primary(scene: &Scene, ray: &Ray, ctx: &mut TraceContext) -> (Color, Option<Hit>) {
    ctx.counts.primary += 1;
    match scene.intersect(ray) {
        None => (scene.settings.background, None),
        Some((hit, material)) => (shade(scene, ray, &hit, material, 1, ctx), Some(hit)),
    }
}

/// The colour seen along a secondary ray of depth `depth`.
fn trace(scene: &Scene, ray: &Ray, depth: u32, ctx: &mut TraceContext) -> Color {
    ctx.counts.secondary += 1;
    match scene.intersect(ray) {
        None => scene.settings.background,
        Some((hit, material)) => shade(scene, ray, &hit, material, depth, ctx),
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

fn shade(scene: &Scene, ray: &Ray, hit: &Hit, material: u32, depth: u32, ctx: &mut TraceContext) -> Color {
    let m = &scene.materials[material as usize];
    let s = &scene.settings;
    let d = ray.dir;
    // Turn the normals to the side the ray comes from.
    let entering = hit.geometric_normal.dot(d) < 0.0;
    let ng = if entering {
        hit.geometric_normal
    } else {
        -hit.geometric_normal
    };
    let ns = if hit.shading_normal.dot(d) > 0.0 {
        -hit.shading_normal
    } else {
        hit.shading_normal
    };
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
                light_visibility(scene, hit, l, dist, &mut ctx.shadow_cache[li])
            } else {
                1.0
            };
            if visibility > 0.0 {
                color += visibility * phong::direct(m, base, light.radiance(), ns, l, view);
            }
        }
    }

    if depth < s.max_depth {
        let mut mirror_weight = m.reflect;
        if m.transmit > 0.0 {
            let eta = if entering { 1.0 / m.ior } else { m.ior };
            match refract(d, ng, eta) {
                Some(t) => {
                    let r = Ray::new(hit.spawn_origin(t), t);
                    color += m.transmit * trace(scene, &r, depth + 1, ctx);
                }
                None => mirror_weight += m.transmit,
            }
        }
        if mirror_weight > 0.0 {
            // Mirror about the shading normal unless that would send the
            // ray into the surface; then about the true normal.
            let mut r = reflect(d, ns);
            if r.dot(ng) <= 0.0 {
                r = reflect(d, ng);
            }
            let ray = Ray::new(hit.spawn_origin(r), r);
            color += mirror_weight * trace(scene, &ray, depth + 1, ctx);
        }
    }
    color
}

/// Fraction of the light arriving along `l` from distance `dist`: 0 behind
/// an opaque surface, the product of `transmit` over transparent ones.
fn light_visibility(scene: &Scene, hit: &Hit, l: Vec3, dist: f64, last_blocker: &mut u32) -> f64 {
    let origin = hit.spawn_origin(l);
    // Shorten the segment by the offset so it never reaches past the light.
    let t_max = dist - (origin - hit.point).length();
    let ray = Ray::segment(origin, l, t_max);
    if scene.has_transmissive() {
        scene.transmittance(&ray, last_blocker)
    } else if scene.occluded_cached(&ray, last_blocker) {
        0.0
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
