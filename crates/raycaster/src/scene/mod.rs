//! The render-ready scene: flat arrays of surfaces with a BVH, materials,
//! lights and camera. The integrator asks it two questions, [`Scene::intersect`]
//! and [`Scene::occluded`].

pub mod build;
pub mod description;

pub use build::BuildError;
pub use description::SceneDescription;

use crate::accel::Bvh;
use crate::camera::Camera;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::Color;
use crate::shading::{Light, Material};
use crate::shapes::{Shape, Surface};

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
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<(Hit, u32)> {
        let mut r = *ray;
        let mut best: Option<(Hit, SurfaceTag)> = None;
        for (s, tag) in &self.unbounded {
            if let Some(h) = s.intersect(&r) {
                r.t_max = h.t;
                best = Some((h, *tag));
            }
        }
        let (surfaces, tags) = (&self.surfaces, &self.tags);
        self.bvh.traverse(&mut r, false, |i, r| match surfaces[i].intersect(r) {
            Some(h) => {
                r.t_max = h.t;
                best = Some((h, tags[i]));
                true
            }
            None => false,
        });
        best.map(|(mut h, tag)| {
            h.object = tag.object;
            h.primitive = tag.primitive;
            (h, tag.material)
        })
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
