//! The render-ready scene: flat arrays of surfaces with a BVH, materials,
//! lights and camera. The integrator asks it two questions, [`Scene::intersect`]
//! and [`Scene::occluded`].

pub mod build;
pub mod description;
pub mod group;
pub mod instance;
pub mod mesh_build;

pub use build::BuildError;
pub use description::SceneDescription;
pub use group::{Blocker, Group};
pub use instance::Instance;

use crate::accel::light_buffer::LightBuffer;
use crate::camera::Camera;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::Color;
use crate::shading::{Light, Material};
#[cfg(doc)]
use crate::shapes::Candidate;

/// Which object, primitive and material a surface belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SurfaceTag {
    /// Index of the object in the scene description.
    pub object: u32,
    /// Index of the primitive within the object.
    pub primitive: u32,
    /// Index into [`Scene::materials`].
    pub material: u32,
    /// Whether each primitive of the surface is an object of its own,
    /// numbered on from `object` (an NFF file's run of spheres), rather
    /// than a primitive numbered on from `primitive`.
    pub objects_per_primitive: bool,
}

impl SurfaceTag {
    /// The object and primitive numbers of the surface's primitive
    /// `primitive` (its number within the surface, as a candidate has it).
    #[inline]
    pub fn ids(&self, primitive: u32) -> (u32, u32) {
        if self.objects_per_primitive {
            (self.object + primitive, self.primitive)
        } else {
            (self.object, self.primitive + primitive)
        }
    }
}

/// A closest-hit query of [`Scene::intersect_primitive`], prepared by
/// [`Scene::primitive_query`].
#[derive(Clone, Copy)]
pub enum PrimitiveQuery<'a> {
    /// A scene that is one mesh (a bare mesh file), whose triangles are
    /// numbered from the given first primitive number: the walk's
    /// candidate is the answer, with no group dispatch around it.
    Mesh(&'a crate::shapes::Mesh, u32),
    /// Any other scene.
    Scene(&'a Scene),
}

impl PrimitiveQuery<'_> {
    /// The closest hit's distance, primitive number and barycentrics.
    #[inline(always)]
    pub fn intersect(&self, ray: &Ray) -> Option<(f64, u32, [f64; 2])> {
        match *self {
            Self::Mesh(mesh, first) => {
                let c = crate::shapes::Shape::intersect_candidate(mesh, ray)?;
                Some((c.t, first + c.primitive, c.barycentrics))
            }
            Self::Scene(scene) => scene.intersect_primitive_of_many(ray),
        }
    }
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
    /// The surfaces and their BVH.
    geometry: Group,
    /// Per light, its light buffer over the bounded surfaces (point lights
    /// of scenes with enough surfaces; see [`Scene::occluded_towards`]).
    light_buffers: Vec<Option<LightBuffer>>,
    /// The boxes of the bounded surfaces, which the light buffers list.
    listed_bounds: Vec<Aabb>,
    /// Whether any material transmits light (shadow rays must then look
    /// past the first blocker).
    has_transmissive: bool,
    /// The objects' type names, for `info`: runs of (name, how many
    /// objects in a row have it), in object order.
    pub object_types: Vec<(&'static str, usize)>,
}

impl Scene {
    /// The closest hit along `ray`, with its object, primitive and material
    /// (`Hit::material`).
    ///
    /// The BVH walk keeps only a [`Candidate`] (distance, primitive,
    /// barycentrics); the full [`Hit`] (normal, (u, v), ...) is built once,
    /// for the winner.
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        // Borrowed where the walk left it, not moved out of the option: a
        // move is a copy whose wide loads straddle the walk's field stores.
        let found = self.geometry.closest(ray);
        let candidate = found.as_ref()?;
        self.geometry.hit(ray, candidate.surface, candidate)
    }

    /// What a ray-casting kernel's closest-hit query returns (Embree's
    /// `rtcIntersect1`): the distance, the primitive's number and the
    /// barycentrics of the closest hit (a triangle's; (0, 0) on a sphere
    /// set's sphere, as Embree's; other surfaces' (u, v)), without the shading data of
    /// [`Scene::intersect`] (taken only where the walk's candidate cannot
    /// tell them).
    #[inline(always)]
    pub fn intersect_primitive(&self, ray: &Ray) -> Option<(f64, u32, [f64; 2])> {
        self.primitive_query().intersect(ray)
    }

    /// [`Scene::intersect_primitive`] prepared once for many rays: the
    /// question of what the scene is (one mesh, or anything else) is
    /// settled here rather than for every ray.
    #[inline(always)]
    pub fn primitive_query(&self) -> PrimitiveQuery<'_> {
        match self.geometry.only_plain_mesh() {
            Some((mesh, tag)) => PrimitiveQuery::Mesh(mesh, tag.primitive),
            None => PrimitiveQuery::Scene(self),
        }
    }

    /// [`Scene::intersect_primitive`] through the group's dispatch.
    #[inline(never)]
    fn intersect_primitive_of_many(&self, ray: &Ray) -> Option<(f64, u32, [f64; 2])> {
        let found = self.geometry.closest(ray);
        let candidate = found.as_ref()?;
        let member = candidate.surface;
        if let Some((primitive, b)) = self.geometry.primitive_of(ray, member, candidate) {
            return Some((candidate.t, primitive, b));
        }
        let h = self.geometry.hit(ray, member, candidate)?;
        Some((h.t, h.primitive, [h.barycentrics.x, h.barycentrics.y]))
    }

    /// Whether anything lies along `ray` within its interval.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        self.geometry.occluded(ray)
    }

    /// Like [`Scene::occluded`], trying first the surface that blocked the
    /// previous shadow ray towards the same light (`last`, updated here).
    #[inline]
    pub fn occluded_cached(&self, ray: &Ray, last: &mut Blocker) -> bool {
        self.geometry.occluded_cached(ray, last)
    }

    /// Like [`Scene::occluded_cached`] for a shadow ray towards light
    /// `light`: `ray` aimed at it (a unit direction), from an origin at
    /// most `limit` from it. Through the light's buffer when it has one
    /// (which lists the surfaces to test for the ray's direction), serves
    /// the ray and its cell is not crowded, else by the walk; the same
    /// answer either way.
    #[inline]
    pub fn occluded_towards(&self, light: usize, ray: &Ray, limit: f64, last: &mut Blocker) -> bool {
        match self.light_buffers.get(light) {
            Some(Some(buffer)) if buffer.serves(ray.origin, ray.dir) => match buffer.cell(-ray.dir) {
                Some(cell) => {
                    let listed = (buffer.always(), cell);
                    self.geometry
                        .occluded_listed(ray, listed, &self.listed_bounds, limit, last)
                }
                None => self.geometry.occluded_cached(ray, last),
            },
            _ => self.geometry.occluded_cached(ray, last),
        }
    }

    /// Fraction of light that passes along the segment `ray` (see
    /// [`Group::transmittance`]); `last` caches the previous opaque blocker.
    #[inline]
    pub fn transmittance(&self, ray: &Ray, last: &mut Blocker) -> f64 {
        self.geometry.transmittance(ray, &self.materials, 0, last)
    }

    /// Whether any material transmits light.
    pub fn has_transmissive(&self) -> bool {
        self.has_transmissive
    }

    /// Number of surfaces (primitives) in the scene.
    pub fn surface_count(&self) -> usize {
        self.geometry.surface_count()
    }

    /// The scene's mesh triangles and the bytes their meshes and BVHs
    /// hold (see [`Group::mesh_memory`]).
    pub fn mesh_memory(&self) -> (usize, usize) {
        self.geometry.mesh_memory()
    }

    /// The point lights with a light buffer, and the bytes those hold.
    pub fn light_buffer_memory(&self) -> (usize, usize) {
        let buffers = self.light_buffers.iter().flatten();
        (buffers.clone().count(), buffers.map(LightBuffer::memory_bytes).sum())
    }

    /// Number of BVH nodes.
    pub fn bvh_node_count(&self) -> usize {
        self.geometry.bvh_node_count()
    }

    /// Bounds of the bounded surfaces (planes excluded).
    pub fn bounds(&self) -> Aabb {
        self.geometry.bounded_bounds()
    }

    /// Number of unbounded surfaces (planes).
    pub fn unbounded_count(&self) -> usize {
        self.geometry.unbounded_count()
    }

    /// Number of threads in the rayon pool the scene's BVH was built in.
    pub fn build_threads(&self) -> usize {
        self.geometry.build_threads()
    }
}
