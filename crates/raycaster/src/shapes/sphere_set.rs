//! Many spheres in one array with a BVH of their own (a point cloud, a
//! molecule): 32 bytes a sphere, plus 4 for its number in the file and 12
//! for its colour when the file has colours, and no per-sphere object, tag
//! or string. Like a [`super::Mesh`] it answers the questions of any shape,
//! so the scene holds the whole set as one primitive.
//!
//! Each member is intersected by [`Sphere`]'s own closed-form code, so the
//! guarantees are the sphere's (cancellation-free roots, error-bounded hit
//! points); the walk keeps a [`Candidate`] and the winner's full hit is
//! solved once more, for that sphere alone.

use super::{Candidate, Shape, Sphere};
use crate::accel::Bvh;
use crate::geometry::{Aabb, Hit, Ray};

/// A set of spheres (see the module docs).
#[derive(Clone, Debug)]
pub struct SphereSet {
    /// The spheres in BVH order.
    spheres: Vec<Sphere>,
    /// The file's number of each stored sphere.
    ids: Vec<u32>,
    /// Per stored sphere: its colour, or empty.
    colors: Vec<[f32; 3]>,
    bvh: Bvh,
}

impl SphereSet {
    /// The set of `spheres` (file order), coloured by `colors` (empty, or
    /// one per sphere). Every radius must be positive and every centre
    /// finite; `None` when there are no spheres.
    pub fn new(spheres: Vec<Sphere>, colors: Vec<[f32; 3]>) -> Option<Self> {
        if spheres.is_empty() {
            return None;
        }
        debug_assert!(colors.is_empty() || colors.len() == spheres.len());
        let (bvh, order) = Bvh::build_with(spheres.len(), |i| spheres[i].bounds());
        let stored = order.iter().map(|&i| spheres[i as usize]).collect();
        let colors = if colors.is_empty() {
            colors
        } else {
            order.iter().map(|&i| colors[i as usize]).collect()
        };
        Some(Self {
            spheres: stored,
            ids: order,
            colors,
            bvh,
        })
    }

    /// Number of spheres.
    pub fn len(&self) -> usize {
        self.spheres.len()
    }

    /// Whether the set is empty (never, once built).
    pub fn is_empty(&self) -> bool {
        self.spheres.is_empty()
    }
}

impl Shape for SphereSet {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let c = self.intersect_candidate(ray)?;
        self.hit_from(ray, &c)
    }

    #[inline]
    fn intersect_candidate(&self, ray: &Ray) -> Option<Candidate> {
        let mut r = *ray;
        let mut best = None;
        self.bvh
            .traverse(&mut r, false, |k, r| match self.spheres[k].intersect_t(r) {
                Some(t) => {
                    r.t_max = t;
                    best = Some(Candidate {
                        t,
                        primitive: self.ids[k],
                        slot: k as u32,
                        barycentrics: [0.0; 2],
                        member: 0,
                    });
                    true
                }
                None => false,
            });
        best
    }

    #[inline]
    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.intersect_candidate(ray).map(|c| c.t)
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        let mut r = *ray;
        self.bvh.traverse(&mut r, true, |k, r| self.spheres[k].occluded(r))
    }

    /// Every member's crossings, added up.
    fn crossings(&self, ray: &Ray) -> u32 {
        let (mut r, mut n) = (*ray, 0);
        self.bvh.traverse(&mut r, false, |k, r| {
            n += self.spheres[k].crossings(r);
            false
        });
        n
    }

    fn hit_from(&self, ray: &Ray, c: &Candidate) -> Option<Hit> {
        let k = c.slot as usize;
        let mut hit = self.spheres[k].intersect(ray)?;
        hit.primitive = c.primitive;
        if let Some(col) = self.colors.get(k) {
            hit.vertex_color = Some(crate::math::Color::new(col[0] as f64, col[1] as f64, col[2] as f64));
        }
        Some(hit)
    }

    fn bounds(&self) -> Aabb {
        self.bvh.bounds()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;
    use crate::render::sampling::PixelRng;

    fn cloud(n: usize) -> Vec<Sphere> {
        let mut rng = PixelRng::for_pixel(8, 1);
        (0..n)
            .map(|_| {
                let c = Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 10.0;
                Sphere::new(c, 0.05 + 0.2 * rng.next_f64())
            })
            .collect()
    }

    /// The set finds the same closest sphere, distance and hit as testing
    /// every sphere on its own, and counts the same crossings.
    #[test]
    fn agrees_with_its_spheres_one_by_one() {
        let spheres = cloud(5000);
        let set = SphereSet::new(spheres.clone(), vec![[0.5, 0.25, 1.0]; 5000]).unwrap();
        let mut rng = PixelRng::for_pixel(2, 7);
        let mut hits = 0;
        for _ in 0..3000 {
            let o = Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 12.0 - Vec3::ONE;
            let d = Vec3::new(rng.next_f64() - 0.5, rng.next_f64() - 0.5, rng.next_f64() - 0.5).normalize();
            let ray = Ray::new(o, d);
            let brute = spheres
                .iter()
                .enumerate()
                .filter_map(|(i, s)| s.intersect_t(&ray).map(|t| (t, i)))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let got = set.intersect(&ray);
            assert_eq!(set.occluded(&ray), brute.is_some());
            let all: u32 = spheres.iter().map(|s| s.crossings(&ray)).sum();
            assert_eq!(set.crossings(&ray), all);
            match (brute, got) {
                (None, None) => {}
                (Some((t, i)), Some(h)) => {
                    assert_eq!(h.t, t);
                    assert_eq!(h.primitive as usize, i);
                    assert_eq!(h, {
                        let mut e = spheres[i].intersect(&ray).unwrap();
                        e.primitive = i as u32;
                        e.vertex_color = Some(crate::math::Color::new(0.5, 0.25, 1.0));
                        e
                    });
                    hits += 1;
                }
                other => panic!("{other:?}"),
            }
        }
        assert!(hits > 300, "{hits}");
        assert!(SphereSet::new(Vec::new(), Vec::new()).is_none());
    }
}
