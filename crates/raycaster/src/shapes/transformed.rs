//! A surface placed by an affine transform (instancing).
//!
//! The ray is mapped into object space by the inverse transform without
//! renormalising its direction, so `t` means the same in both spaces; the
//! hit point goes back through the transform and normals through the
//! inverse transpose. The error bound is the object-space bound grown by
//! the transform's largest row sum, plus the rounding of the mapping itself.

use super::{Candidate, Shape, Sphere, Surface};
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::{max_abs, Transform, Vec3, ERROR_SCALE};

/// `inner` under `transform`.
#[derive(Clone, Debug)]
pub struct Transformed {
    /// The surface in its own space.
    pub inner: Surface,
    /// Object to world.
    pub transform: Transform,
    bounds: Aabb,
    gain: f64,
}

impl Transformed {
    /// Places `inner` in the world with `transform`.
    pub fn new(inner: Surface, transform: Transform) -> Self {
        let bounds = match &inner {
            Surface::Torus(t) => t.world_bounds(&transform),
            _ => world_bounds(&transform, inner.bounds()),
        };
        Self {
            bounds,
            inner,
            gain: transform.error_gain(),
            transform,
        }
    }

    #[inline]
    fn to_object(&self, ray: &Ray) -> Ray {
        ray_to_object(&self.transform, ray)
    }

    #[inline]
    fn to_world(&self, hit: Hit) -> Hit {
        hit_to_world(&self.transform, self.gain, hit)
    }
}

/// `inner` placed by `transform`: the shape itself, rescaled and moved,
/// when it can absorb the transform exactly enough (a sphere under a
/// uniform scale and a translation, a quadric under a per-axis scale and a
/// translation), which spares every ray the mapping into object space;
/// otherwise a [`Transformed`].
pub fn place(inner: Surface, transform: Transform) -> Surface {
    if let Some((scale, offset)) = transform.as_scale_and_translation() {
        match &inner {
            Surface::Sphere(s) if scale.x == scale.y && scale.y == scale.z => {
                return Surface::Sphere(Sphere::new(s.center * scale + offset, s.radius * scale.x));
            }
            Surface::Quadric(q) => return Surface::Quadric(Box::new(q.scaled_and_moved(scale, offset))),
            _ => {}
        }
    }
    Surface::Transformed(Box::new(Transformed::new(inner, transform)))
}

/// The world box around object-space box `b` under `t` (infinite stays infinite).
pub(crate) fn world_bounds(t: &Transform, b: Aabb) -> Aabb {
    if !b.is_finite() {
        return Aabb::new(Vec3::splat(f64::NEG_INFINITY), Vec3::splat(f64::INFINITY));
    }
    let corners = (0..8).map(|i| {
        let pick = |bit: usize, axis: usize| if i & bit != 0 { b.max[axis] } else { b.min[axis] };
        t.point_to_world(Vec3::new(pick(1, 0), pick(2, 1), pick(4, 2)))
    });
    Aabb::from_points(corners)
}

/// `ray` in object space; the direction is not renormalised, so `t` means
/// the same in both spaces.
#[inline]
pub(crate) fn ray_to_object(t: &Transform, ray: &Ray) -> Ray {
    Ray {
        origin: t.point_to_object(ray.origin),
        dir: t.vector_to_object(ray.dir),
        ..*ray
    }
}

/// An object-space hit brought back to world space: the point through the
/// transform, the normals through its inverse transpose, the error bound
/// grown by the transform's `gain` plus the rounding of the mapping.
#[inline]
pub(crate) fn hit_to_world(t: &Transform, gain: f64, mut hit: Hit) -> Hit {
    hit.point = t.point_to_world(hit.point);
    hit.point_error = hit.point_error * gain + ERROR_SCALE * max_abs(hit.point);
    hit.geometric_normal = t.normal_to_world(hit.geometric_normal).normalize();
    hit.shading_normal = t.normal_to_world(hit.shading_normal).normalize();
    hit
}

impl Shape for Transformed {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        Some(self.to_world(self.inner.intersect(&self.to_object(ray))?))
    }

    fn intersect_candidate(&self, ray: &Ray) -> Option<Candidate> {
        self.inner.intersect_candidate(&self.to_object(ray))
    }

    fn hit_from(&self, ray: &Ray, candidate: &Candidate) -> Option<Hit> {
        Some(self.to_world(self.inner.hit_from(&self.to_object(ray), candidate)?))
    }

    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.inner.intersect_t(&self.to_object(ray))
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.inner.occluded(&self.to_object(ray))
    }

    fn crossings(&self, ray: &Ray) -> u32 {
        self.inner.crossings(&self.to_object(ray))
    }

    fn is_closed(&self) -> bool {
        self.inner.is_closed()
    }

    fn bounds(&self) -> Aabb {
        self.bounds
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DMat4;

    /// A sphere under a uniform scale and a quadric under a per-axis scale
    /// are baked into the shape; they hit where the transformed shape does,
    /// with the same normals and (u, v). Rotations and mirrors stay wrapped.
    #[test]
    fn placed_shapes_absorb_scales_and_translations() {
        use crate::shapes::Quadric;
        let uniform = DMat4::from_translation(Vec3::new(-8.775, 0.5, 3.1)) * DMat4::from_scale(Vec3::splat(0.37));
        let axes = DMat4::from_translation(Vec3::new(4.0, -2.0, 1e3)) * DMat4::from_scale(Vec3::new(0.5, 3.0, 1.7));
        let sphere = Surface::Sphere(Sphere::new(Vec3::new(0.2, -0.1, 0.3), 0.9));
        let bounds = Aabb::new(Vec3::splat(-0.9), Vec3::new(0.9, 0.7, 0.9));
        let hyperboloid = Quadric::new([1.0, -1.0, 1.0, 0.2, 0.0, -0.3, 0.1, 0.0, 0.0, -0.2], bounds).unwrap();
        let quadric = Surface::Quadric(Box::new(hyperboloid));
        let cases = [
            (sphere.clone(), uniform),
            (quadric.clone(), uniform),
            (quadric.clone(), axes),
        ];
        let mut rng = crate::render::sampling::PixelRng::from_state(3);
        let mut hits = 0;
        for (shape, m) in cases {
            let t = Transform::from_matrix(m).unwrap();
            let baked = place(shape.clone(), t);
            assert!(!matches!(baked, Surface::Transformed(_)));
            let wrapped = Transformed::new(shape, t);
            let b = wrapped.bounds();
            for _ in 0..4000 {
                let mut pick = |lo: f64, hi: f64| lo + (hi - lo) * rng.next_f64();
                let target = Vec3::new(pick(b.min.x, b.max.x), pick(b.min.y, b.max.y), pick(b.min.z, b.max.z));
                let origin = target + Vec3::new(pick(-5.0, 5.0), pick(-5.0, 5.0), pick(-5.0, 5.0));
                let ray = Ray::new(origin, (target - origin).normalize());
                let (x, y) = (baked.intersect(&ray), wrapped.intersect(&ray));
                assert_eq!(x.is_some(), y.is_some(), "{ray:?}");
                if let (Some(x), Some(y)) = (x, y) {
                    hits += 1;
                    assert!((x.t - y.t).abs() <= 1e-9 * x.t.max(1.0), "{} vs {}", x.t, y.t);
                    assert!((x.geometric_normal - y.geometric_normal).length() < 1e-9);
                    assert!((x.uv - y.uv).length() < 1e-9);
                }
            }
        }
        assert!(hits > 3000, "{hits}");
        let turned = DMat4::from_rotation_y(0.3) * DMat4::from_scale(Vec3::splat(2.0));
        let mirrored = DMat4::from_scale(Vec3::new(-1.0, 1.0, 1.0));
        for m in [turned, mirrored] {
            let placed = place(quadric.clone(), Transform::from_matrix(m).unwrap());
            assert!(matches!(placed, Surface::Transformed(_)));
        }
        let stretched = Transform::from_matrix(DMat4::from_scale(Vec3::new(1.0, 2.0, 1.0))).unwrap();
        assert!(matches!(place(sphere, stretched), Surface::Transformed(_)));
    }

    #[test]
    fn scaled_sphere_is_an_ellipsoid_with_correct_normals() {
        let m = DMat4::from_translation(Vec3::new(0.0, 0.0, 10.0)) * DMat4::from_scale(Vec3::new(2.0, 1.0, 1.0));
        let e = Transformed::new(
            Surface::Sphere(Sphere::new(Vec3::ZERO, 1.0)),
            Transform::from_matrix(m).unwrap(),
        );
        let h = e.intersect(&Ray::new(Vec3::new(-5.0, 0.0, 10.0), Vec3::X)).unwrap();
        assert!((h.t - 3.0).abs() < 1e-12);
        assert!((h.geometric_normal - -Vec3::X).length() < 1e-12);
        // At 45° in object space the world normal is (1/2, 1, 0) normalised, not (1, 1, 0).
        let p_obj = Vec3::new(1.0, 1.0, 0.0).normalize();
        let p = e.transform.point_to_world(p_obj);
        let h = e.intersect(&Ray::new(p + Vec3::new(0.0, 5.0, 0.0), -Vec3::Y)).unwrap();
        assert!((h.point - p).length() < 1e-9);
        assert!((h.geometric_normal - Vec3::new(0.5, 1.0, 0.0).normalize()).length() < 1e-9);
        let b = e.bounds();
        assert!((b.min - Vec3::new(-2.0, -1.0, 9.0)).length() < 1e-12);
    }
}
