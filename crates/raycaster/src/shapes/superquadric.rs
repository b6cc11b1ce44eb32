//! Superquadric (Barr's superellipsoid) around the origin, +Y polar axis:
//! `(|x/a|^(2/e2) + |z/c|^(2/e2))^(e2/e1) + |y/b|^(2/e1) = 1`.
//!
//! Well-scaled form: with `u, v, w = x/a, z/c, y/b`, `p = 2/e2`, `q = 2/e1`
//! and the "p-norm" `N_p(s, t) = (|s|^p + |t|^p)^(1/p)`, the surface is
//! `G = N_q(N_p(u, v), w) = 1`, where `G` is the inside–outside function
//! raised to `e1/2`. `G` is homogeneous of degree 1 (`G(λp) = λ G(p)`), so
//! it grows like a distance along a ray; the inside–outside function itself
//! raises coordinates to powers up to 2/0.1 = 20, which makes Newton
//! steps on it useless and its values span hundreds of binades. The scalar
//! `G` is computed as `m (1 + (s/m)^p)^(1/p)` with `m` the larger of the two
//! magnitudes, so no power overflows or loses the larger term.
//!
//! Root finding (the same interval search as implicit surfaces,
//! [`interval_search`](crate::math::interval_search)): the ray is clipped
//! to the bounding box, widened by 1e-6 of the radii so that the exit point
//! is surely outside the surface (the surface touches the box at the face
//! centres, and nearly everywhere for small exponents); `G − 1` is
//! enclosed over each piece of the ray by interval arithmetic on the
//! power form (inside the box `|u|, |v|, |w| ≲ 1`, so no power overflows).
//! Interval arithmetic rather than a derivative bound because `G` has no
//! useful Lipschitz bound: for exponents above 2 its gradient is infinite
//! on the coordinate planes (the arms' ridges). Within one octant `G`
//! increases with each of `|u|, |v|, |w|`, so its interval extension over a
//! box is tight, and a piece on which the three magnitudes all grow (or
//! all shrink) is one on which `G` is monotone: settled by its end values
//! alone. Soundness: the enclosures are outward-rounded and `G` is
//! continuous, so no first hit is skipped for any exponents in (0, 4] (and
//! above: the method needs nothing of the exponents; only the precision of
//! the powers degrades as `2/e` nears 0); the crossing is then refined to a
//! few ulps by safeguarded Newton on `G`. Rays that only touch the surface
//! (an edge grazed within ~1e-7 of the box size) are reported as touching,
//! as for implicit surfaces.
//!
//! Normal: the analytic gradient of `G`, with `∂N_p/∂s = sign(s) (|s|/N)^(p−1)`
//! (ratios at most 1, so no overflow away from the creases). At creases
//! (a coordinate 0 with an exponent above 2, where the power is singular,
//! and the poles) the infinite or 0/0 components are resolved by
//! [`unit_or`]: the normal is always finite and unit.
//!
//! (u, v): of the direction from the centre, as the sphere: `u` around +Y
//! from atan2(x, z), `v` from 0 at the −Y pole to 1 at the +Y pole.

use super::implicit::unit_or;
use super::Shape;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::expr::{Number, Slope};
use crate::math::interval_search::{first_root, AlongRay, Enclosure, Root};
use crate::math::{max_abs, Interval, Vec2, Vec3, ERROR_SCALE};
use std::f64::consts::PI;

/// Relative widening of the box the ray is clipped to.
const CLIP_PAD: f64 = 1e-6;

/// A superellipsoid with radii `a, b, c` along x, y, z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Superquadric {
    radii: Vec3,
    /// `2/e2`: the power across x and z.
    p: f64,
    /// `2/e1`: the power between the xz "radius" and y.
    q: f64,
}

impl Superquadric {
    /// Barr's superellipsoid, +Y polar axis:
    /// (|x/a|^(2/e2) + |z/c|^(2/e2))^(e2/e1) + |y/b|^(2/e1) = 1.
    /// radii > 0, exponents in (0, 4] (the caller checks > 0; document behaviour above 4)
    ///
    /// Above 4 the shape is ever more star-like and the method stays sound
    /// (nothing in it depends on the exponent's range); the powers `2/e`
    /// approach 0 and the arms become needles thinner than the search's
    /// resolution (2⁻²⁴ of the ray's path through the box) near their tips,
    /// where hits may then be reported as touching or missed.
    pub fn new(radii: Vec3, exponents: [f64; 2]) -> Superquadric {
        debug_assert!(radii.cmpgt(Vec3::ZERO).all() && exponents.iter().all(|&e| e > 0.0));
        Superquadric {
            radii,
            p: 2.0 / exponents[1],
            q: 2.0 / exponents[0],
        }
    }

    /// `G` at `pos` (1 on the surface, < 1 inside).
    #[inline]
    fn level(&self, pos: Vec3) -> f64 {
        let s = pos / self.radii;
        norm(norm(s.x, s.z, self.p), s.y, self.q)
    }

    /// `G` and its gradient at `pos`.
    fn level_and_gradient(&self, pos: Vec3) -> (f64, Vec3) {
        let s = pos / self.radii;
        let r = norm(s.x, s.z, self.p);
        let g = norm(r, s.y, self.q);
        let dg_dr = partial(r, g, self.q);
        let d = Vec3::new(
            dg_dr * partial(s.x, r, self.p),
            partial(s.y, g, self.q),
            dg_dr * partial(s.z, r, self.p),
        );
        (g, d / self.radii)
    }

    fn clip(&self, ray: &Ray) -> Option<(f64, f64)> {
        let half = self.radii * (1.0 + CLIP_PAD);
        let inv = ray.dir.recip();
        let (mut ta, mut tb) = (ray.t_min, ray.t_max);
        for k in 0..3 {
            let (lo, hi) = if inv[k] < 0.0 {
                (half[k], -half[k])
            } else {
                (-half[k], half[k])
            };
            let near = (lo - ray.origin[k]) * inv[k];
            let far = (hi - ray.origin[k]) * inv[k];
            if near > ta {
                ta = near;
            }
            if far < tb {
                tb = far;
            }
        }
        (ta < tb && tb.is_finite()).then_some((ta, tb))
    }

    fn closest_root(&self, ray: &Ray) -> Option<Root> {
        let (ta, tb) = self.clip(ray)?;
        first_root(&Along { shape: self, ray }, ta, tb, ray.t_min).filter(|r| ray.accepts(r.t))
    }
}

/// `(|s|^p + |t|^p)^(1/p)`, as `m (1 + (n/m)^p)^(1/p)` with `m = max(|s|,
/// |t|)`, `n = min`: the larger term is 1, so nothing overflows and the
/// result keeps the larger magnitude's precision.
#[inline]
fn norm(s: f64, t: f64, p: f64) -> f64 {
    let (a, b) = (s.abs(), t.abs());
    let (m, n) = if a >= b { (a, b) } else { (b, a) };
    if m == 0.0 {
        return 0.0;
    }
    m * (1.0 + (n / m).powf(p)).powf(1.0 / p)
}

/// `∂N_p/∂s = sign(s) (|s|/N)^(p−1)` for `N = N_p(s, ·)`; the ratio is
/// taken as 0 where `N = 0`.
#[inline]
fn partial(s: f64, n: f64, p: f64) -> f64 {
    let ratio = if n > 0.0 { s.abs() / n } else { 0.0 };
    ratio.powf(p - 1.0).copysign(s)
}

/// `G − 1` along one ray.
struct Along<'a> {
    shape: &'a Superquadric,
    ray: &'a Ray,
}

impl AlongRay for Along<'_> {
    fn enclose(&self, ta: f64, tb: f64) -> Enclosure {
        let t = Interval::new(ta, tb);
        let (o, d, r) = (self.ray.origin, self.ray.dir, self.shape.radii);
        let coord = |k: usize| Slope {
            v: Interval::point(o[k]) + t * Interval::point(d[k]),
            d: Interval::point(d[k]),
        };
        let (x, y, z) = (coord(0), coord(1), coord(2));
        let scaled = |c: Slope, k: usize| c.div(Slope::constant(r[k])).abs();
        let (p, q) = (self.shape.p, self.shape.q);
        let xz = scaled(x, 0).powf(p).add(scaled(z, 2).powf(p)).powf(1.0 / p);
        let g = xz.powf(q).add(scaled(y, 1).powf(q)).powf(1.0 / q);
        let slope_sign_known = g.d.lo >= 0.0 || g.d.hi <= 0.0;
        Enclosure {
            value: g.v - Interval::point(1.0),
            monotone: slope_sign_known || magnitudes_move_together([(x.v, d.x), (y.v, d.y), (z.v, d.z)]),
        }
    }

    fn value(&self, t: f64) -> f64 {
        self.shape.level(self.ray.at(t)) - 1.0
    }

    fn value_and_slope(&self, t: f64) -> (f64, f64) {
        let (g, grad) = self.shape.level_and_gradient(self.ray.at(t));
        (g - 1.0, grad.dot(self.ray.dir))
    }
}

/// True when, over the piece, each coordinate keeps its sign and the
/// magnitudes `|x|, |y|, |z|` all grow or all shrink (a constant one goes
/// either way): then `G`, increasing in each magnitude, is monotone.
fn magnitudes_move_together(axes: [(Interval, f64); 3]) -> bool {
    let (mut grows, mut shrinks) = (false, false);
    for (c, d) in axes {
        if d == 0.0 {
            continue;
        }
        let sign = if c.lo >= 0.0 {
            1.0
        } else if c.hi <= 0.0 {
            -1.0
        } else {
            return false;
        };
        if sign * d > 0.0 {
            grows = true;
        } else {
            shrinks = true;
        }
    }
    !(grows && shrinks)
}

impl Shape for Superquadric {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let root = self.closest_root(ray)?;
        let point = ray.at(root.t);
        let (_, gradient) = self.level_and_gradient(point);
        let outward = unit_or(point, Vec3::Y);
        let normal = unit_or(gradient, outward);
        let along = max_abs(ray.dir);
        // Rounding of ray.at(t), and G's few ulps of noise near 1 turned
        // into a distance (|∇G| ≥ 1/|p| by homogeneity: ≤ |radii| per ulp).
        let rounding =
            ERROR_SCALE * (max_abs(ray.origin) + root.t.abs() * along + max_abs(point) + max_abs(self.radii));
        let error = root.width * along + rounding;
        let u = 0.5 + outward.x.atan2(outward.z) / (2.0 * PI);
        let v = 1.0 - outward.y.clamp(-1.0, 1.0).acos() / PI;
        Some(Hit::new(root.t, point, error, normal, Vec2::new(u, v)))
    }

    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.closest_root(ray).map(|r| r.t)
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.closest_root(ray).is_some()
    }

    fn bounds(&self) -> Aabb {
        Aabb::new(-self.radii, self.radii)
    }

    fn is_closed(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::test_util::*;
    use crate::shapes::Sphere;

    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn vec(&mut self, h: Vec3) -> Vec3 {
            (Vec3::new(self.next(), self.next(), self.next()) * 2.0 - 1.0) * h
        }
    }

    const RADII: Vec3 = Vec3::new(1.0, 2.0, 0.5);

    /// The first sign change of `G − 1` on a dense sampling of the ray
    /// through the (padded) box: the interval of samples holding it.
    fn brute_force_first_change(s: &Superquadric, ray: &Ray) -> Option<(f64, f64)> {
        let (ta, tb) = s.clip(ray)?;
        let n = 100_000;
        let f = |t: f64| s.level(ray.at(t)) - 1.0;
        let mut prev = (ta, f(ta));
        for i in 1..=n {
            let t = ta + (tb - ta) * i as f64 / n as f64;
            let v = f(t);
            if (prev.1 > 0.0) != (v > 0.0) {
                return Some((prev.0, t));
            }
            prev = (t, v);
        }
        None
    }

    /// [1, 1] is the ellipsoid: the unit sphere in scaled space (t is kept
    /// by scaling the direction too).
    #[test]
    fn unit_exponents_are_the_ellipsoid() {
        let s = Superquadric::new(RADII, [1.0, 1.0]);
        let sphere = Sphere::new(Vec3::ZERO, 1.0);
        let mut rng = Rng(1);
        let (mut hits, mut misses) = (0, 0);
        for k in 0..3000 {
            let origin = if k % 3 == 0 {
                rng.vec(RADII * 0.55)
            } else {
                rng.vec(RADII * 5.0)
            };
            let dir = (rng.vec(RADII * 1.3) - origin) * (0.1 + rng.next() * 3.0);
            let ray = Ray::new(origin, dir);
            let scaled = Ray::new(origin / RADII, dir / RADII);
            let u = scaled.dir.normalize();
            let miss = (scaled.origin - u * scaled.origin.dot(u)).length();
            if (miss - 1.0).abs() < 1e-6 {
                continue;
            }
            match (sphere.intersect_t(&scaled), s.intersect(&ray)) {
                (Some(a), Some(h)) => {
                    assert!((a - h.t).abs() <= 1e-9 * a, "{k}: {a} vs {}", h.t);
                    assert_valid_hit(&h);
                    hits += 1;
                }
                (None, None) => misses += 1,
                (a, b) => panic!("{k}: ellipsoid {a:?}, superquadric {b:?} {ray:?}"),
            }
            assert_eq!(s.intersect_t(&ray), s.intersect(&ray).map(|h| h.t));
        }
        assert!(hits > 1000 && misses > 300, "{hits} / {misses}");
    }

    /// [0.1, 0.1] is nearly the box: hits near the faces' middles (other
    /// coordinates within 0.6 of the radii, where the surface bulges by at
    /// most 2·0.6²⁰/20 ≈ 4e-6 and tilts by 0.6¹⁹ ≈ 6e-5 in scaled space) lie within 1e-5
    /// of the face with nearly its normal, those near edges and corners on the
    /// rounded edge (the largest scaled coordinate above 3^(−1/20)).
    #[test]
    fn small_exponents_are_nearly_a_box() {
        let s = Superquadric::new(RADII, [0.1, 0.1]);
        let mut rng = Rng(2);
        for k in 0..600 {
            let axis = k % 3;
            let mut origin = rng.vec(RADII * 0.6);
            origin[axis] = -3.0 * RADII[axis];
            let mut dir = Vec3::ZERO;
            dir[axis] = 1.0;
            let h = s.intersect(&Ray::new(origin, dir)).unwrap();
            assert!((h.point[axis] / RADII[axis] + 1.0).abs() < 1e-5, "{:?}", h.point);
            let mut n = Vec3::ZERO;
            n[axis] = -1.0;
            assert!(close(h.geometric_normal, n, 1e-3), "{:?}", h.geometric_normal);
            // Towards the edges and corners.
            let target = rng.vec(RADII * 0.999);
            if s.level(target) >= 1.0 {
                continue; // in the rounding of an edge or corner
            }
            let origin = rng.vec(RADII * 4.0);
            if let Some(h) = s.intersect(&Ray::new(origin, target - origin)) {
                assert!((s.level(h.point) - 1.0).abs() < 1e-12);
                assert!((h.point / RADII).abs().max_element() > 3f64.powf(-0.05) - 1e-9);
                assert_valid_hit(&h);
            } else {
                panic!("aimed inside the box near its surface, missed: {origin} → {target}");
            }
        }
    }

    /// A ray along z past the rounded x–y edge of [0.1, 0.1], where the
    /// edge is at u = w = 2^(−1/20): 1e-7 inside it hits (where a dense
    /// sampling changes sign), 1e-7 outside it misses.
    #[test]
    fn grazing_a_rounded_edge() {
        let s = Superquadric::new(RADII, [0.1, 0.1]);
        let edge = 2f64.powf(-0.05);
        for (offset, hits) in [(-1e-7, true), (1e-7, false)] {
            let k = edge * (1.0 + offset);
            let ray = Ray::new(Vec3::new(k * RADII.x, k * RADII.y, -2.0), Vec3::Z);
            let got = s.intersect(&ray);
            assert_eq!(got.is_some(), hits, "offset {offset}: {got:?}");
            if let Some(h) = got {
                let (lo, hi) = brute_force_first_change(&s, &ray).unwrap();
                assert!(h.t >= lo - 1e-12 && h.t <= hi + 1e-12, "{} not in [{lo}, {hi}]", h.t);
                assert_valid_hit(&h);
            }
        }
    }

    /// Exponents 2 and 4 (an octahedron and star shapes with concave arms):
    /// rays aimed between the arms agree with a dense sampling of G: no
    /// hit before the first sampled sign change, and a hit by its end.
    #[test]
    fn star_shapes_agree_with_dense_sampling() {
        let mut rng = Rng(3);
        let (mut hits, mut misses) = (0, 0);
        for exponents in [[2.0, 2.0], [4.0, 4.0], [4.0, 2.0], [2.0, 4.0], [4.0, 0.5]] {
            let s = Superquadric::new(RADII, exponents);
            for _ in 0..60 {
                let origin = rng.vec(RADII * 3.0);
                // Between the arms: around the diagonals, at various depths.
                let target = Vec3::new(rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.5).signum()
                    * RADII
                    * (0.05 + 0.6 * rng.next());
                let ray = Ray::new(origin, target - origin);
                let got = s.intersect(&ray);
                match (brute_force_first_change(&s, &ray), got) {
                    (Some((_, hi)), Some(h)) => {
                        assert!(h.t <= hi + 1e-12, "{exponents:?}: {} after the change at {hi}", h.t);
                        assert!((s.level(h.point) - 1.0).abs() < 1e-9, "{exponents:?}");
                        hits += 1;
                    }
                    (None, None) => misses += 1,
                    (None, Some(h)) => {
                        // Only a pair of crossings between two samples.
                        assert!((s.level(h.point) - 1.0).abs() < 1e-9, "{exponents:?}: {h:?}");
                    }
                    (Some(c), None) => panic!("{exponents:?}: missed the change at {c:?}: {ray:?}"),
                }
            }
        }
        assert!(hits > 50 && misses > 30, "{hits} hits, {misses} misses");
    }

    /// From inside, every ray hits, for every shape, with the normal
    /// facing away from the inside (the ray leaves).
    #[test]
    fn rays_from_inside_always_hit() {
        let mut rng = Rng(4);
        for exponents in [[0.1, 0.1], [0.1, 4.0], [1.0, 1.0], [2.5, 0.3], [4.0, 4.0]] {
            let s = Superquadric::new(RADII, exponents);
            for _ in 0..300 {
                let origin = rng.vec(RADII);
                if s.level(origin) >= 0.999 {
                    continue;
                }
                let dir = rng.vec(Vec3::ONE) * 10f64.powf(rng.next() * 4.0 - 2.0);
                let h = s.intersect(&Ray::new(origin, dir)).expect("from inside");
                assert!(h.geometric_normal.dot(dir) >= 0.0, "{exponents:?}: {h:?}");
                assert!((s.level(h.point) - 1.0).abs() < 1e-9);
                assert_valid_hit(&h);
            }
        }
    }

    /// Away from creases the normal is the normalised gradient of G (by
    /// central differences).
    #[test]
    fn normals_are_normalised_gradients() {
        let mut rng = Rng(5);
        for exponents in [[0.3, 0.3], [1.0, 2.0], [3.0, 0.7], [4.0, 4.0]] {
            let s = Superquadric::new(RADII, exponents);
            let mut checked = 0;
            for _ in 0..1000 {
                let origin = rng.vec(RADII * 4.0);
                let Some(h) = s.intersect(&Ray::new(origin, rng.vec(RADII * 0.5) - origin)) else {
                    continue;
                };
                if (h.point / RADII).abs().min_element() < 0.05 {
                    continue;
                }
                let e = 1e-7;
                let d = |a: Vec3| (s.level(h.point + a * e) - s.level(h.point - a * e)) / (2.0 * e);
                let fd = Vec3::new(d(Vec3::X), d(Vec3::Y), d(Vec3::Z)).normalize();
                assert!(close(h.geometric_normal, fd, 1e-5), "{exponents:?}: {h:?} vs {fd}");
                checked += 1;
            }
            assert!(checked > 30, "{exponents:?}: {checked}");
        }
    }

    /// Creases: axis tips, poles and the coordinate planes, where a power
    /// is singular or a gradient component 0/0: normals finite and unit.
    #[test]
    fn normals_are_finite_at_creases() {
        for exponents in [[0.1, 0.1], [4.0, 4.0], [4.0, 0.1], [0.1, 4.0], [3.0, 3.0], [1.0, 1.0]] {
            let s = Superquadric::new(RADII, exponents);
            let mut rays = vec![];
            for axis in 0..3 {
                let mut o = Vec3::ZERO;
                o[axis] = 5.0;
                rays.push(Ray::new(o, -o)); // tip or pole
                rays.push(Ray::new(Vec3::ZERO, o)); // from the centre
                let mut beside = Vec3::splat(0.2) * RADII;
                beside[axis] = 0.0; // in a coordinate plane
                rays.push(Ray::new(beside + o, -o));
            }
            rays.push(Ray::new(Vec3::new(0.0, 0.3, -5.0), Vec3::Z)); // in the plane x = 0
            for ray in rays {
                let h = s.intersect(&ray).unwrap_or_else(|| panic!("{exponents:?}: {ray:?}"));
                assert_valid_hit(&h);
                assert!(h.uv.is_finite());
            }
        }
    }

    #[test]
    fn misses_and_bounds() {
        let s = Superquadric::new(RADII, [4.0, 4.0]);
        assert_eq!(s.bounds(), Aabb::new(-RADII, RADII));
        assert!(s.is_closed());
        // Beside the box; pointing away; stopped short.
        assert!(s.intersect(&Ray::new(Vec3::new(-5.0, 2.5, 0.0), Vec3::X)).is_none());
        assert!(s.intersect(&Ray::new(Vec3::new(-5.0, 0.0, 0.0), -Vec3::X)).is_none());
        assert!(s
            .intersect(&Ray::segment(Vec3::new(-5.0, 0.0, 0.0), Vec3::X, 3.9))
            .is_none());
        // A star between its arms: the diagonal ray at 0.3 of the radii
        // passes outside the concave faces.
        let diagonal = Ray::new(Vec3::new(0.3, 0.3, -5.0) * RADII, Vec3::Z);
        assert!(s.intersect(&diagonal).is_none());
        // Two crossings through the middle of the arm along x.
        let through = Ray::new(Vec3::new(-5.0, 0.01, 0.01), Vec3::X);
        assert_eq!(s.crossings(&through), 2);
    }
}
