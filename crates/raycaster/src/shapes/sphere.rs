//! Sphere: `|p - center| = radius`.
//!
//! Guarantees: the roots come from a cancellation-free quadratic (see
//! `roots`) on the ray origin taken relative to the centre, so
//! a small sphere far from the origin or far along the ray keeps its
//! precision; the hit point is re-projected onto the sphere, so its error
//! bound is a few ulps of `|center| + radius`, independent of `t`. A ray
//! starting inside hits the far side; a tangent ray hits at its one root.
//!
//! (u, v): `u = 0.5 + atan2(x, z) / 2π` around the +Y axis, `v` from 0 at the
//! −Y pole to 1 at the +Y pole, both in [0, 1].

use super::Shape;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::elementary::atan2;
use crate::math::{max_abs, Vec2, Vec3, ERROR_SCALE};
use std::f64::consts::PI;

/// A sphere given by centre and radius (> 0). Laid out as four `f64`
/// `[x, y, z, r]`, which the four-sphere test loads as such.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct Sphere {
    /// Centre.
    pub center: Vec3,
    /// Radius, > 0.
    pub radius: f64,
}

const _: () = assert!(
    std::mem::size_of::<Sphere>() == 32
        && std::mem::offset_of!(Sphere, center.x) == 0
        && std::mem::offset_of!(Sphere, center.y) == 8
        && std::mem::offset_of!(Sphere, center.z) == 16
        && std::mem::offset_of!(Sphere, radius) == 24
);

impl Sphere {
    /// A sphere; `radius` must be positive.
    pub fn new(center: Vec3, radius: f64) -> Self {
        debug_assert!(radius > 0.0);
        Self { center, radius }
    }

    /// Both roots of the ray–sphere quadratic, as ray parameters, unless
    /// a cheap test shows first that none can lie in the ray's interval.
    #[inline]
    fn roots(&self, ray: &Ray) -> Option<(f64, f64)> {
        let q = Quadratic::new(self, ray)?;
        if q.culled(ray) {
            return None;
        }
        q.solve()
    }

    #[inline]
    fn closest_root(&self, ray: &Ray) -> Option<f64> {
        let (t0, t1) = self.roots(ray)?;
        if ray.accepts(t0) {
            Some(t0)
        } else if ray.accepts(t1) {
            Some(t1)
        } else {
            None
        }
    }
}

/// Relative widening of `r²` in the culls: a bound on the rounding of the
/// squares and products on either side of their comparisons (see
/// [`Quadratic::culled`]).
pub(super) const TANGENT_SLACK: f64 = 1.0 + 8.0 * f64::EPSILON;

/// The ray–sphere quadratic `a t² + 2 b t + c = 0`, as far as it is set up
/// before deciding whether to solve it.
#[derive(Clone, Copy, Debug)]
struct Quadratic {
    /// Ray origin relative to the centre.
    oc: Vec3,
    radius: f64,
    /// `|dir|²`.
    a: f64,
    /// `b = oc · dir` (half the textbook `b`).
    b_half: f64,
    /// `|g|²`, where `g = a·oc − b·dir = a·f` and `f` is the perpendicular
    /// from the centre to the ray's line.
    g2: f64,
}

impl Quadratic {
    #[inline]
    fn new(sphere: &Sphere, ray: &Ray) -> Option<Self> {
        let oc = ray.origin - sphere.center;
        let a = ray.dir.length_squared();
        if a == 0.0 {
            return None;
        }
        let b_half = oc.dot(ray.dir);
        let g = a * oc - b_half * ray.dir;
        Some(Self {
            oc,
            radius: sphere.radius,
            a,
            b_half,
            g2: g.length_squared(),
        })
    }

    /// Rejections before solving, without a division or square root
    /// (dividers are shared by the two hyperthreads of a core). Each
    /// rejects only when [`Self::solve`] finds no root in the ray's
    /// interval either: the slacks are rounding-error bounds (in units of
    /// `f64::EPSILON`), not a fixed epsilon, so the culls hold at every
    /// scale (as long as `a²r²` is a normal number: radii above ~1e-150
    /// for unit directions).
    #[inline]
    fn culled(&self, ray: &Ray) -> bool {
        let (a, b, r2) = (self.a, self.b_half, self.radius * self.radius);
        // The line passes farther than r from the centre: |f| > r, that is
        // |g|² > a²r². A clear miss costs no square root; near tangency the
        // factored form in `solve` decides. Both sides compare the same
        // computed g2 with r, here with 4 roundings on a²r² and there with 4
        // on |f| = √(g2/a²) (the sqrt halves 3 of them), about 10 u at most
        // between the two: the slack, 8ε = 16 u, covers it.
        let wide = a * a * r2 * TANGENT_SLACK;
        if self.g2 > wide {
            return true;
        }
        // The whole sphere outside (t_min, t_max). With t_center = −b/a,
        // |t_center − t| ≥ r/√a becomes (b + a·t)² ≥ a·r² on the right side;
        // this culls most of the overlapping spheres behind a hit already
        // found. b + a·t cancels when t is near t_center: its rounding error
        // is at most 2u(|b| + a·|t|), and the roots `solve` returns are
        // within a few u of theirs, so 4ε(|b| + a·|t|) is taken off first.
        // This margin is relative to t, not to r: for a small sphere far
        // along the ray it is far wider than a slack relative to r².
        let wide = a * r2 * TANGENT_SLACK;
        let margin = |t: f64| 4.0 * f64::EPSILON * (b.abs() + a * t.abs());
        let beyond = -b - a * ray.t_max - margin(ray.t_max);
        let before = a * ray.t_min + b - margin(ray.t_min);
        (beyond > 0.0 && beyond * beyond >= wide) || (before > 0.0 && before * before >= wide)
    }

    /// Both roots, smaller first.
    ///
    /// The discriminant is computed from the distance between the centre
    /// and the ray's line (pbrt-v4, after Haines et al., "Precision
    /// Improvements for Ray/Sphere Intersection", Ray Tracing Gems 2019):
    /// `b² − ac = a (r² − |f|²)`, factored as `(r − |f|)(r + |f|)`. The
    /// textbook form cancels catastrophically for a small sphere seen from
    /// afar.
    #[inline]
    fn solve(&self) -> Option<(f64, f64)> {
        let (a, b_half, r) = (self.a, self.b_half, self.radius);
        let inv_a = 1.0 / a;
        let lf2 = self.g2 * inv_a * inv_a;
        let lf = lf2.sqrt();
        let disc = a * (r - lf) * (r + lf);
        if disc < 0.0 {
            return None;
        }
        // c = |oc|² − r², as (|oc| − r)(|oc| + r) for the same reason.
        let l = self.oc.length();
        let c = (l - r) * (l + r);
        let q = -(b_half + disc.sqrt().copysign(b_half));
        if q == 0.0 {
            return Some((0.0, 0.0));
        }
        let (t0, t1) = (q * inv_a, c / q);
        Some(if t0 <= t1 { (t0, t1) } else { (t1, t0) })
    }
}

impl Shape for Sphere {
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let t = self.closest_root(ray)?;
        let rel = ray.at(t) - self.center;
        let len = rel.length();
        if len == 0.0 {
            return None;
        }
        let n = rel / len;
        let point = self.center + n * self.radius;
        let error = ERROR_SCALE * (max_abs(self.center) + self.radius);
        let u = 0.5 + atan2(n.x, n.z) / (2.0 * PI);
        let v = 1.0 - n.y.clamp(-1.0, 1.0).acos() / PI;
        Some(Hit::new(t, point, error, n, Vec2::new(u, v)))
    }

    #[inline]
    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.closest_root(ray)
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        self.closest_root(ray).is_some()
    }

    fn bounds(&self) -> Aabb {
        let r = Vec3::splat(self.radius);
        Aabb::new(self.center - r, self.center + r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::test_util::*;
    use proptest::prelude::*;

    fn unit() -> Sphere {
        Sphere::new(Vec3::ZERO, 1.0)
    }

    #[test]
    fn head_on_hit() {
        let h = unit().intersect(&Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z)).unwrap();
        assert_eq!(h.t, 4.0);
        assert!(close(h.point, Vec3::new(0.0, 0.0, -1.0), 1e-15));
        assert!(close(h.geometric_normal, -Vec3::Z, 1e-15));
        assert_valid_hit(&h);
    }

    #[test]
    fn miss_has_negative_discriminant() {
        assert!(unit()
            .intersect(&Ray::new(Vec3::new(0.0, 1.5, -5.0), Vec3::Z))
            .is_none());
    }

    #[test]
    fn ray_from_inside_hits_far_side_with_outward_normal() {
        let h = unit().intersect(&Ray::new(Vec3::ZERO, Vec3::X)).unwrap();
        assert_eq!(h.t, 1.0);
        assert!(close(h.geometric_normal, Vec3::X, 1e-15));
    }

    #[test]
    fn tangent_ray_touches_once() {
        let h = unit().intersect(&Ray::new(Vec3::new(0.0, 1.0, -5.0), Vec3::Z)).unwrap();
        assert!((h.t - 5.0).abs() < 1e-7);
        assert!(unit()
            .intersect(&Ray::new(Vec3::new(0.0, 1.0 + 1e-9, -5.0), Vec3::Z))
            .is_none());
    }

    #[test]
    fn hits_behind_origin_are_rejected() {
        assert!(unit().intersect(&Ray::new(Vec3::new(0.0, 0.0, 5.0), Vec3::Z)).is_none());
        // t_max before the sphere.
        assert!(unit()
            .intersect(&Ray::segment(Vec3::new(0.0, 0.0, -5.0), Vec3::Z, 3.9))
            .is_none());
    }

    #[test]
    fn small_sphere_far_from_origin_keeps_precision() {
        let c = Vec3::new(1e7, -3e6, 2e7);
        let s = Sphere::new(c, 1e-3);
        let o = c + Vec3::new(0.0, 0.0, -1e4);
        let h = s.intersect(&Ray::new(o, Vec3::Z)).unwrap();
        assert!((h.t - (1e4 - 1e-3)).abs() < 1e-8, "{}", h.t);
        // Re-projected onto the sphere up to the rounding of coordinates near 1e7.
        assert!(((h.point - c).length() - 1e-3).abs() <= h.point_error);
    }

    #[test]
    fn uv_poles_and_range() {
        let s = unit();
        let top = s.intersect(&Ray::new(Vec3::new(0.0, 5.0, 0.0), -Vec3::Y)).unwrap();
        assert!((top.uv.y - 1.0).abs() < 1e-12);
        let bottom = s.intersect(&Ray::new(Vec3::new(0.0, -5.0, 0.0), Vec3::Y)).unwrap();
        assert!(bottom.uv.y.abs() < 1e-12);
    }

    /// The closest accepted root as `solve` alone finds it: what the culls
    /// in `roots` must never change.
    fn closest_root_unculled(s: &Sphere, ray: &Ray) -> Option<f64> {
        let (t0, t1) = Quadratic::new(s, ray)?.solve()?;
        [t0, t1].into_iter().find(|&t| ray.accepts(t))
    }

    /// Rays around tangency and interval ends around the roots, for spheres
    /// from 1e-6 to 1e3 seen from up to 1e10 radii away: the culls reject
    /// only what the quadratic rejects too.
    #[test]
    fn culls_never_reject_a_root_the_quadratic_accepts() {
        let mut seed = 77u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut checked, mut hits, mut culled) = (0, 0, 0);
        for k in 0..30000 {
            let r = 10f64.powi(k % 10 - 6);
            let center = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 2e6;
            let s = Sphere::new(center, r);
            // From outside (up to 1e7 radii away) or from inside.
            let away = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize();
            let distance = if k % 7 == 0 {
                rnd() * 0.99
            } else {
                1.0 + 10f64.powf(rnd() * 10.0)
            };
            let origin = center + away * distance * r;
            // Aimed beside the centre at about r: grazing, just in or just out.
            let (e1, _) = crate::math::orthonormal_basis(away);
            let offset = r * (1.0 + (rnd() - 0.5) * 10f64.powf(-16.0 + rnd() * 10.0));
            let offset = if k % 3 == 0 { offset * rnd() } else { offset };
            // Non-unit directions, as instancing makes.
            let dir = (center + e1 * offset - origin).normalize() * (0.5 + rnd() * 2.0);
            let ray = Ray::new(origin, dir);
            let Some((t0, t1)) = Quadratic::new(&s, &ray).and_then(|q| q.solve()) else {
                assert_eq!(s.closest_root(&ray), None, "sphere {k}");
                culled += 1;
                continue;
            };
            // Interval ends a few ulps either side of each root.
            for root in [t0, t1] {
                for m in -8..=8 {
                    let near = root + m as f64 * f64::EPSILON * root.abs();
                    for ray in [
                        Ray::segment(origin, dir, near),
                        Ray {
                            t_min: near,
                            ..Ray::new(origin, dir)
                        },
                    ] {
                        let expected = closest_root_unculled(&s, &ray);
                        assert_eq!(
                            s.closest_root(&ray),
                            expected,
                            "sphere {k}, root {root}, m {m}: {ray:?}"
                        );
                        checked += 1;
                        hits += usize::from(expected.is_some());
                    }
                }
            }
        }
        // Both outcomes occur often: the comparison is not vacuous.
        assert!(hits > checked / 4 && hits < checked * 3 / 4, "{hits} hits of {checked}");
        assert!(culled > 300, "{culled} misses");
        // Lines within a few ulps of tangency, seen from close by (where g
        // is computed to a few ulps): the tangency cull must leave every
        // decision to `solve`.
        let (mut touched, mut missed) = (0, 0);
        for k in 0..4000 {
            let r = 10f64.powi(k % 7 - 3);
            let center = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 10.0 * r;
            let s = Sphere::new(center, r);
            let away = Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize();
            let (e1, _) = crate::math::orthonormal_basis(away);
            let offset = r * (1.0 + ((k / 7) % 65 - 32) as f64 * f64::EPSILON);
            // Back along `away`, offset sideways by `offset`: the line passes
            // `offset` from the centre.
            let origin = center + away * (2.0 + rnd() * 2.0) * r + e1 * offset;
            let ray = Ray::new(origin, -away);
            let expected = closest_root_unculled(&s, &ray);
            assert_eq!(s.closest_root(&ray), expected, "tangent {k}: {ray:?}");
            if expected.is_some() {
                touched += 1;
            } else {
                missed += 1;
            }
        }
        assert!(touched > 1000 && missed > 1000, "{touched} touched, {missed} missed");
    }

    proptest! {
        #[test]
        fn hit_lies_on_surface(ox in -10.0..10.0f64, oy in -10.0..10.0f64, oz in -10.0..10.0f64,
                               tx in -0.9..0.9f64, ty in -0.9..0.9f64, tz in -0.9..0.9f64,
                               r in 0.01..5.0f64) {
            let s = Sphere::new(Vec3::new(1.0, 2.0, 3.0), r);
            let o = Vec3::new(ox, oy, oz);
            prop_assume!(Vec3::new(tx, ty, tz).length() < 0.95);
            let target = s.center + Vec3::new(tx, ty, tz) * r;
            let ray = Ray::new(o, (target - o).normalize());
            if let Some(h) = s.intersect(&ray) {
                assert_valid_hit(&h);
                prop_assert!(((h.point - s.center).length() - r).abs() < 1e-9 * (1.0 + r));
                prop_assert!((ray.at(h.t) - h.point).length() < 1e-7);
            } else {
                // A ray aimed at an interior point always crosses the surface.
                prop_assert!(false, "aimed at interior point, missed");
            }
        }

        #[test]
        fn ray_from_inside_always_hits(x in -0.99..0.99f64, y in -0.99..0.99f64, z in -0.99..0.99f64,
                                       dx in -1.0..1.0f64, dy in -1.0..1.0f64, dz in -1.0..1.0f64) {
            let p = Vec3::new(x, y, z);
            let d = Vec3::new(dx, dy, dz);
            prop_assume!(p.length() < 0.99 && d.length() > 1e-3);
            let h = unit().intersect(&Ray::new(p, d.normalize()));
            prop_assert!(h.is_some());
            prop_assert!(h.unwrap().geometric_normal.dot(d) > 0.0);
        }
    }
}
