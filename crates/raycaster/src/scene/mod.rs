//! The render-ready scene: flat arrays of surfaces with a BVH, materials,
//! lights and camera. The integrator asks it two questions, [`Scene::intersect`]
//! and [`Scene::occluded`].

pub mod build;
pub mod description;
pub mod mesh_build;

pub use build::BuildError;
pub use description::SceneDescription;

use crate::accel::Bvh;
use crate::camera::Camera;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::Color;
use crate::shading::{Light, Material};
use crate::shapes::{Candidate, Shape, Surface};

/// Which object, primitive and material a surface belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SurfaceTag {
    /// Index of the object in the scene description.
    pub object: u32,
    /// Index of the primitive within the object.
    pub primitive: u32,
    /// Index into [`Scene::materials`].
    pub material: u32,
}

/// Image and integrator settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Rays per pixel.
    pub samples: u32,
    /// Colour of rays that hit nothing.
    pub background: Color,
    /// Global ambient light.
    pub ambient: Color,
    /// Whether lights cast shadows.
    pub shadows: bool,
    /// Ray depth (1 = ray casting).
    pub max_depth: u32,
}

/// A scene ready to render.
#[derive(Debug)]
pub struct Scene {
    /// The camera.
    pub camera: Camera,
    /// Image and integrator settings.
    pub settings: RenderSettings,
    /// Materials; index 0 is the default material.
    pub materials: Vec<Material>,
    /// Lights.
    pub lights: Vec<Light>,
    /// Bounded surfaces in BVH order.
    surfaces: Vec<Surface>,
    tags: Vec<SurfaceTag>,
    bvh: Bvh,
    /// Infinite surfaces (planes), tested by every ray.
    unbounded: Vec<(Surface, SurfaceTag)>,
    /// Whether any material transmits light (shadow rays must then look
    /// past the first blocker).
    has_transmissive: bool,
    /// Per-object type names, for `info`.
    pub object_types: Vec<&'static str>,
}

impl Scene {
    /// The closest hit along `ray`, with its object, primitive and material.
    ///
    /// The BVH walk keeps only a [`Candidate`] (distance, primitive,
    /// barycentrics); the full [`Hit`] (normal, (u, v), ...) is built once,
    /// for the winner.
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<(Hit, u32)> {
        let (best, candidate) = self.closest(ray)?;
        let (surface, tag) = self.entry(best);
        let mut h = surface.hit_from(ray, &candidate)?;
        h.closed = surface.is_closed();
        h.object = tag.object;
        h.primitive = tag.primitive + candidate.primitive;
        let material = match surface {
            Surface::Mesh(m) => m.material(&candidate).unwrap_or(tag.material),
            _ => tag.material,
        };
        Some((h, material))
    }

    /// The surface of the closest hit along `ray` (an index into `surfaces`,
    /// or `usize::MAX - i` for `unbounded[i]`) and its candidate.
    #[inline]
    fn closest(&self, ray: &Ray) -> Option<(usize, Candidate)> {
        let mut r = *ray;
        let mut best: Option<(usize, Candidate)> = None;
        for (i, (s, _)) in self.unbounded.iter().enumerate() {
            if let Some(c) = s.intersect_candidate(&r) {
                r.t_max = c.t;
                best = Some((usize::MAX - i, c));
            }
        }
        let surfaces = &self.surfaces;
        self.bvh
            .traverse(&mut r, false, |i, r| match surfaces[i].intersect_candidate(r) {
                Some(c) => {
                    r.t_max = c.t;
                    best = Some((i, c));
                    true
                }
                None => false,
            });
        best
    }

    /// The surface and tag that [`Scene::closest`] names.
    #[inline]
    fn entry(&self, best: usize) -> (&Surface, SurfaceTag) {
        if best < self.surfaces.len() {
            (&self.surfaces[best], self.tags[best])
        } else {
            let (s, tag) = &self.unbounded[usize::MAX - best];
            (s, *tag)
        }
    }

    /// Whether anything lies along `ray` within its interval.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        if self.unbounded.iter().any(|(s, _)| s.occluded(ray)) {
            return true;
        }
        let surfaces = &self.surfaces;
        let mut r = *ray;
        self.bvh.traverse(&mut r, true, |i, r| surfaces[i].occluded(r))
    }

    /// Like [`Scene::occluded`], trying first the surface that blocked the
    /// previous shadow ray towards the same light (`last`, updated here):
    /// neighbouring pixels are usually shadowed by the same object
    /// (Haines and Greenberg's light buffer idea in its simplest form).
    #[inline]
    pub fn occluded_cached(&self, ray: &Ray, last: &mut u32) -> bool {
        let surfaces = &self.surfaces;
        if let Some(s) = surfaces.get(*last as usize) {
            if s.occluded(ray) {
                return true;
            }
        }
        if self.unbounded.iter().any(|(s, _)| s.occluded(ray)) {
            return true;
        }
        let mut r = *ray;
        self.bvh.traverse(&mut r, true, |i, r| {
            let hit = surfaces[i].occluded(r);
            if hit {
                *last = i as u32;
            }
            hit
        })
    }

    /// Fraction of light that passes along the segment `ray`: 0 when an
    /// opaque surface blocks it, else the product of `transmit` over every
    /// interface it crosses (twice through a sphere: each surface is asked
    /// for its [`Shape::crossings`]), the same rule as for camera rays. One
    /// walk, in any order, stopping at the first opaque surface. `last` is
    /// the opaque surface that blocked the previous such ray (tried first,
    /// and updated here), as in [`Scene::occluded_cached`].
    #[inline]
    pub fn transmittance(&self, ray: &Ray, last: &mut u32) -> f64 {
        let materials = &self.materials;
        let (surfaces, tags) = (&self.surfaces, &self.tags);
        if let Some(s) = surfaces.get(*last as usize) {
            if s.occluded(ray) {
                return 0.0;
            }
        }
        let mut through = 1.0;
        for (s, tag) in &self.unbounded {
            if s.occluded(ray) {
                through *= materials[tag.material as usize].transmit.min(1.0);
            }
        }
        if through == 0.0 {
            return 0.0;
        }
        let mut r = *ray;
        let blocked = self.bvh.traverse(&mut r, true, |i, r| {
            if let Surface::Mesh(mesh) = &surfaces[i] {
                if mesh.has_triangle_materials() {
                    // Each triangle's own material; never cached, since the
                    // mesh may be opaque in one place and clear in another.
                    through *= mesh.transmittance(r, |k| materials[k as usize].transmit.min(1.0));
                    return through == 0.0;
                }
            }
            let t = materials[tags[i].material as usize].transmit.min(1.0);
            if t == 0.0 {
                let blocks = surfaces[i].occluded(r);
                if blocks {
                    // Only opaque surfaces are remembered: a cached
                    // transparent one would wrongly block the next ray.
                    *last = i as u32;
                }
                return blocks;
            }
            through *= t.powi(surfaces[i].crossings(r) as i32);
            false
        });
        if blocked {
            0.0
        } else {
            through
        }
    }

    /// Whether any material transmits light.
    pub fn has_transmissive(&self) -> bool {
        self.has_transmissive
    }

    /// Number of surfaces (primitives) in the scene.
    pub fn surface_count(&self) -> usize {
        self.surfaces.len() + self.unbounded.len()
    }

    /// Number of BVH nodes.
    pub fn bvh_node_count(&self) -> usize {
        self.bvh.node_count()
    }

    /// Bounds of the bounded surfaces (planes excluded).
    pub fn bounds(&self) -> Aabb {
        self.bvh.bounds()
    }

    /// Number of unbounded surfaces (planes).
    pub fn unbounded_count(&self) -> usize {
        self.unbounded.len()
    }
}
