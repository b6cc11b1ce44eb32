//! Surfaces. Each file owns one surface and its intersection code behind the
//! [`Shape`] trait; [`Surface`] is the closed set the scene stores in flat
//! arrays, dispatched by `match` rather than a virtual call per hit.
//!
//! Adding a surface is adding a file here, a variant to [`Surface`] and a
//! line in each of its `match`es.

pub mod aabox;
pub mod bezier_patch;
mod box_clip;
pub mod cone;
pub mod cylinder;
pub mod implicit;
pub mod mesh;
pub mod plane;
pub mod polygon;
pub mod quadric;
#[cfg(target_arch = "x86_64")]
mod quadric_lanes;
pub mod quadric_set;
pub mod sphere;
#[cfg(target_arch = "x86_64")]
mod sphere_lanes;
pub mod sphere_set;
pub mod superquadric;
pub mod torus;
pub mod transformed;
pub mod triangle;
mod triangle_block;

pub use aabox::AaBox;
pub use bezier_patch::BezierPatches;
pub use cone::Cone;
pub use cylinder::Cylinder;
pub use implicit::Implicit;
pub use mesh::{Mesh, MeshError, MeshParts};
pub use plane::Plane;
pub use polygon::Polygon;
pub use quadric::Quadric;
pub use quadric_set::QuadricSet;
pub use sphere::Sphere;
pub use sphere_set::{SphereSet, SphereStore};
pub use superquadric::Superquadric;
pub use torus::Torus;
pub use transformed::Transformed;
pub use triangle::{Triangle, VertexAttributes};

use crate::geometry::{Aabb, Hit, Ray};
use crate::math::interval_search::{Root, RootKind};
use crate::scene::Instance;
use std::sync::Arc;

/// What the BVH walk keeps of the closest hit so far: its distance and what
/// the solver already knows, from which [`Shape::hit_from`] builds the full
/// [`Hit`] once, for the winner (pbrt-v4's `TriangleIntersection`, Embree's
/// `RTCHit`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Ray parameter.
    pub t: f64,
    /// The primitive's number within its object (a mesh's triangle in file
    /// order); 0 for single surfaces.
    pub primitive: u32,
    /// Where the shape keeps it (a mesh's stored triangle).
    pub slot: u32,
    /// Barycentrics of vertices 1 and 2 (triangles); for a root found by
    /// search (implicit surfaces, superquadrics) its bracket's width in the
    /// first; the torus's local root parameter in the first; for a quadric
    /// set's member, where its clipped interval starts in the first; else
    /// unused.
    pub barycentrics: [f64; 2],
    /// For an instance: which surface of its definition was hit.
    pub member: u32,
    /// The member of the group whose walk found it ([`Group::closest`]
    /// sets it; shapes leave it 0). Kept in the candidate, in what was its padding,
    /// rather than paired with it: re-packing a returned candidate into a
    /// pair cost a chain of copies whose 16-byte moves each straddled two
    /// of its stored fields and missed store-to-load forwarding.
    ///
    /// [`Group::closest`]: crate::scene::Group::closest
    pub surface: u32,
}

impl Candidate {
    /// A candidate that only knows its distance.
    #[inline]
    pub fn at(t: f64) -> Self {
        Self {
            t,
            primitive: 0,
            slot: 0,
            barycentrics: [0.0; 2],
            member: 0,
            surface: 0,
        }
    }

    /// A searched root as a candidate: its distance, and its bracket's
    /// width (what the hit's error needs) in the first barycentric slot,
    /// so that [`Shape::hit_from`] builds the hit without searching again.
    #[inline]
    pub(crate) fn of_root(root: Root) -> Self {
        let mut c = Self::at(root.t);
        c.barycentrics[0] = root.width;
        c
    }

    /// The root [`Candidate::of_root`] holds (its kind is not kept: only
    /// the distance and the width matter to the hit).
    #[inline]
    pub(crate) fn root(&self) -> Root {
        Root {
            t: self.t,
            width: self.barycentrics[0],
            kind: RootKind::Crossing,
        }
    }
}

/// Most crossings [`Shape::crossings`] counts (a torus has four).
pub const MAX_CROSSINGS: u32 = 8;

/// The three questions the renderer asks of every surface.
///
/// `intersect` returns the closest hit with `ray.t_min < t < ray.t_max`,
/// with a unit geometric normal oriented as the surface defines it (outward
/// for solids) and a bound on the hit point's error. `occluded` answers
/// whether any such hit exists and may stop at the first one.
pub trait Shape: Send + Sync {
    /// The closest hit in the ray's interval.
    fn intersect(&self, ray: &Ray) -> Option<Hit>;
    /// The parameter of the closest hit only: what the BVH needs to find
    /// the nearest surface without building a [`Hit`] for every candidate.
    /// Must equal `intersect(ray).map(|h| h.t)`.
    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.intersect(ray).map(|h| h.t)
    }
    /// Whether the ray meets the surface anywhere in its interval.
    fn occluded(&self, ray: &Ray) -> bool {
        self.intersect(ray).is_some()
    }
    /// The closest hit as a [`Candidate`]; its `t` equals `intersect_t`.
    #[inline]
    fn intersect_candidate(&self, ray: &Ray) -> Option<Candidate> {
        self.intersect_t(ray).map(Candidate::at)
    }
    /// The full hit for a candidate this shape returned for the same ray.
    /// By default the closed-form solve simply runs again (cheap for a
    /// single surface); aggregates such as meshes build it from the
    /// candidate instead of walking their BVH twice.
    fn hit_from(&self, ray: &Ray, candidate: &Candidate) -> Option<Hit> {
        let _ = candidate;
        self.intersect(ray)
    }
    /// How many times the ray crosses the surface in its interval (at most
    /// [`MAX_CROSSINGS`]): each root in turn, from just past the previous
    /// one. The same computation gives the same root bit for bit, so the
    /// strict `t_min < t` skips exactly the root already counted.
    fn crossings(&self, ray: &Ray) -> u32 {
        let mut r = *ray;
        let mut n = 0;
        while n < MAX_CROSSINGS {
            match self.intersect_t(&r) {
                Some(t) => {
                    n += 1;
                    r.t_min = t;
                }
                None => break,
            }
        }
        n
    }
    /// A box holding the whole surface; infinite for unbounded surfaces.
    fn bounds(&self) -> Aabb;
    /// Whether the surface bounds a solid, so that a ray through it enters
    /// or leaves a medium (spheres, boxes, capped cylinders and cones,
    /// meshes, which are taken to be closed); flat and open surfaces do not.
    fn is_closed(&self) -> bool {
        false
    }
}

/// Every surface the scene can hold.
#[derive(Clone, Debug)]
pub enum Surface {
    /// See [`Sphere`].
    Sphere(Sphere),
    /// See [`Plane`].
    Plane(Plane),
    /// See [`Triangle`].
    Triangle(Triangle),
    /// See [`Polygon`] (boxed: it owns its vertex lists).
    Polygon(Box<Polygon>),
    /// See [`AaBox`].
    Box(AaBox),
    /// See [`Cylinder`] (boxed: it carries its frame).
    Cylinder(Box<Cylinder>),
    /// See [`Cone`] (boxed: it carries its frame).
    Cone(Box<Cone>),
    /// See [`Transformed`] (boxed: it carries two matrices).
    Transformed(Box<Transformed>),
    /// See [`Mesh`] (shared: instances may reuse it).
    Mesh(Arc<Mesh>),
    /// See [`SphereSet`] (shared, as a mesh).
    Spheres(Arc<SphereSet>),
    /// See [`Instance`] (boxed: it carries two matrices; its definition is shared).
    Instance(Box<Instance>),
    /// See [`Implicit`].
    Implicit(Arc<Implicit>),
    /// See [`Superquadric`].
    Superquadric(Box<Superquadric>),
    /// See [`BezierPatches`].
    Patches(Arc<BezierPatches>),
    /// See [`Quadric`].
    Quadric(Box<Quadric>),
    /// See [`QuadricSet`] (shared, as a mesh).
    Quadrics(Arc<QuadricSet>),
    /// See [`Torus`].
    Torus(Torus),
}

impl Surface {
    /// Rough cost of one ray test against this surface, in sphere tests
    /// (instructions per test measured with callgrind on the surface
    /// scenes of examples/surfaces, rounded): what the scene BVH's SAH
    /// charges per primitive, so that dear surfaces get leaves of their own.
    pub fn test_cost(&self) -> f64 {
        match self {
            Surface::Sphere(_) | Surface::Plane(_) | Surface::Triangle(_) | Surface::Polygon(_) | Surface::Box(_) => {
                1.0
            }
            Surface::Cylinder(_) | Surface::Cone(_) => 1.5,
            Surface::Quadric(_) => 2.0,
            Surface::Torus(_) => 5.0,
            Surface::Superquadric(_) => 20.0,
            Surface::Implicit(_) => 50.0,
            // A BVH walk of their own.
            Surface::Mesh(_)
            | Surface::Spheres(_)
            | Surface::Quadrics(_)
            | Surface::Patches(_)
            | Surface::Instance(_) => 3.0,
            Surface::Transformed(t) => t.inner.test_cost() + 0.5,
        }
    }
}

impl Shape for Surface {
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        match self {
            Surface::Sphere(s) => s.intersect(ray),
            Surface::Plane(s) => s.intersect(ray),
            Surface::Triangle(s) => s.intersect(ray),
            Surface::Polygon(s) => s.intersect(ray),
            Surface::Box(s) => s.intersect(ray),
            Surface::Cylinder(s) => s.intersect(ray),
            Surface::Cone(s) => s.intersect(ray),
            Surface::Transformed(s) => s.intersect(ray),
            Surface::Mesh(s) => s.intersect(ray),
            Surface::Spheres(s) => s.intersect(ray),
            Surface::Instance(s) => s.intersect(ray),
            Surface::Implicit(s) => s.intersect(ray),
            Surface::Superquadric(s) => s.intersect(ray),
            Surface::Patches(s) => s.intersect(ray),
            Surface::Quadric(s) => s.intersect(ray),
            Surface::Quadrics(s) => s.intersect(ray),
            Surface::Torus(s) => s.intersect(ray),
        }
    }

    #[inline]
    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        match self {
            Surface::Sphere(s) => s.intersect_t(ray),
            Surface::Plane(s) => s.intersect_t(ray),
            Surface::Triangle(s) => s.intersect_t(ray),
            Surface::Polygon(s) => s.intersect_t(ray),
            Surface::Box(s) => s.intersect_t(ray),
            Surface::Cylinder(s) => s.intersect_t(ray),
            Surface::Cone(s) => s.intersect_t(ray),
            Surface::Transformed(s) => s.intersect_t(ray),
            Surface::Mesh(s) => s.intersect_t(ray),
            Surface::Spheres(s) => s.intersect_t(ray),
            Surface::Instance(s) => s.intersect_t(ray),
            Surface::Implicit(s) => s.intersect_t(ray),
            Surface::Superquadric(s) => s.intersect_t(ray),
            Surface::Patches(s) => s.intersect_t(ray),
            Surface::Quadric(s) => s.intersect_t(ray),
            Surface::Quadrics(s) => s.intersect_t(ray),
            Surface::Torus(s) => s.intersect_t(ray),
        }
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        match self {
            Surface::Sphere(s) => s.occluded(ray),
            Surface::Plane(s) => s.occluded(ray),
            Surface::Triangle(s) => s.occluded(ray),
            Surface::Polygon(s) => s.occluded(ray),
            Surface::Box(s) => s.occluded(ray),
            Surface::Cylinder(s) => s.occluded(ray),
            Surface::Cone(s) => s.occluded(ray),
            Surface::Transformed(s) => s.occluded(ray),
            Surface::Mesh(s) => s.occluded(ray),
            Surface::Spheres(s) => s.occluded(ray),
            Surface::Instance(s) => s.occluded(ray),
            Surface::Implicit(s) => s.occluded(ray),
            Surface::Superquadric(s) => s.occluded(ray),
            Surface::Patches(s) => s.occluded(ray),
            Surface::Quadric(s) => s.occluded(ray),
            Surface::Quadrics(s) => s.occluded(ray),
            Surface::Torus(s) => s.occluded(ray),
        }
    }

    #[inline]
    fn intersect_candidate(&self, ray: &Ray) -> Option<Candidate> {
        // One dispatch: the simple surfaces answer with their distance.
        let t = match self {
            Surface::Mesh(s) => return s.intersect_candidate(ray),
            Surface::Spheres(s) => return s.intersect_candidate(ray),
            Surface::Transformed(s) => return s.intersect_candidate(ray),
            Surface::Instance(s) => return s.intersect_candidate(ray),
            Surface::Implicit(s) => return s.intersect_candidate(ray),
            Surface::Superquadric(s) => return s.intersect_candidate(ray),
            Surface::Patches(s) => return s.intersect_candidate(ray),
            Surface::Quadric(s) => return s.intersect_candidate(ray),
            Surface::Quadrics(s) => return s.intersect_candidate(ray),
            Surface::Torus(s) => return s.intersect_candidate(ray),
            Surface::Sphere(s) => s.intersect_t(ray),
            Surface::Plane(s) => s.intersect_t(ray),
            Surface::Triangle(s) => s.intersect_t(ray),
            Surface::Polygon(s) => s.intersect_t(ray),
            Surface::Box(s) => s.intersect_t(ray),
            Surface::Cylinder(s) => s.intersect_t(ray),
            Surface::Cone(s) => s.intersect_t(ray),
        };
        t.map(Candidate::at)
    }

    #[inline]
    fn hit_from(&self, ray: &Ray, candidate: &Candidate) -> Option<Hit> {
        match self {
            Surface::Mesh(s) => s.hit_from(ray, candidate),
            Surface::Spheres(s) => s.hit_from(ray, candidate),
            Surface::Transformed(s) => s.hit_from(ray, candidate),
            Surface::Instance(s) => s.hit_from(ray, candidate),
            Surface::Implicit(s) => s.hit_from(ray, candidate),
            Surface::Superquadric(s) => s.hit_from(ray, candidate),
            Surface::Patches(s) => s.hit_from(ray, candidate),
            Surface::Quadric(s) => s.hit_from(ray, candidate),
            Surface::Quadrics(s) => s.hit_from(ray, candidate),
            Surface::Torus(s) => s.hit_from(ray, candidate),
            Surface::Polygon(s) => s.hit_from(ray, candidate),
            _ => self.intersect(ray),
        }
    }

    #[inline]
    fn crossings(&self, ray: &Ray) -> u32 {
        match self {
            Surface::Sphere(s) => s.crossings(ray),
            Surface::Plane(s) => s.crossings(ray),
            Surface::Triangle(s) => s.crossings(ray),
            Surface::Polygon(s) => s.crossings(ray),
            Surface::Box(s) => s.crossings(ray),
            Surface::Cylinder(s) => s.crossings(ray),
            Surface::Cone(s) => s.crossings(ray),
            Surface::Transformed(s) => s.crossings(ray),
            Surface::Mesh(s) => s.crossings(ray),
            Surface::Spheres(s) => s.crossings(ray),
            Surface::Instance(s) => s.crossings(ray),
            Surface::Implicit(s) => s.crossings(ray),
            Surface::Superquadric(s) => s.crossings(ray),
            Surface::Patches(s) => s.crossings(ray),
            Surface::Quadric(s) => s.crossings(ray),
            Surface::Quadrics(s) => s.crossings(ray),
            Surface::Torus(s) => s.crossings(ray),
        }
    }

    fn is_closed(&self) -> bool {
        match self {
            Surface::Sphere(_) | Surface::Box(_) | Surface::Spheres(_) => true,
            Surface::Mesh(s) => s.closed(),
            Surface::Cylinder(s) => s.is_closed(),
            Surface::Cone(s) => s.is_closed(),
            Surface::Transformed(s) => s.is_closed(),
            Surface::Instance(s) => s.is_closed(),
            Surface::Implicit(s) => s.is_closed(),
            Surface::Superquadric(s) => s.is_closed(),
            Surface::Patches(s) => s.is_closed(),
            Surface::Quadric(s) => s.is_closed(),
            Surface::Quadrics(s) => s.is_closed(),
            Surface::Torus(s) => s.is_closed(),
            Surface::Plane(_) | Surface::Triangle(_) | Surface::Polygon(_) => false,
        }
    }

    fn bounds(&self) -> Aabb {
        match self {
            Surface::Sphere(s) => s.bounds(),
            Surface::Plane(s) => s.bounds(),
            Surface::Triangle(s) => s.bounds(),
            Surface::Polygon(s) => s.bounds(),
            Surface::Box(s) => s.bounds(),
            Surface::Cylinder(s) => s.bounds(),
            Surface::Cone(s) => s.bounds(),
            Surface::Transformed(s) => s.bounds(),
            Surface::Mesh(s) => s.bounds(),
            Surface::Spheres(s) => s.bounds(),
            Surface::Instance(s) => s.bounds(),
            Surface::Implicit(s) => s.bounds(),
            Surface::Superquadric(s) => s.bounds(),
            Surface::Patches(s) => s.bounds(),
            Surface::Quadric(s) => s.bounds(),
            Surface::Quadrics(s) => s.bounds(),
            Surface::Torus(s) => s.bounds(),
        }
    }
}

#[cfg(test)]
pub(crate) mod test_util {
    //! Helpers shared by the shape tests.
    use crate::geometry::Hit;
    use crate::math::Vec3;

    /// Asserts the invariants every hit must satisfy.
    pub fn assert_valid_hit(h: &Hit) {
        assert!(h.t.is_finite() && h.point.is_finite(), "{h:?}");
        assert!((h.geometric_normal.length() - 1.0).abs() < 1e-9, "{h:?}");
        assert!((h.shading_normal.length() - 1.0).abs() < 1e-9, "{h:?}");
        assert!(h.point_error >= 0.0);
    }

    /// Approximate vector equality.
    pub fn close(a: Vec3, b: Vec3, tol: f64) -> bool {
        (a - b).length() <= tol
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;

    /// Shadow rays count interfaces: twice through a solid, once when the
    /// segment starts inside or ends inside, once through a plane.
    #[test]
    fn crossings_count_every_interface_in_the_interval() {
        let x = Vec3::X;
        let sphere = Sphere::new(Vec3::ZERO, 1.0);
        let cube = AaBox::new(Vec3::splat(-1.0), Vec3::splat(1.0));
        let cylinder = Cylinder::new(Vec3::new(0.0, -1.0, 0.0), Vec3::new(0.0, 1.0, 0.0), 0.5, true);
        let plane = Plane::new(Vec3::ZERO, x);
        let far = Vec3::new(-5.0, 0.1, 0.2);
        // (shape, crossings of the whole line, of the segment ending at x = −0.1)
        let shapes: [(&dyn Shape, u32, u32); 4] = [(&sphere, 2, 1), (&cube, 2, 1), (&cylinder, 2, 1), (&plane, 1, 0)];
        for (shape, through, ending_inside) in shapes {
            assert_eq!(shape.crossings(&Ray::new(far, x)), through);
            assert_eq!(shape.crossings(&Ray::segment(far, x, 4.9)), ending_inside);
            assert_eq!(shape.crossings(&Ray::segment(far, x, 3.0)), 0, "stops short");
            assert_eq!(shape.crossings(&Ray::new(far, -x)), 0, "points away");
        }
        assert_eq!(
            sphere.crossings(&Ray::new(Vec3::new(0.1, 0.2, 0.0), x)),
            1,
            "from inside"
        );
    }
}
