//! Implicit surface: the zero set `f(x, y, z) = 0` of an expression (see
//! [`Expr`]), clipped to a box.
//!
//! Method: the box is first shrunk to the part where `f` can vanish (its
//! interval extension on cells of 1/16 of the box, [`tight_bounds`]); the
//! ray is clipped to that box, and the first root of `f(o + t·d)` on that
//! segment is found in one of three ways.
//!
//! - A polynomial of degree ≤ 4 (tori, the tangle cube, spheres) is a
//!   polynomial of degree ≤ 4 along the ray too: the expression is run
//!   once per ray on truncated power series in `s = t − ta` about the
//!   segment's start (`Expr::polynomial_along`, plain `f64`, a few hundred
//!   operations), and the quartic is solved on `[0, tb − ta]` by the
//!   torus's solver ([`first_quartic_root_in`], bracketed Newton on the
//!   monotone pieces between the derivative's roots; see `math::roots`).
//!   It was the interval search below on interval polynomials; on the
//!   tangle cube a closest-hit call now takes 4 700 instructions (was
//!   29 300) and a shadow call 3 950 (was 19 900), for the same 8-bit
//!   images of the surface scenes.
//! - A `min` of such polynomials (a union of solids, e.g. a blend of two
//!   spheres; up to four pieces, `Expr::union_pieces`), on a segment that
//!   starts outside every piece: the union is entered where the first
//!   piece is, so each piece is solved as above and the least root wins.
//!   A segment that starts inside a piece leaves the union only where it
//!   has left every piece: the interval search below takes it.
//! - Any other expression goes to interval subdivision
//!   ([`interval_search`](crate::math::interval_search)): a piece of the
//!   segment whose enclosure excludes 0 is dropped, one whose derivative
//!   enclosure excludes 0 is settled by its end values, the rest are
//!   halved, near half first. Where the expression is defined on the whole
//!   line (no `sqrt` or real powers: the gyroids, `min` blends) the
//!   enclosure is the natural interval extension over the box enclosing
//!   the piece, with `df/dt` alongside (forward mode on intervals),
//!   intersected with the mean-value form `f(m) + f'·(t − m)` (the value
//!   at the midpoint enclosed in the same pass); elsewhere the natural
//!   extension and its derivative alone.
//!
//! Shadow rays ([`Shape::occluded`]) run [`any_quartic_root_in`] or
//! [`any_root`]: the same searches, ended at the first sign change among
//! the points they take (both ends, the knots or split points) or the
//! first piece that would be resolved as a root, without refining it.
//!
//! Guarantees of the interval search: as long as `f` is continuous in the
//! box, no root is skipped, however thin the feature (a sheet
//! `abs(x) - 1e-4` in a box of size 10 is hit at every angle); a crossing
//! is refined to a few ulps of `t`. Tangential roots (touching without a
//! sign change) are reported when the enclosure stays around 0 down to the
//! bottom width, 2⁻²⁴ of the ray's path through the box, and so are near
//! misses within the enclosure's overestimation at that width; two roots
//! closer than that width may merge or vanish. At most
//! [`MAX_ENCLOSURES`](crate::math::interval_search::MAX_ENCLOSURES) pieces
//! are examined per ray: when a pathological function exhausts that, the
//! nearest piece still in doubt is reported as the hit, with its width in
//! the error bound (a visible artefact, never a hang). See
//! [`interval_search`](crate::math::interval_search) for the details.
//!
//! Guarantees of the polynomial solve: those of the quartic solver on the
//! computed coefficients (every sign change whose values clear Horner's
//! rounding bound is found, polished to a few ulps; a tangent ray is found
//! at the critical point), and the coefficients are the expression's own
//! up to a few roundings per term: the constant term is `eval`'s value at
//! the segment's start, bit for bit, so a ray leaving the surface from a
//! point off it by more than the rounding of `f` there sees no root at its
//! start.
//!
//! Normal: the normalised gradient (`eval_gradient`), pointing to
//! increasing `f`, so a function positive outside (`x^2+y^2+z^2-1`) gives
//! outward normals; where the gradient vanishes or is not finite the normal
//! falls back to `-dir` (unit, never NaN). `point_error` adds the bracket's
//! width times `|d|`, the rounding of `ray.at(t)`, and the rounding noise
//! of `f` at the point (the width of the point's interval evaluation)
//! divided by `|∇f|`: how far the computed zero may sit from the true one.
//!
//! (u, v): the hit's x and y across the box, each in [0, 1].
//!
//! Not closed: `is_closed()` is false, because a surface clipped to a box
//! is in general open (a sphere cut by the box has a hole), and nothing
//! here checks whether the zero set closes inside the box.

use super::{Candidate, Shape};
use crate::geometry::cell_search::shrink_to_cells;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::expr::MAX_UNION;
use crate::math::interval_search::{any_root, first_root, AlongRay, Enclosure, Root, RootKind};
use crate::math::roots::{any_quartic_root_in, first_quartic_root_in};
use crate::math::{max_abs, Expr, ExprError, Interval, Vec2, Vec3, ERROR_SCALE};

/// The surface `f = 0` inside a box.
#[derive(Clone, Debug)]
pub struct Implicit {
    function: Expr,
    /// The box as given: what (u, v) measure across.
    given: Aabb,
    /// The part of it where the surface can be ([`tight_bounds`]): what
    /// rays are clipped to and the BVH sees.
    bounds: Aabb,
}

/// An enclosure of `f` over the cell `[min, max]`: the natural interval
/// extension, cut down, where the function is defined on the whole line,
/// by the mean-value form `f(m) + Σ ∂ₖf(cell)·(xₖ − mₖ)` about the cell's
/// middle `m` (the partial derivatives enclosed by forward mode on the
/// cell; the same argument as [`Expr::eval_centred`]'s). The natural
/// extension of a torus's quartic keeps cells far from it (the same
/// variable enters several times); the mean-value form's excess shrinks
/// with the square of the cell's size.
fn enclose_cell(f: &Expr, min: Vec3, max: Vec3, fine: bool) -> Interval {
    let cell = [0, 1, 2].map(|k| Interval::new(min[k], max[k]));
    let natural = f.eval_interval(cell[0], cell[1], cell[2]);
    if !fine || natural.lo > 0.0 || natural.hi < 0.0 || !f.has_mean_value_form() {
        return natural;
    }
    let m = 0.5 * (min + max);
    let mut mean = f.eval_interval(Interval::point(m.x), Interval::point(m.y), Interval::point(m.z));
    for k in 0..3 {
        let mut axis = Vec3::ZERO;
        axis[k] = 1.0;
        let (_, partial) = f.eval_interval_slope(cell[0], cell[1], cell[2], axis);
        mean = mean + partial * (cell[k] - Interval::point(m[k]));
    }
    let (lo, hi) = (natural.lo.max(mean.lo), natural.hi.min(mean.hi));
    if lo <= hi {
        Interval::new(lo, hi)
    } else {
        // Disjoint only through a NaN or an overflow: the natural one.
        natural
    }
}

/// Halvings per axis of [`tight_bounds`]: cells of 1/16 of the box.
const TIGHT_DEPTH: u32 = 4;

/// The box around the part of `b` where `f` can vanish
/// ([`shrink_to_cells`] with [`enclose_cell`], cells of 1/16 of the box):
/// no zero of `f` lies in a cell left out, as the enclosures are never
/// too narrow. A torus's box then shrinks to about twice its height and a
/// blend of two spheres to their reach: far fewer rays reach the root
/// finder, and those that do have shorter segments to search.
fn tight_bounds(f: &Expr, b: Aabb) -> Aabb {
    shrink_to_cells(b, TIGHT_DEPTH, |min, max, level| {
        let v = enclose_cell(f, min, max, level >= 2);
        (!(v.lo.is_nan() || v.hi.is_nan())).then_some(!(v.lo > 0.0 || v.hi < 0.0))
    })
}

impl Implicit {
    /// surface f = 0 of `function` (x, y, z in object space), clipped to `bounds`
    /// (caller guarantees min < max on every axis, finite).
    pub fn new(function: &str, bounds: Aabb) -> Result<Implicit, ExprError> {
        let function = Expr::parse(function)?;
        Ok(Implicit {
            bounds: tight_bounds(&function, bounds),
            given: bounds,
            function,
        })
    }

    /// The part of the ray's interval inside the box, `[ta, tb]` with
    /// `ta ≥ t_min`, or `None`. Parallel rays as in `AaBox`: a NaN distance
    /// (origin in a slab's plane) never wins a comparison.
    fn clip(&self, ray: &Ray) -> Option<(f64, f64)> {
        let inv = ray.dir.recip();
        let (mut ta, mut tb) = (ray.t_min, ray.t_max);
        for a in 0..3 {
            let (lo, hi) = if inv[a] < 0.0 {
                (self.bounds.max[a], self.bounds.min[a])
            } else {
                (self.bounds.min[a], self.bounds.max[a])
            };
            let near = (lo - ray.origin[a]) * inv[a];
            let far = (hi - ray.origin[a]) * inv[a];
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
        let root_at = |s: f64| Root {
            t: ta + s,
            // Polished to a few ulps of s by the solver.
            width: 4.0 * f64::EPSILON * s,
            kind: RootKind::Crossing,
        };
        let accepts = |s: f64| ray.accepts(ta + s);
        if let Some((c, len)) = self.polynomial_along(ray, ta, tb) {
            return first_quartic_root_in(c, 0.0, len, accepts).map(root_at);
        }
        if let Some((pieces, n, len)) = self.union_along(ray, ta, tb) {
            let first = pieces[..n]
                .iter()
                .filter_map(|&c| first_quartic_root_in(c, 0.0, len, accepts));
            return first.min_by(f64::total_cmp).map(root_at);
        }
        let along = Along::new(&self.function, ray);
        first_root(&along, ta, tb, ray.t_min).filter(|r| ray.accepts(r.t))
    }

    /// For a polynomial of degree ≤ 4: `f(ray.at(ta) + s·dir)` as a
    /// quartic in `s` (coefficients highest first, as the solvers take
    /// them), and the segment's length in `s`. `None` also where the
    /// coefficients overflow (`(1e200*x)^2 - 1`) or all vanish (`x - x`,
    /// zero everywhere): the interval search handles those.
    #[inline]
    fn polynomial_along(&self, ray: &Ray, ta: f64, tb: f64) -> Option<([f64; 5], f64)> {
        Some((quartic_along(&self.function, ray.at(ta), ray.dir)?, tb - ta))
    }

    /// For a union of polynomials (`min(p₁, …, pₖ)`, see
    /// `Expr::union_pieces`) and a segment that starts outside every piece
    /// (each `pᵢ > 0` at `ta`): each piece along the segment as in
    /// [`Implicit::polynomial_along`], their number and the segment's
    /// length. The union is entered where the first piece is, so its first
    /// root is the least of the pieces' first roots (and a touching root
    /// of a piece is one of the union). `None` for a segment that starts
    /// inside or on a piece (the union's exit needs every piece), or where
    /// a piece's coefficients fail as in `polynomial_along`: the interval
    /// search takes those.
    #[inline]
    fn union_along(&self, ray: &Ray, ta: f64, tb: f64) -> Option<([[f64; 5]; MAX_UNION], usize, f64)> {
        let pieces = self.function.union_pieces();
        if pieces.is_empty() {
            return None;
        }
        let start = ray.at(ta);
        let mut out = [[0.0; 5]; MAX_UNION];
        for (slot, piece) in out.iter_mut().zip(pieces) {
            // c[4], the constant term, is the piece's value at the start.
            *slot = quartic_along(piece, start, ray.dir).filter(|c| c[4] > 0.0)?;
        }
        Some((out, pieces.len(), tb - ta))
    }

    /// The hit for a root of this ray.
    fn hit_at(&self, ray: &Ray, root: Root) -> Hit {
        let point = ray.at(root.t);
        let (_, gradient) = self.function.eval_gradient(point);
        let normal = unit_or(gradient, unit_or(-ray.dir, Vec3::Y));
        let noise = {
            let [x, y, z] = [point.x, point.y, point.z].map(Interval::point);
            let spread = self.function.eval_interval(x, y, z).width() / gradient.length();
            if spread.is_finite() {
                spread
            } else {
                0.0
            }
        };
        let along = max_abs(ray.dir);
        let rounding = ERROR_SCALE * (max_abs(ray.origin) + root.t.abs() * along + max_abs(point));
        let error = root.width * along + rounding + noise;
        let extent = self.given.extent();
        let across = |k: usize| ((point[k] - self.given.min[k]) / extent[k]).clamp(0.0, 1.0);
        Hit::new(root.t, point, error, normal, Vec2::new(across(0), across(1)))
    }
}

/// `f(start + s·dir)` for a polynomial `f` of degree ≤ 4, as a quartic in
/// `s` (coefficients highest first, as the solvers take them); `None`
/// where `f` is no such polynomial, or its coefficients overflow or all
/// vanish.
#[inline]
fn quartic_along(f: &Expr, start: Vec3, dir: Vec3) -> Option<[f64; 5]> {
    let [c0, c1, c2, c3, c4] = f.polynomial_along(start, dir)?;
    let c = [c4, c3, c2, c1, c0];
    (c.iter().all(|x| x.is_finite()) && c.iter().any(|&x| x != 0.0)).then_some(c)
}

/// The function along one ray (for the interval search: the expressions
/// that are not polynomials of degree ≤ 4).
struct Along<'a> {
    function: &'a Expr,
    ray: &'a Ray,
    /// Use the mean-value form (where the expression allows it).
    centred: bool,
}

impl<'a> Along<'a> {
    fn new(function: &'a Expr, ray: &'a Ray) -> Self {
        Self {
            function,
            ray,
            centred: function.has_mean_value_form(),
        }
    }
}

impl AlongRay for Along<'_> {
    #[inline]
    fn enclose(&self, ta: f64, tb: f64) -> Enclosure {
        let t = Interval::new(ta, tb);
        let (o, d) = (self.ray.origin, self.ray.dir);
        let at = |t: Interval, k: usize| Interval::point(o[k]) + t * Interval::point(d[k]);
        let [x, y, z] = [0, 1, 2].map(|k| at(t, k));
        if !self.centred {
            let (value, slope) = self.function.eval_interval_slope(x, y, z, d);
            return Enclosure {
                value,
                monotone: slope.lo >= 0.0 || slope.hi <= 0.0,
            };
        }
        let m = ta + 0.5 * (tb - ta);
        let centre = [0, 1, 2].map(|k| at(Interval::point(m), k));
        let (natural, slope, at_centre) = self.function.eval_centred(x, y, z, centre, d);
        let mean_value = at_centre + slope * (t - Interval::point(m));
        // Both hold the function's range (the natural one also the
        // computed values), so their intersection does; it is never empty
        // unless both are (an expression undefined all over the segment).
        let value = Interval {
            lo: natural.lo.max(mean_value.lo),
            hi: natural.hi.min(mean_value.hi),
        };
        Enclosure {
            value,
            monotone: slope.lo >= 0.0 || slope.hi <= 0.0,
        }
    }

    #[inline]
    fn value(&self, t: f64) -> f64 {
        self.function.eval(self.ray.at(t))
    }

    #[inline]
    fn value_and_slope(&self, t: f64) -> (f64, f64) {
        let (v, g) = self.function.eval_gradient(self.ray.at(t));
        (v, g.dot(self.ray.dir))
    }
}

/// `g` scaled to unit length; infinite components dominate (±1 each, the
/// finite ones 0), NaN ones count as 0, and `fallback` (unit) stands in
/// for a zero vector. Never NaN.
pub(crate) fn unit_or(g: Vec3, fallback: Vec3) -> Vec3 {
    let g = if g.is_finite() {
        g
    } else {
        let pick = |c: f64| if c.is_infinite() { c.signum() } else { 0.0 };
        let inf = Vec3::new(pick(g.x), pick(g.y), pick(g.z));
        if inf == Vec3::ZERO {
            Vec3::new(finite_or_zero(g.x), finite_or_zero(g.y), finite_or_zero(g.z))
        } else {
            inf
        }
    };
    let m = max_abs(g);
    if m > 0.0 {
        (g / m).normalize()
    } else {
        fallback
    }
}

fn finite_or_zero(c: f64) -> f64 {
    if c.is_finite() {
        c
    } else {
        0.0
    }
}

impl Shape for Implicit {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let root = self.closest_root(ray)?;
        Some(self.hit_at(ray, root))
    }

    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.closest_root(ray).map(|r| r.t)
    }

    /// See [`Candidate::of_root`].
    fn intersect_candidate(&self, ray: &Ray) -> Option<Candidate> {
        self.closest_root(ray).map(Candidate::of_root)
    }

    fn hit_from(&self, ray: &Ray, candidate: &Candidate) -> Option<Hit> {
        Some(self.hit_at(ray, candidate.root()))
    }

    /// [`any_root`]: true exactly when [`Shape::intersect`] would hit,
    /// without refining the root.
    fn occluded(&self, ray: &Ray) -> bool {
        let Some((ta, tb)) = self.clip(ray) else {
            return false;
        };
        let accepts = |s: f64| ray.accepts(ta + s);
        if let Some((c, len)) = self.polynomial_along(ray, ta, tb) {
            return any_quartic_root_in(c, 0.0, len, accepts);
        }
        if let Some((pieces, n, len)) = self.union_along(ray, ta, tb) {
            return pieces[..n].iter().any(|&c| any_quartic_root_in(c, 0.0, len, accepts));
        }
        let along = Along::new(&self.function, ray);
        any_root(&along, ta, tb, ray.t_min)
    }

    fn bounds(&self) -> Aabb {
        self.bounds
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::test_util::*;
    use crate::shapes::Sphere;

    fn cube(h: f64) -> Aabb {
        Aabb::new(Vec3::splat(-h), Vec3::splat(h))
    }

    fn implicit(f: &str, bounds: Aabb) -> Implicit {
        Implicit::new(f, bounds).unwrap()
    }

    /// The tight box holds the surface, reaches within a cell of its
    /// extremes, and is the given box when nothing vanishes in it.
    #[test]
    fn tight_bounds_hold_the_surface_and_little_else() {
        let cube = Aabb::new(Vec3::splat(-2.2), Vec3::splat(2.2));
        let cell = 4.4 / 16.0;
        // A torus (R = 1.6, r = 0.5) about Y: |y| ≤ 0.5, |x|, |z| ≤ 2.1.
        let torus = implicit("(x^2 + y^2 + z^2 + 1.6^2 - 0.5^2)^2 - 4*1.6^2*(x^2 + z^2)", cube);
        let b = torus.bounds();
        assert!(b.max.y >= 0.5 && b.max.y <= 0.5 + 3.0 * cell, "{b:?}");
        assert!(b.min.y <= -0.5 && b.min.y >= -0.5 - 3.0 * cell, "{b:?}");
        assert!(b.max.x >= 2.1 && b.max.x <= 2.1 + cell, "{b:?}");
        for i in 0..1000 {
            let (theta, phi) = (i as f64 * 0.37, i as f64 * 1.13);
            let radial = Vec3::new(theta.sin(), 0.0, theta.cos());
            let p = (1.6 + 0.5 * phi.cos()) * radial + Vec3::new(0.0, 0.5 * phi.sin(), 0.0);
            assert!(p.cmpge(b.min).all() && p.cmple(b.max).all(), "{p} outside {b:?}");
        }
        // (u, v) still measure across the given box.
        let h = torus.intersect(&Ray::new(Vec3::new(0.0, 5.0, 1.6), -Vec3::Y)).unwrap();
        assert!(
            (h.uv.x - 0.5).abs() < 1e-9 && (h.uv.y - (0.5 + 0.5 / 4.4)).abs() < 1e-9,
            "{:?}",
            h.uv
        );
        // Two spheres: x ∈ [−1, 1.2 + √0.5], |y|, |z| ≤ 1.
        let blend = implicit("min(x^2 + y^2 + z^2 - 1, (x - 1.2)^2 + y^2 + z^2 - 0.5)", cube);
        let b = blend.bounds();
        assert!(b.min.x <= -1.0 && b.min.x >= -1.0 - 2.0 * cell, "{b:?}");
        assert!(
            b.max.x >= 1.2 + 0.5f64.sqrt() && b.max.x <= 1.2 + 0.5f64.sqrt() + 2.0 * cell,
            "{b:?}"
        );
        // Nothing vanishes: the box as given (and no hit).
        let none = implicit("x^2 + y^2 + z^2 + 1", cube);
        assert_eq!(none.bounds(), cube);
        assert!(none.intersect(&Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z)).is_none());
        // A gyroid fills its box.
        let gyroid = implicit("sin(2*x)*cos(2*y) + sin(2*y)*cos(2*z) + sin(2*z)*cos(2*x)", cube);
        assert_eq!(gyroid.bounds(), cube);
    }

    /// A small deterministic generator.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn vec(&mut self, h: f64) -> Vec3 {
            Vec3::new(self.next(), self.next(), self.next()) * 2.0 * h - h
        }
    }

    /// The unit sphere agrees with `Sphere` for rays from outside and
    /// inside, with non-unit directions; lines within 1e-6 of tangency
    /// (where the enclosure's resolution decides) are skipped.
    #[test]
    fn sphere_agrees_with_sphere() {
        let f = implicit("x^2 + y^2 + z^2 - 1", cube(2.0));
        let s = Sphere::new(Vec3::ZERO, 1.0);
        let mut rng = Rng(11);
        let (mut hits, mut misses) = (0, 0);
        for k in 0..3000 {
            let origin = if k % 3 == 0 { rng.vec(0.9) } else { rng.vec(6.0) };
            let target = rng.vec(1.5);
            let dir = (target - origin).normalize_or(Vec3::X) * (0.01 + rng.next() * 10.0);
            let ray = Ray::new(origin, dir);
            let u = dir.normalize();
            let miss_distance = (origin - u * origin.dot(u)).length();
            if (miss_distance - 1.0).abs() < 1e-6 {
                continue;
            }
            match (s.intersect(&ray), f.intersect(&ray)) {
                (Some(a), Some(b)) => {
                    assert!((a.t - b.t).abs() <= 1e-9 * a.t, "{k}: {} vs {} {ray:?}", a.t, b.t);
                    assert!(close(a.geometric_normal, b.geometric_normal, 1e-7), "{k}");
                    assert_valid_hit(&b);
                    hits += 1;
                }
                (None, None) => misses += 1,
                (a, b) => panic!("{k}: sphere {a:?}, implicit {b:?}, {ray:?}"),
            }
            assert_eq!(f.intersect_t(&ray), f.intersect(&ray).map(|h| h.t));
        }
        assert!(hits > 1000 && misses > 300, "{hits} hits, {misses} misses");
    }

    /// A sheet 2e-4 thick in a box of size 10, crossed at steep and
    /// shallow angles: a stepping search with steps above 2e-4 would skip it.
    #[test]
    fn thin_sheet_is_hit_at_every_angle() {
        let f = implicit("abs(x) - 1e-4", cube(5.0));
        let mut rng = Rng(3);
        for _ in 0..500 {
            let origin = Vec3::new(-4.9, 0.0, 0.0) + rng.vec(4.0).with_x(0.0);
            let target = Vec3::new(0.0, rng.next() * 2.0 - 1.0, rng.next() * 2.0 - 1.0);
            let ray = Ray::new(origin, target - origin);
            let h = f.intersect(&ray).expect("the sheet is hit");
            assert!((h.point.x + 1e-4).abs() < 1e-12, "{:?}", h.point);
            assert!(close(h.geometric_normal, -Vec3::X, 1e-12));
            assert_valid_hit(&h);
        }
    }

    /// A sphere of radius 1e-3 in a box of size 10: every ray aimed at it
    /// hits it where `Sphere` does.
    #[test]
    fn tiny_sphere_is_found() {
        let c = Vec3::new(1.234, -2.1, 0.7);
        let f = implicit("(x-1.234)^2 + (y+2.1)^2 + (z-0.7)^2 - 1e-6", cube(5.0));
        let s = Sphere::new(c, 1e-3);
        let mut rng = Rng(8);
        for _ in 0..300 {
            let origin = rng.vec(4.9);
            let target = c + rng.vec(0.0005);
            let ray = Ray::new(origin, target - origin);
            let a = s.intersect(&ray).unwrap();
            let b = f.intersect(&ray).expect("the tiny sphere is hit");
            assert!((a.t - b.t).abs() <= 1e-9 * a.t, "{} vs {}", a.t, b.t);
        }
    }

    /// The torus around Y (R = 2, r = 0.5) as a quartic: known depths,
    /// through the hole and from inside the hole.
    #[test]
    fn torus_depths() {
        let f = implicit("(x^2+y^2+z^2+2^2-0.5^2)^2 - 4*2^2*(x^2+z^2)", cube(3.0));
        let t = |o: Vec3, d: Vec3| f.intersect_t(&Ray::new(o, d));
        let near = |got: Option<f64>, want: f64| got.is_some_and(|g| (g - want).abs() < 1e-12);
        assert!(near(t(Vec3::new(-5.0, 0.0, 0.0), Vec3::X), 2.5));
        assert!(near(t(Vec3::new(2.0, 5.0, 0.0), -Vec3::Y), 4.5));
        assert!(near(t(Vec3::ZERO, Vec3::X), 1.5), "from the hole");
        assert!(
            near(t(Vec3::new(2.0, 0.0, 0.0), Vec3::Y * 4.0), 0.5 / 4.0),
            "from inside the tube"
        );
        assert_eq!(t(Vec3::new(0.0, 5.0, 0.0), -Vec3::Y), None, "through the hole");
        // The second crossing along X, from just past the first.
        let ray = Ray::new(Vec3::new(-5.0, 0.0, 0.0), Vec3::X);
        assert_eq!(f.crossings(&ray), 4);
    }

    /// Hits lie on the surface (|f| / |∇f| small: a distance), and the
    /// normal is the normalised gradient there, for several surfaces.
    #[test]
    fn hits_on_surface_with_gradient_normals() {
        let surfaces = [
            "(x^2+y^2+z^2+4-0.25)^2 - 16*(x^2+z^2)",
            "x^4 + y^4 + z^4 - 1",
            "sin(2*x) + cos(2*y) + z - 0.3",
            "x*y*z - 0.1",
        ];
        let mut rng = Rng(21);
        for src in surfaces {
            let f = implicit(src, cube(3.0));
            let e = Expr::parse(src).unwrap();
            let mut hits = 0;
            for _ in 0..400 {
                let origin = rng.vec(6.0);
                let ray = Ray::new(origin, rng.vec(2.0) - origin);
                let Some(h) = f.intersect(&ray) else { continue };
                hits += 1;
                assert_valid_hit(&h);
                let (v, g) = e.eval_gradient(h.point);
                assert!(v.abs() / g.length() < 1e-9, "{src}: {v} at {:?}", h.point);
                assert!(v.abs() / g.length() <= 3.0 * h.point_error, "{src}: error bound");
                assert!(close(h.geometric_normal, g.normalize(), 1e-9), "{src}");
                assert!(h.uv.cmpge(Vec2::ZERO).all() && h.uv.cmple(Vec2::ONE).all());
            }
            assert!(hits > 100, "{src}: {hits}");
        }
    }

    #[test]
    fn ray_missing_the_box_or_surface_outside_it() {
        let f = implicit("x^2 + y^2 + z^2 - 1", cube(2.0));
        assert!(f.intersect(&Ray::new(Vec3::new(-5.0, 2.5, 0.0), Vec3::X)).is_none());
        assert!(f.intersect(&Ray::new(Vec3::new(-5.0, 0.0, 0.0), -Vec3::X)).is_none());
        // The plane x = 3 lies outside the box [-2, 2]³.
        let plane = implicit("x - 3", cube(2.0));
        assert!(plane.intersect(&Ray::new(Vec3::new(-5.0, 0.0, 0.0), Vec3::X)).is_none());
        // Stopped short of the surface by t_max.
        assert!(f
            .intersect(&Ray::segment(Vec3::new(-5.0, 0.0, 0.0), Vec3::X, 3.9))
            .is_none());
    }

    #[test]
    fn rays_from_inside_the_box() {
        let f = implicit("x^2 + y^2 + z^2 - 1", cube(2.0));
        // Outside the sphere, inside the box.
        let h = f.intersect(&Ray::new(Vec3::new(-1.5, 0.0, 0.0), Vec3::X)).unwrap();
        assert!((h.t - 0.5).abs() < 1e-14 && close(h.geometric_normal, -Vec3::X, 1e-12));
        // Inside the sphere: the far side, outward normal.
        let h = f.intersect(&Ray::new(Vec3::ZERO, Vec3::Y * 0.5)).unwrap();
        assert!((h.t - 2.0).abs() < 1e-14 && close(h.geometric_normal, Vec3::Y, 1e-12));
        // A secondary ray from the hit, offset by the error bound, does not
        // hit the same surface again.
        let o = h.spawn_origin(Vec3::Y);
        assert!(f.intersect(&Ray::new(o, Vec3::Y)).is_none());
        let o = h.spawn_origin(-Vec3::Y);
        let back = f.intersect(&Ray::new(o, -Vec3::Y)).unwrap();
        assert!((back.point.y + 1.0).abs() < 1e-12, "the far side, not the start");
    }

    #[test]
    fn function_without_zero_in_the_box() {
        let f = implicit("x^2 + y^2 + z^2 + 0.01", cube(2.0));
        let mut rng = Rng(4);
        for _ in 0..200 {
            let origin = rng.vec(5.0);
            assert!(f.intersect(&Ray::new(origin, rng.vec(1.0) - origin)).is_none());
        }
    }

    /// Zero gradient on the surface (the cone's apex, f = x² + z² − y²)
    /// and an undefined function: finite unit normals, no panic.
    #[test]
    fn degenerate_gradients_give_unit_normals() {
        let f = implicit("x^2 + z^2 - y^2", cube(2.0));
        let h = f.intersect(&Ray::new(Vec3::new(0.0, -1.0, 0.0), Vec3::Y)).unwrap();
        assert!(h.point.length() < 1e-6, "{:?}", h.point);
        assert_valid_hit(&h);
        let g = implicit("sqrt(x) - 0.5", cube(2.0));
        let h = g.intersect(&Ray::new(Vec3::new(-1.5, 0.1, 0.0), Vec3::X)).unwrap();
        assert!((h.point.x - 0.25).abs() < 1e-12);
        assert_valid_hit(&h);
        assert_eq!(unit_or(Vec3::new(f64::INFINITY, 1.0, f64::NAN), Vec3::Y), Vec3::X);
        assert_eq!(unit_or(Vec3::ZERO, Vec3::Y), Vec3::Y);
        assert!((unit_or(Vec3::splat(1e-320), Vec3::Y).length() - 1.0).abs() < 1e-15);
    }

    /// A function no enclosure can settle (roots everywhere at a scale far
    /// below the bottom width): the ray still returns, quickly, with a hit
    /// whose error covers its uncertainty.
    #[test]
    fn pathological_function_is_capped() {
        let f = implicit("sin(1e9*x) + sin(1e9*y) + 1.99", cube(1.0));
        let ray = Ray::new(Vec3::new(-2.0, 0.3, 0.1), Vec3::new(1.0, 0.37, 0.0));
        let start = std::time::Instant::now();
        if let Some(h) = f.intersect(&ray) {
            assert_valid_hit(&h);
        }
        assert!(start.elapsed().as_secs_f64() < 1.0);
    }

    /// The scene's functions (`examples/surfaces/implicits.toml`) in their
    /// boxes.
    fn scene_surfaces() -> Vec<(Implicit, &'static str)> {
        [
            ("x^4 - 5*x^2 + y^4 - 5*y^2 + z^4 - 5*z^2 + 11.8", 3.0),
            ("(x^2 + y^2 + z^2 + 1.6^2 - 0.5^2)^2 - 4*1.6^2*(x^2 + z^2)", 2.2),
            ("sin(2*x)*cos(2*y) + sin(2*y)*cos(2*z) + sin(2*z)*cos(2*x)", 2.5),
            ("min(x^2 + y^2 + z^2 - 1, (x - 1.2)^2 + y^2 + z^2 - 0.5)", 2.2),
        ]
        .map(|(src, h)| (implicit(src, cube(h)), src))
        .into()
    }

    /// Rays like the scene's: from far off along the camera's direction
    /// into the box, and from their hits (as the renderer spawns them)
    /// towards the three lights; the second list holds the shadow rays.
    fn scene_rays(f: &Implicit, rng: &mut Rng, n: usize) -> (Vec<Ray>, Vec<Ray>) {
        let h = f.given.max.x;
        let eye = Vec3::new(0.0, 9.0, 16.0).normalize() * 60.0;
        let lights = [
            Vec3::new(8.0, 15.0, 10.0),
            Vec3::new(-10.0, 12.0, 4.0),
            Vec3::new(0.0, 14.0, -12.0),
        ];
        let (mut primary, mut shadow) = (vec![], vec![]);
        for _ in 0..n {
            let origin = eye + rng.vec(2.0);
            let ray = Ray::new(origin, rng.vec(h) - origin);
            if let Some(hit) = f.intersect(&ray) {
                for l in lights {
                    let dir = l.normalize();
                    shadow.push(Ray::new(hit.spawn_origin(dir), dir));
                }
            }
            primary.push(ray);
        }
        // Shadow rays from the floor below the box.
        for _ in 0..n {
            let o = Vec3::new(rng.next() * 4.0 * h - 2.0 * h, -1.2 * h, rng.next() * 4.0 * h - 2.0 * h);
            shadow.push(Ray::new(o, lights[(rng.next() * 3.0) as usize % 3].normalize()));
        }
        (primary, shadow)
    }

    /// Counts the enclosures a search evaluates.
    struct Counting<'a>(Along<'a>, std::cell::Cell<u32>);

    impl AlongRay for Counting<'_> {
        fn enclose(&self, ta: f64, tb: f64) -> Enclosure {
            self.1.set(self.1.get() + 1);
            self.0.enclose(ta, tb)
        }
        fn value(&self, t: f64) -> f64 {
            self.0.value(t)
        }
        fn value_and_slope(&self, t: f64) -> (f64, f64) {
            self.0.value_and_slope(t)
        }
    }

    /// The mean-value form changes how much is searched, not what is found:
    /// the first root of the natural enclosures alone, and
    /// [`any_root`] agrees with [`first_root`], on the scene's rays and on
    /// random ones. The polynomials' quartic solve (what `intersect` and
    /// `occluded` run for them) finds the same roots as both searches.
    #[test]
    fn forms_and_shadow_search_agree() {
        let mut rng = Rng(77);
        for (f, src) in scene_surfaces() {
            let (primary, shadow) = scene_rays(&f, &mut rng, 300);
            let h = f.given.max.x;
            let random = (0..600).map(|_| {
                let o = rng.vec(2.0 * h);
                Ray::new(o, rng.vec(h) - o)
            });
            let polynomial = f.function.polynomial_along(Vec3::ZERO, Vec3::X).is_some();
            assert_eq!(polynomial, !src.contains("sin") && !src.contains("min"), "{src}");
            let (mut hits, mut shadowed) = (0, 0);
            for ray in primary.into_iter().chain(random).chain(shadow) {
                let Some((ta, tb)) = f.clip(&ray) else { continue };
                let centred = Along::new(&f.function, &ray);
                assert!(centred.centred, "{src}");
                let natural = Along {
                    centred: false,
                    ..Along::new(&f.function, &ray)
                };
                let a = first_root(&natural, ta, tb, ray.t_min);
                let b = first_root(&centred, ta, tb, ray.t_min);
                let close = |a: Root, b: Root| (a.t - b.t).abs() <= 1e-9 * a.t.abs().max(1.0);
                match (a, b) {
                    (Some(a), Some(b)) => {
                        assert!(close(a, b), "{src}: {a:?} vs {b:?} {ray:?}");
                        hits += 1;
                    }
                    (None, None) => {}
                    _ => panic!("{src}: natural {a:?}, centred {b:?}, {ray:?}"),
                }
                let any = any_root(&centred, ta, tb, ray.t_min);
                assert_eq!(any, b.is_some(), "{src}: {b:?} {ray:?}");
                let solved = f.closest_root(&ray);
                match (solved, b) {
                    (Some(s), Some(b)) => assert!(close(s, b), "{src}: solved {s:?} vs {b:?} {ray:?}"),
                    (None, None) => {}
                    _ => panic!("{src}: solved {solved:?}, searched {b:?}, {ray:?}"),
                }
                assert_eq!(f.occluded(&ray), any, "{src}: {ray:?}");
                shadowed += usize::from(any);
            }
            assert!(hits > 100 && shadowed > 100, "{src}: {hits} hits, {shadowed} shadowed");
        }
    }

    /// Polynomials whose coefficients along the ray vanish altogether
    /// (`x - x`: zero everywhere) or overflow go to the interval search,
    /// and answer as it does.
    #[test]
    fn degenerate_polynomials_take_the_interval_search() {
        let mut rng = Rng(31);
        for src in ["x - x", "0 * (x^2 + y)", "(1e200*x)^2 - 1", "(1e300*y)^4 + z"] {
            let f = implicit(src, cube(1.0));
            for _ in 0..200 {
                let o = rng.vec(3.0);
                let ray = Ray::new(o, rng.vec(1.0) - o);
                let Some((ta, tb)) = f.clip(&ray) else { continue };
                assert!(f.polynomial_along(&ray, ta, tb).is_none(), "{src}");
                let searched =
                    first_root(&Along::new(&f.function, &ray), ta, tb, ray.t_min).filter(|r| ray.accepts(r.t));
                assert_eq!(f.closest_root(&ray), searched, "{src}: {ray:?}");
            }
        }
        // Zero everywhere: the segment's first point is on the surface.
        let zero = implicit("x - x", cube(1.0));
        let h = zero.intersect(&Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::Z)).unwrap();
        assert!((h.t - 4.0).abs() < 1e-6, "{}", h.t);
    }

    /// A `min` of polynomials (a union of polynomial solids) is split into
    /// its pieces; a segment starting outside them all is solved piece by
    /// piece, and gives the interval search's answer (hit or miss, the
    /// same root to 1e-9, shadow rays alike); segments that start inside
    /// go to the search itself. Other forms are not split.
    #[test]
    fn unions_of_polynomials_agree_with_the_interval_search() {
        let unions = [
            ("min(x^2 + y^2 + z^2 - 1, (x - 1.2)^2 + y^2 + z^2 - 0.5)", 2),
            (
                "min(min(x^2+y^2+z^2-0.25, (x-0.6)^2+y^2+z^2-0.25), x^2+(y-0.6)^2+z^2-0.09)",
                3,
            ),
            ("min((x^2+y^2+z^2+0.8^2-0.2^2)^2 - 4*0.8^2*(x^2+z^2), y + 0.5)", 2),
        ];
        let mut rng = Rng(41);
        for (src, pieces) in unions {
            let f = implicit(src, cube(1.5));
            assert_eq!(f.function.union_pieces().len(), pieces, "{src}");
            // The pieces' least value is the function's, bit for bit.
            for _ in 0..1000 {
                let p = rng.vec(2.0);
                let least = f
                    .function
                    .union_pieces()
                    .iter()
                    .map(|e| e.eval(p))
                    .fold(f64::INFINITY, f64::min);
                assert_eq!(least.to_bits(), f.function.eval(p).to_bits(), "{src} at {p:?}");
            }
            let (mut hits, mut split) = (0, 0);
            for i in 0..4000 {
                // One ray in four from inside the box (often inside a piece).
                let o = if i % 4 == 0 { rng.vec(1.0) } else { rng.vec(4.0) };
                let ray = Ray::new(o, rng.vec(1.0) - o * 0.3);
                let Some((ta, tb)) = f.clip(&ray) else { continue };
                split += usize::from(f.union_along(&ray, ta, tb).is_some());
                let searched =
                    first_root(&Along::new(&f.function, &ray), ta, tb, ray.t_min).filter(|r| ray.accepts(r.t));
                let found = f.closest_root(&ray);
                assert_eq!(found.is_some(), searched.is_some(), "{src}: {ray:?}");
                assert_eq!(f.occluded(&ray), found.is_some(), "{src}: {ray:?}");
                if let (Some(a), Some(b)) = (found, searched) {
                    hits += 1;
                    assert!(
                        (a.t - b.t).abs() <= 1e-9 * b.t.abs().max(1.0),
                        "{src}: {} vs {}",
                        a.t,
                        b.t
                    );
                }
            }
            assert!(hits > 300 && split > 600, "{src}: {hits} hits, {split} split");
        }
        for src in [
            "max(x^2 + y^2 - 1, z)",
            "min(x^2 + y^2 - 1, sin(z))",
            "min(x^5 - 1, y)",
            "min(min(x, y), min(z, min(x + y, x - y)))",
            "x^2 + y^2 + z^2 - 1",
        ] {
            assert!(implicit(src, cube(1.0)).function.union_pieces().is_empty(), "{src}");
        }
    }

    /// Enclosures per search on the scene's rays, by form and search (run
    /// with `--ignored --nocapture`; a measurement, not a check).
    #[test]
    #[ignore]
    fn enclosures_per_search() {
        let mut rng = Rng(5);
        for (f, src) in scene_surfaces() {
            let (primary, shadow) = scene_rays(&f, &mut rng, 2000);
            let count = |rays: &[Ray], centred: bool, any: bool| {
                let (mut n, mut searches) = (0, 0);
                for ray in rays {
                    let Some((ta, tb)) = f.clip(ray) else { continue };
                    let along = Along {
                        centred,
                        ..Along::new(&f.function, ray)
                    };
                    let c = Counting(along, std::cell::Cell::new(0));
                    if any {
                        any_root(&c, ta, tb, ray.t_min);
                    } else {
                        first_root(&c, ta, tb, ray.t_min);
                    }
                    n += c.1.get();
                    searches += 1;
                }
                n as f64 / searches as f64
            };
            println!(
                "{src}: primary natural {:.2} centred {:.2}; shadow first_root natural {:.2} centred {:.2}, any_root natural {:.2} centred {:.2}",
                count(&primary, false, false),
                count(&primary, true, false),
                count(&shadow, false, false),
                count(&shadow, true, false),
                count(&shadow, false, true),
                count(&shadow, true, true),
            );
        }
    }
}
