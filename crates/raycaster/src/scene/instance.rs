//! Instancing: a [`Group`] (a `[define]`) placed by a transform. Every
//! instance shares its definition's surfaces and BVH through an `Arc`, so
//! that a thousand copies cost a thousand transforms, not a thousand
//! copies (the two-level BVH of pbrt and Embree: the scene's BVH holds the
//! instances' world boxes, each instance walks its definition's BVH).
//!
//! The ray goes into object space without renormalising its direction, so
//! `t` stays the world distance and the closest hit over several
//! instances compares like any other; hit points come back through the
//! transform, normals through its inverse transpose (see
//! `shapes::transformed`).

use super::group::Group;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::Transform;
use crate::shading::Material;
use crate::shapes::transformed::{hit_to_world, ray_to_object, world_bounds};
use crate::shapes::{Candidate, Shape, Surface};
use std::sync::Arc;

/// A shared definition under a transform.
#[derive(Clone, Debug)]
pub struct Instance {
    group: Arc<Group>,
    transform: Transform,
    bounds: Aabb,
    gain: f64,
}

impl Instance {
    /// Places `group` in the world with `transform`.
    pub fn new(group: Arc<Group>, transform: Transform) -> Self {
        Self {
            bounds: world_bounds(&transform, group.bounds()),
            gain: transform.error_gain(),
            group,
            transform,
        }
    }

    /// The full hit, its material (`Hit::material`, 0: none given) for a
    /// candidate this instance returned for the same ray.
    pub fn hit(&self, ray: &Ray, candidate: &Candidate) -> Option<Hit> {
        let r = ray_to_object(&self.transform, ray);
        let member = candidate.member;
        let (surface, tag) = self.group.entry(member);
        let inner = match surface {
            // A nested instance's own member was overwritten by ours: ask it
            // again (once per ray, for the winner only).
            Surface::Instance(_) => surface.intersect_candidate(&r)?,
            _ => Candidate {
                primitive: candidate.primitive - tag.primitive,
                ..*candidate
            },
        };
        let h = self.group.hit(&r, member, &inner)?;
        Some(hit_to_world(&self.transform, self.gain, h))
    }

    /// The definition.
    pub fn group(&self) -> &Group {
        &self.group
    }

    /// Fraction of light passing along `ray` through this instance's
    /// surfaces; members without a material take `fallback`.
    pub fn transmittance(&self, ray: &Ray, materials: &[Material], fallback: u32) -> f64 {
        let r = ray_to_object(&self.transform, ray);
        // No blocker cache inside a definition: one shared cache would be
        // raced over by all instances and threads.
        let mut no_cache = super::Blocker::NONE;
        self.group.transmittance(&r, materials, fallback, &mut no_cache)
    }
}

impl Shape for Instance {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let c = self.intersect_candidate(ray)?;
        self.hit(ray, &c)
    }

    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.intersect_candidate(ray).map(|c| c.t)
    }

    /// The candidate names the member in `member`; `primitive` is the
    /// primitive's number within the whole definition.
    #[inline]
    fn intersect_candidate(&self, ray: &Ray) -> Option<Candidate> {
        let r = ray_to_object(&self.transform, ray);
        let c = self.group.closest(&r)?;
        let member = c.surface;
        let (_, tag) = self.group.entry(member);
        Some(Candidate {
            member,
            primitive: tag.primitive + c.primitive,
            surface: 0,
            ..c
        })
    }

    fn hit_from(&self, ray: &Ray, candidate: &Candidate) -> Option<Hit> {
        self.hit(ray, candidate)
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.group.occluded(&ray_to_object(&self.transform, ray))
    }

    fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// Members differ; the scene asks the member that was hit
    /// ([`Group::hit`] fills `Hit::closed` from it).
    fn is_closed(&self) -> bool {
        false
    }
}
