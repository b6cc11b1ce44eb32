//! Planar polygon with any number of vertices, convex or concave, either
//! winding, with optional per-vertex normals, colours and texture
//! coordinates.
//!
//! Intersection: ray–plane, then the crossings (even–odd) test of Haines
//! (Graphics Gems IV, "Point in Polygon Strategies", in its division-free
//! multiply form) on the vertices projected
//! onto the coordinate plane that drops the normal's largest component, where
//! the projection is best conditioned. Even–odd makes concave outlines (U,
//! star, arrow head) and both windings work with no triangulation.
//!
//! Guarantees: a ray parallel to the plane misses; `t` is computed from the
//! vector between the ray origin and a vertex (as for [`Plane`](super::Plane)),
//! so a polygon far from the world origin seen from close by keeps its
//! precision; the hit point is projected back onto the plane (error a few
//! ulps of `|p|`). The plane's
//! normal is the Newell (area-weighted) normal, oriented by the winding
//! (counter-clockwise seen from the front), so a concave first corner does
//! not flip it.
//!
//! Per-vertex values are blended with mean value coordinates (Floater 2003,
//! in the robust form of Hormann & Floater 2006): smooth inside any simple
//! polygon, equal to the barycentric coordinates on a triangle, computed
//! without allocating.
//!
//! (u, v): the interpolated `uvs` when given, else the hit's coordinates
//! in the plane, in scene units, with origin at vertex 0, u along the first
//! edge and v = normal × u.

use super::{Candidate, Shape};
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::{max_abs, Color, Vec2, Vec3, ERROR_SCALE};

/// Largest distance of a vertex from the polygon's plane, relative to the
/// polygon's size.
pub const PLANARITY_TOLERANCE: f64 = 1e-4;

/// Per-vertex data of a polygon (each list as long as the vertex list).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PolygonAttributes {
    /// Shading normals.
    pub normals: Option<Vec<Vec3>>,
    /// Vertex colours.
    pub colors: Option<Vec<Color>>,
    /// Texture coordinates.
    pub uvs: Option<Vec<Vec2>>,
}

/// A planar polygon.
#[derive(Clone, Debug, PartialEq)]
pub struct Polygon {
    vertices: Vec<Vec3>,
    /// The outline's edges projected on the dominant coordinate plane, in
    /// blocks of four (crossings test).
    edges: Vec<EdgeBlock>,
    /// Vertices in the plane's own orthonormal basis (uv, interpolation).
    planar: Vec<Vec2>,
    normal: Vec3,
    /// Vertex 0: the point of the plane that `t` is measured from.
    anchor: Vec3,
    /// The two coordinates kept by the projection (the others' than the
    /// normal's largest), so that the hit test never computes the third.
    kept_axes: [usize; 2],
    u_axis: Vec3,
    v_axis: Vec3,
    bounds: Aabb,
    attributes: Option<Box<PolygonAttributes>>,
}

/// Four edges of a projected outline, lane by lane: edge k runs from
/// vertex j = k − 1 to vertex i = k (cyclically). `dy` = iy − jy and
/// `dx` = ix − jx are the differences the crossings test takes, computed
/// once. Unused lanes have all zeros: iy = jy never crosses.
#[derive(Clone, Debug, PartialEq)]
struct EdgeBlock {
    jx: [f64; 4],
    jy: [f64; 4],
    iy: [f64; 4],
    dy: [f64; 4],
    dx: [f64; 4],
}

impl EdgeBlock {
    /// The edges of the closed outline through `pts`, in blocks of four.
    fn outline(pts: &[Vec2]) -> Vec<EdgeBlock> {
        let n = pts.len();
        (0..n.div_ceil(4))
            .map(|b| {
                let mut e = EdgeBlock {
                    jx: [0.0; 4],
                    jy: [0.0; 4],
                    iy: [0.0; 4],
                    dy: [0.0; 4],
                    dx: [0.0; 4],
                };
                for k in 0..4.min(n - 4 * b) {
                    let i = 4 * b + k;
                    let (vi, vj) = (pts[i], pts[(i + n - 1) % n]);
                    e.jx[k] = vj.x;
                    e.jy[k] = vj.y;
                    e.iy[k] = vi.y;
                    e.dy[k] = vi.y - vj.y;
                    e.dx[k] = vi.x - vj.x;
                }
                e
            })
            .collect()
    }
}

/// Why a polygon cannot be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PolygonError {
    /// Fewer than three vertices.
    #[error("a polygon needs at least 3 vertices, got {0}")]
    TooFewVertices(usize),
    /// All vertices on a line (or a point).
    #[error("the polygon's vertices are collinear: it has no area")]
    Degenerate,
    /// A vertex off the polygon's plane by more than the tolerance.
    #[error("the polygon is not planar: vertex {vertex} (from 0) lies {distance:.3e} from the plane of the others (more than {tolerance:.1e} of its size)")]
    NotPlanar {
        /// Index of the farthest vertex.
        vertex: usize,
        /// Its distance from the plane.
        distance: f64,
        /// The tolerance, relative to the polygon's size.
        tolerance: f64,
    },
    /// A per-vertex list whose length differs from the vertex count.
    #[error("{what} has {got} entries but the polygon has {expected} vertices")]
    AttributeCount {
        /// The list.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The vertex count.
        expected: usize,
    },
}

impl Polygon {
    /// A polygon without per-vertex data.
    pub fn new(vertices: Vec<Vec3>) -> Result<Self, PolygonError> {
        Self::with_attributes(vertices, PolygonAttributes::default())
    }

    /// A polygon with per-vertex data.
    pub fn with_attributes(vertices: Vec<Vec3>, attributes: PolygonAttributes) -> Result<Self, PolygonError> {
        let n = vertices.len();
        if n < 3 {
            return Err(PolygonError::TooFewVertices(n));
        }
        for (what, got) in [
            ("normals", attributes.normals.as_ref().map(Vec::len)),
            ("colors", attributes.colors.as_ref().map(Vec::len)),
            ("uvs", attributes.uvs.as_ref().map(Vec::len)),
        ] {
            if let Some(got) = got.filter(|&g| g != n) {
                return Err(PolygonError::AttributeCount { what, got, expected: n });
            }
        }
        // Newell's normal, relative to v0 for precision far from the origin.
        let v0 = vertices[0];
        let mut newell = Vec3::ZERO;
        for i in 0..n {
            let a = vertices[i] - v0;
            let b = vertices[(i + 1) % n] - v0;
            newell += a.cross(b);
        }
        let area2 = newell.length();
        if area2 == 0.0 || !area2.is_finite() {
            return Err(PolygonError::Degenerate);
        }
        let normal = newell / area2;
        // Planarity, relative to the polygon's size: loose enough for the
        // 6 significant digits of SPD files, tight enough to catch a vertex
        // that is simply wrong.
        let size = Aabb::from_points(vertices.iter().copied()).extent().max_element();
        let (vertex, distance) = vertices
            .iter()
            .map(|&p| normal.dot(p - v0).abs())
            .enumerate()
            .fold((0, 0.0), |best, (i, d)| if d > best.1 { (i, d) } else { best });
        if distance > PLANARITY_TOLERANCE * size {
            return Err(PolygonError::NotPlanar {
                vertex,
                distance,
                tolerance: PLANARITY_TOLERANCE,
            });
        }
        let drop_axis = normal.abs().max_position();
        let (a, b) = ((drop_axis + 1) % 3, (drop_axis + 2) % 3);
        let projected: Vec<Vec2> = vertices.iter().map(|p| Vec2::new(p[a], p[b])).collect();
        let edges = EdgeBlock::outline(&projected);
        let first_edge = vertices
            .iter()
            .map(|&p| p - v0)
            .find(|e| e.cross(normal).length_squared() > 0.0)
            .ok_or(PolygonError::Degenerate)?;
        let u_axis = (first_edge - normal * normal.dot(first_edge)).normalize();
        let v_axis = normal.cross(u_axis);
        let planar = vertices
            .iter()
            .map(|&p| Vec2::new((p - v0).dot(u_axis), (p - v0).dot(v_axis)))
            .collect();
        let has_attributes = attributes.normals.is_some() || attributes.colors.is_some() || attributes.uvs.is_some();
        Ok(Self {
            bounds: Aabb::from_points(vertices.iter().copied()),
            anchor: v0,
            vertices,
            edges,
            planar,
            normal,
            kept_axes: [a, b],
            u_axis,
            v_axis,
            attributes: has_attributes.then(|| Box::new(attributes)),
        })
    }

    /// The vertices, in the order given.
    pub fn vertices(&self) -> &[Vec3] {
        &self.vertices
    }

    /// The unit plane normal (counter-clockwise winding seen from its tip).
    pub fn normal(&self) -> Vec3 {
        self.normal
    }

    /// Even–odd crossings test of a point given in the projected plane:
    /// for each edge (from vertex j to vertex i), whether it crosses the
    /// line y = p.y (half-open rule on y: a vertex exactly at p.y counts
    /// once) left of p. Haines' multiply form: the division of the
    /// textbook test, cross-multiplied with the sign of dy. Every edge's
    /// answer is computed (no branch per edge, which a pixel's neighbours
    /// would mispredict) and the parities combined.
    #[inline]
    fn contains_projected(&self, p: Vec2) -> bool {
        let mut odd = false;
        for e in &self.edges {
            for k in 0..4 {
                let crosses = (e.iy[k] > p.y) != (e.jy[k] > p.y);
                let left = (e.dy[k] > 0.0) == ((p.x - e.jx[k]) * e.dy[k] < (p.y - e.jy[k]) * e.dx[k]);
                odd ^= crosses & left;
            }
        }
        odd
    }

    /// Ray parameter, if the ray meets the inside.
    #[inline]
    fn hit_t(&self, ray: &Ray) -> Option<f64> {
        let denom = self.normal.dot(ray.dir);
        if denom == 0.0 {
            return None;
        }
        // n·(v₀ − o), not n·v₀ − n·o: far from the world origin the two
        // products are huge and nearly equal, while v₀ − o, the short
        // vector from a nearby ray origin, is exact or nearly so.
        let t = self.normal.dot(self.anchor - ray.origin) / denom;
        if !ray.accepts(t) {
            return None;
        }
        // The two kept coordinates of `ray.at(t)`, as it computes them.
        let (o, d) = (ray.origin.to_array(), ray.dir.to_array());
        let [a, b] = self.kept_axes;
        let q = Vec2::new(o[a] + t * d[a], o[b] + t * d[b]);
        self.contains_projected(q).then_some(t)
    }

    /// Blends per-vertex values at planar point `q` with mean value
    /// coordinates; `f(i, w)` receives each vertex and its weight.
    fn mean_value_blend(&self, q: Vec2, mut f: impl FnMut(usize, f64)) {
        let pts = &self.planar;
        let n = pts.len();
        let s = |i: usize| pts[i % n] - q;
        // tan(αᵢ/2) for the angle at q between vertices i and i+1.
        let half_tan = |i: usize| -> f64 {
            let (si, sj) = (s(i), s(i + 1));
            let area = si.perp_dot(sj);
            let r = si.length() * sj.length() - si.dot(sj);
            if area == 0.0 {
                0.0
            } else {
                r / area
            }
        };
        // On a vertex or an edge the weights are exact linear ones. "On an
        // edge" is |sin α| ≤ 1e-12 for the angle α at q between the edge's
        // ends with cos α < 0: a fixed relative tolerance, and deliberately
        // so. It is scale-free (a ratio of areas), it never decides a hit
        // (only which formula blends the attributes of a point already
        // hit), and either formula is right there: the mean value weights
        // tend continuously to the linear ones at the edge, differing by
        // O(sin α), about 1e-12; the threshold only keeps the general
        // formula's tan(α/2) = r/area away from 0/0.
        for i in 0..n {
            let (si, sj) = (s(i), s(i + 1));
            let (ri, rj) = (si.length(), sj.length());
            if ri == 0.0 {
                f(i, 1.0);
                return;
            }
            if si.perp_dot(sj).abs() <= 1e-12 * ri * rj && si.dot(sj) < 0.0 {
                f(i, rj / (ri + rj));
                f((i + 1) % n, ri / (ri + rj));
                return;
            }
        }
        let weight = |i: usize| (half_tan(i + n - 1) + half_tan(i)) / s(i).length();
        let total: f64 = (0..n).map(weight).sum();
        if total == 0.0 || !total.is_finite() {
            return;
        }
        for i in 0..n {
            f(i, weight(i) / total);
        }
    }

    /// The point at `t` projected onto the plane, relative to vertex 0,
    /// and its coordinates in the plane's basis.
    #[inline]
    fn in_plane(&self, ray: &Ray, t: f64) -> (Vec3, Vec2) {
        let rel = ray.at(t) - self.vertices[0];
        let rel = rel - self.normal * self.normal.dot(rel);
        (rel, Vec2::new(rel.dot(self.u_axis), rel.dot(self.v_axis)))
    }

    /// The (u, v) that [`Shape::intersect`]'s hit has at parameter `t`,
    /// where the polygon has no per-vertex data (else `None`): the plane
    /// coordinates, without the rest of the hit.
    #[inline]
    pub fn plain_uv_at(&self, ray: &Ray, t: f64) -> Option<Vec2> {
        self.attributes.is_none().then(|| self.in_plane(ray, t).1)
    }

    /// The hit at parameter `t`, where the ray meets the inside.
    fn hit_at(&self, ray: &Ray, t: f64) -> Hit {
        let v0 = self.vertices[0];
        let (rel, planar) = self.in_plane(ray, t);
        let point = v0 + rel;
        let error = ERROR_SCALE * (max_abs(v0) + max_abs(rel));
        let mut hit = Hit::new(t, point, error, self.normal, planar);
        if let Some(attr) = &self.attributes {
            let (mut n, mut c, mut uv) = (Vec3::ZERO, Color::ZERO, Vec2::ZERO);
            self.mean_value_blend(planar, |i, w| {
                if let Some(ns) = &attr.normals {
                    n += w * ns[i];
                }
                if let Some(cs) = &attr.colors {
                    c += w * cs[i];
                }
                if let Some(uvs) = &attr.uvs {
                    uv += w * uvs[i];
                }
            });
            if attr.normals.is_some() && n.length_squared() > 0.0 {
                hit.shading_normal = n.normalize();
            }
            if attr.colors.is_some() {
                hit.vertex_color = Some(c);
            }
            if attr.uvs.is_some() {
                hit.uv = uv;
                hit.barycentrics = uv;
            }
        }
        hit
    }
}

impl Shape for Polygon {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.hit_t(ray).map(|t| self.hit_at(ray, t))
    }

    /// The candidate's distance is the plane's: no need to test the
    /// outline again.
    fn hit_from(&self, ray: &Ray, candidate: &Candidate) -> Option<Hit> {
        Some(self.hit_at(ray, candidate.t))
    }

    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.hit_t(ray)
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.hit_t(ray).is_some()
    }

    /// A flat surface is crossed at most once.
    fn crossings(&self, ray: &Ray) -> u32 {
        u32::from(self.occluded(ray))
    }

    fn bounds(&self) -> Aabb {
        self.bounds
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::test_util::*;

    /// Embeds 2-D outline points in a plane whose dominant normal axis is `axis`
    /// (tilted a little so that the plane is not axis-aligned).
    fn embed(outline: &[(f64, f64)], axis: usize) -> Vec<Vec3> {
        outline
            .iter()
            .map(|&(x, y)| {
                let tilt = 0.1 * x + 0.05 * y;
                match axis {
                    0 => Vec3::new(tilt, x, y),
                    1 => Vec3::new(y, tilt, x),
                    _ => Vec3::new(x, y, tilt),
                }
            })
            .collect()
    }

    /// Casts a ray at outline point (x, y) along -axis.
    fn hits(poly: &Polygon, x: f64, y: f64, axis: usize) -> bool {
        let target = embed(&[(x, y)], axis)[0];
        let mut dir = Vec3::ZERO;
        dir[axis] = -1.0;
        poly.intersect(&Ray::new(target - 10.0 * dir, dir)).is_some()
    }

    fn check(outline: &[(f64, f64)], inside: &[(f64, f64)], outside: &[(f64, f64)]) {
        for axis in 0..3 {
            for reversed in [false, true] {
                let mut o = outline.to_vec();
                if reversed {
                    o.reverse();
                }
                let poly = Polygon::new(embed(&o, axis)).unwrap();
                assert_eq!(poly.normal().abs().max_position(), axis);
                for &(x, y) in inside {
                    assert!(hits(&poly, x, y, axis), "({x},{y}) axis {axis} reversed {reversed}");
                }
                for &(x, y) in outside {
                    assert!(!hits(&poly, x, y, axis), "({x},{y}) axis {axis} reversed {reversed}");
                }
            }
        }
    }

    #[test]
    fn u_shape() {
        let u = [
            (0.0, 0.0),
            (3.0, 0.0),
            (3.0, 3.0),
            (2.0, 3.0),
            (2.0, 1.0),
            (1.0, 1.0),
            (1.0, 3.0),
            (0.0, 3.0),
        ];
        check(
            &u,
            &[(0.5, 2.5), (2.5, 2.5), (1.5, 0.5)],
            &[(1.5, 2.0), (1.5, 2.9), (4.0, 1.0), (-0.1, 0.5)],
        );
    }

    #[test]
    fn star() {
        // Five-pointed star polygon (concave, 10 vertices).
        let star: Vec<(f64, f64)> = (0..10)
            .map(|i| {
                let a = std::f64::consts::PI / 2.0 + i as f64 * std::f64::consts::PI / 5.0;
                let r = if i % 2 == 0 { 1.0 } else { 0.38 };
                (r * a.cos(), r * a.sin())
            })
            .collect();
        // Centre and a tip inside; the notch between two tips outside.
        let notch = {
            let a = std::f64::consts::PI / 2.0 + std::f64::consts::PI / 5.0;
            (0.6 * a.cos(), 0.6 * a.sin())
        };
        check(&star, &[(0.0, 0.0), (0.0, 0.9)], &[notch, (0.0, 1.1)]);
    }

    #[test]
    fn arrow_head() {
        let arrow = [(0.0, 0.0), (2.0, 1.0), (0.0, 2.0), (0.7, 1.0)];
        check(
            &arrow,
            &[(1.0, 1.0), (1.5, 1.0), (0.1, 1.9)],
            &[(0.3, 1.0), (0.1, 1.5), (2.1, 1.0)],
        );
    }

    #[test]
    fn normal_follows_winding_even_with_concave_first_corner() {
        // Counter-clockwise in XY, first corner (at vertex 1) reflex.
        let p = Polygon::new(vec![
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(0.5, 0.5, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.5, -1.0, 0.0),
        ])
        .unwrap();
        // Clockwise overall although the first corner turns left: Newell's
        // normal follows the whole outline, not the first three vertices.
        assert!(p.normal().z < 0.0);
        let ccw = Polygon::new(vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y]).unwrap();
        assert_eq!(ccw.normal(), Vec3::Z);
    }

    #[test]
    fn parallel_ray_misses() {
        let p = Polygon::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y]).unwrap();
        assert!(p.intersect(&Ray::new(Vec3::new(-1.0, 0.1, 0.0), Vec3::X)).is_none());
    }

    #[test]
    fn non_planar_polygons_are_refused() {
        let bent = vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.1), Vec3::Y];
        assert!(matches!(Polygon::new(bent), Err(PolygonError::NotPlanar { .. })));
        // Rounded to 6 significant digits, as SPD files are: accepted.
        let rounded = vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 1e-6), Vec3::Y];
        assert!(Polygon::new(rounded).is_ok());
    }

    #[test]
    fn invalid_polygons_are_refused() {
        assert_eq!(
            Polygon::new(vec![Vec3::ZERO, Vec3::X]).unwrap_err(),
            PolygonError::TooFewVertices(2)
        );
        assert_eq!(
            Polygon::new(vec![Vec3::ZERO, Vec3::X, 2.0 * Vec3::X]).unwrap_err(),
            PolygonError::Degenerate
        );
    }

    #[test]
    fn mean_value_interpolation_matches_barycentrics_on_a_triangle_and_is_linear_on_a_quad() {
        let colors = vec![Vec3::X, Vec3::Y, Vec3::Z];
        let tri = Polygon::with_attributes(
            vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            PolygonAttributes {
                colors: Some(colors),
                ..Default::default()
            },
        )
        .unwrap();
        let h = tri.intersect(&Ray::new(Vec3::new(0.25, 0.5, 1.0), -Vec3::Z)).unwrap();
        assert!(close(h.vertex_color.unwrap(), Vec3::new(0.25, 0.25, 0.5), 1e-12));
        // A linear function of position is reproduced exactly (linear precision),
        // here on a concave L shape.
        let verts = vec![
            Vec3::ZERO,
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(2.0, 1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(1.0, 2.0, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
        ];
        let uvs = verts.iter().map(|p| Vec2::new(p.x, p.y)).collect();
        let l = Polygon::with_attributes(
            verts,
            PolygonAttributes {
                uvs: Some(uvs),
                ..Default::default()
            },
        )
        .unwrap();
        for (x, y) in [(0.5, 0.5), (1.5, 0.5), (0.5, 1.5), (1.0, 0.5)] {
            let h = l.intersect(&Ray::new(Vec3::new(x, y, 1.0), -Vec3::Z)).unwrap();
            assert!((h.uv - Vec2::new(x, y)).length() < 1e-12, "{:?}", h.uv);
        }
    }

    /// A unit-sized tilted quad 1e7 from the origin, seen from about 1 away,
    /// against the same quad and rays moved to the origin (every coordinate
    /// and difference here is exact in binary): t agrees to a few ulps.
    /// The plane-offset form `(n·v₀ − n·o) / n·d` subtracts two numbers of
    /// about 1e7 and loses about 1e-9 of t.
    #[test]
    fn t_far_from_origin_matches_the_same_polygon_at_the_origin() {
        let far = Vec3::splat(1e7);
        // The plane z = x/4 + y/2.
        let quad = [
            Vec3::ZERO,
            Vec3::new(1.0, 0.0, 0.25),
            Vec3::new(1.0, 1.0, 0.75),
            Vec3::new(0.0, 1.0, 0.5),
        ];
        let near_poly = Polygon::new(quad.to_vec()).unwrap();
        let far_poly = Polygon::new(quad.iter().map(|&v| v + far).collect()).unwrap();
        assert_eq!(near_poly.normal(), far_poly.normal());
        let ulp = 1e7 * f64::EPSILON;
        let mut count = 0;
        for i in 0..5 {
            for j in 0..5 {
                for (k, height) in [(0, 1.25), (1, -0.875), (2, 2.5)] {
                    let origin = Vec3::new(0.125 * i as f64 - 0.25, 0.25 * j as f64, height);
                    let target = Vec3::new(0.125 + 0.1875 * j as f64, 0.875 - 0.1875 * i as f64, 0.0);
                    let target = target + Vec3::Z * (target.x / 4.0 + target.y / 2.0);
                    let dir = (target - origin).normalize();
                    let reference = near_poly.intersect(&Ray::new(origin, dir)).expect("aimed inside");
                    let ray = Ray::new(origin + far, dir);
                    let h = far_poly.intersect(&ray).expect("aimed inside");
                    let what = format!("origin {origin}, target {target}, case {k}");
                    assert!(
                        (h.t - reference.t).abs() <= 4.0 * f64::EPSILON * reference.t,
                        "{what}: t {} against {}",
                        h.t,
                        reference.t
                    );
                    // On the plane and on the ray, to a few ulps of the coordinates.
                    assert!(
                        far_poly.normal().dot(h.point - quad[0] - far).abs() <= 4.0 * ulp,
                        "{what}"
                    );
                    assert!((ray.at(h.t) - h.point).abs().max_element() <= 4.0 * ulp, "{what}");
                    assert!(
                        ((h.point - far) - reference.point).abs().max_element() <= 4.0 * ulp,
                        "{what}"
                    );
                    count += 1;
                }
            }
        }
        assert_eq!(count, 75);
    }

    #[test]
    fn hit_point_is_on_plane_far_from_origin() {
        let o = Vec3::new(1e6, -2e6, 3e6);
        let p = Polygon::new(vec![o, o + Vec3::new(1e4, 0.0, 1.0), o + Vec3::new(0.0, 1e4, 2.0)]).unwrap();
        let h = p
            .intersect(&Ray::new(o + Vec3::new(10.0, 10.0, 100.0), -Vec3::Z))
            .unwrap();
        assert!(p.normal().dot(h.point - o).abs() <= h.point_error * 3.0);
        assert_valid_hit(&h);
    }

    /// The hit made from a candidate is the one `intersect` makes, on a
    /// concave polygon with per-vertex colours and on a plain one, for
    /// rays from both sides, grazing ones included.
    #[test]
    fn hit_from_a_candidate_is_the_intersection() {
        let star: Vec<Vec3> = (0..10)
            .map(|i| {
                let a = i as f64 * std::f64::consts::PI / 5.0;
                let r = if i % 2 == 0 { 2.0 } else { 0.8 };
                Vec3::new(r * a.cos(), r * a.sin(), 0.3 * r * a.cos())
            })
            .collect();
        let colors = Some((0..10).map(|i| Color::splat(i as f64 / 10.0)).collect());
        let attributes = PolygonAttributes {
            colors,
            ..Default::default()
        };
        let polygons = [
            Polygon::new(star.clone()).unwrap(),
            Polygon::with_attributes(star, attributes).unwrap(),
        ];
        let mut hits = 0;
        for p in &polygons {
            for i in 0..2000 {
                let (x, y) = ((i % 50) as f64 * 0.09 - 2.2, (i / 50) as f64 * 0.11 - 2.2);
                let z = if i % 3 == 0 { -3.0 } else { 3.0 };
                let dir = Vec3::new(0.1, -0.05, if i % 7 == 0 { -z * 1e-9 } else { -z }).normalize();
                let ray = Ray::new(Vec3::new(x, y, z), dir);
                let whole = p.intersect(&ray);
                let from = p.intersect_candidate(&ray).and_then(|c| p.hit_from(&ray, &c));
                assert_eq!(from, whole);
                hits += usize::from(whole.is_some());
            }
        }
        assert!(hits > 500, "{hits}");
    }
}
