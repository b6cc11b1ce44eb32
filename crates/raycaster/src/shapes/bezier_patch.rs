//! Bicubic Bézier patches, intersected directly: Newton's method on the
//! patch itself, started in small flat pieces of it that a BVH finds.
//!
//! A patch is `S(u, v) = Σᵢ Σⱼ Bᵢ(u) Bⱼ(v) P[i*4 + j]` over `(u, v) ∈ [0, 1]²`,
//! with the cubic Bernstein polynomials `Bᵢ`: the row `i` of the control net
//! goes with `u`, the column `j` with `v`. Its orientation is its own
//! `∂S/∂u × ∂S/∂v` (the integrator flips normals to the ray's side);
//! `Hit::uv` is `(u, v)` and the candidate's primitive is the patch's number.
//!
//! **Construction.** Each patch is split (de Casteljau, at parameter ½,
//! across the direction that bends more) until every piece's control points
//! lie within `FLATNESS` × the patch's size of the bilinear interpolation
//! of its corners, or `MAX_SPLITS` splits deep. Each piece keeps its
//! parameter range and its corner points (which lie on the surface); the box
//! of its control points bounds it (convex hull property) and goes into the
//! BVH. The patch's forward differences are stored with it, so that the
//! derivatives along a collapsed edge (the teapot's lid top and body bottom,
//! where a whole row of control points is one point) come out exactly zero
//! there and with full relative precision beside it.
//!
//! **Per ray**, at each piece the BVH reaches: the ray meets the planes of
//! the piece's two corner triangles; the one met more inside gives a first
//! guess of `(u, v, t)`, clamped into the piece (a ray that meets both
//! planes more than `CULL` outside the piece skips it: only a ray grazing a
//! flat piece can cross it then). Newton's method then solves
//! `F(u, v, t) = S(u, v) − (o + t·d) = 0` (the 3×3 system with columns
//! `∂S/∂u`, `∂S/∂v`, `−d`, by Cramer's rule), at most `NEWTON_STEPS`
//! steps, until `|F|` is at rounding level: below 64 ε × (the patch's largest
//! coordinate + `|o|` + `|t·d|`). A root with `t` in `(t_min, t_max)` is kept
//! when its `(u, v)` lies in the piece's range widened by `MARGIN` of its
//! width on each side (but within `[0, 1]²`), or when the nearest `(u, v)`
//! in that range is still a root to twice that tolerance; it is then
//! reported there. The second case takes roots a rounding error beyond a
//! shared edge, and roots at a collapsed edge, where `v` is undetermined
//! (any `v` gives the same point) and Newton leaves it wherever it drifts.
//! Direction vectors of any non-zero length work: `t` is the ray parameter.
//!
//! **What is guaranteed.** Every hit returned is a root of the patch
//! equations to rounding level, with `(u, v)` in `[0, 1]²`: the point is
//! `S(u, v)` and the ray passes within the residual of it. A root is found
//! when Newton started in the piece whose range holds it (or in a neighbour
//! whose widened range does) converges to it; the widened ranges overlap,
//! so neighbouring pieces and neighbouring patches (which share their
//! edge's control points, hence the edge exactly) both try the roots along
//! their common edge: no crack opens there. The BVH's pruning never
//! discards a piece that holds a root nearer than the best found.
//! **Not guaranteed:** convergence itself. For rays that meet the surface
//! at a grazing angle (silhouettes, where the cull may also skip the
//! piece), or that cross one piece twice, Newton may miss a root or find
//! the farther one; such misses are confined to a thin band along
//! silhouettes (the tests measure it against a fine tessellation). Bézier
//! clipping would bound every root, at a higher cost per ray (not measured
//! here).
//!
//! **Normals** are `∂S/∂u × ∂S/∂v`, normalised. Where one partial
//! derivative vanishes because an edge collapses to a point, the normal is
//! the limit from inside the patch: with `∂S/∂v = 0` along `u = 0`,
//! `∂S/∂v ≈ u ∂²S/∂u∂v`, so the normal is that of `∂S/∂u × ∂²S/∂u∂v` (and
//! likewise for the other edges); it is finite, unit and continuous there.
//!
//! **Error bound.** `point_error` is the residual `|S(u, v) − ray(t)|` plus
//! 2 × [`ERROR_SCALE`] × the patch's largest coordinate (the rounding of a
//! Bernstein sum with weights that add up to one): at least the Newton
//! tolerance of a ray spawned from the hit, so that it does not find its own
//! start point again.

use super::{Candidate, Shape};
use crate::accel::Bvh;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::{max_abs, Vec2, Vec3, ERROR_SCALE};

/// Largest distance of a piece's control points from the bilinear
/// interpolation of its corners, relative to its patch's size.
const FLATNESS: f64 = 1e-3;
/// Most splits from a patch to one of its pieces (at most 2¹² pieces).
const MAX_SPLITS: u32 = 12;
/// Most Newton steps per piece.
const NEWTON_STEPS: usize = 12;
/// How far beyond its own range (as a fraction of its width, each side) a
/// piece accepts a root: the overlap that keeps cracks from opening between
/// pieces.
const MARGIN: f64 = 0.25;

/// How far outside its corner triangles (in barycentric units) the ray may
/// meet their planes for the piece to be tried.
const CULL: f64 = 0.5;

/// Control points of a bicubic patch, row-major.
type Net = [Vec3; 16];

/// One patch: its control points and the forward differences its
/// derivatives are summed from. `repr(C)`: each array is followed by
/// another field, which the AVX2 sums read one `f64` into (`local_avx2`).
#[derive(Clone, Debug)]
#[repr(C)]
struct Patch {
    points: Net,
    /// `P[i+1][j] − P[i][j]`, 3 × 4 row-major.
    du: [Vec3; 12],
    /// `P[i][j+1] − P[i][j]`, 4 × 3 row-major.
    dv: [Vec3; 12],
    /// `du` differenced along `j`, 3 × 3 row-major.
    duv: [Vec3; 9],
    /// Diagonal of the control points' box.
    size: f64,
    /// Largest coordinate magnitude of the control points.
    magnitude: f64,
}

/// The surface and its first derivatives at one `(u, v)`.
#[derive(Clone, Copy, Debug)]
struct Local {
    point: Vec3,
    du: Vec3,
    dv: Vec3,
}

#[inline(always)]
fn cubic_basis(t: f64) -> [f64; 4] {
    let s = 1.0 - t;
    [s * s * s, 3.0 * t * s * s, 3.0 * t * t * s, t * t * t]
}

#[inline(always)]
fn quadratic_basis(t: f64) -> [f64; 3] {
    let s = 1.0 - t;
    [s * s, 2.0 * t * s, t * t]
}

/// `Σᵢ Σⱼ a[i] b[j] p[i*B + j]` for `A × B` coefficients.
#[inline(always)]
fn tensor_sum<const A: usize, const B: usize>(a: &[f64; A], b: &[f64; B], p: &[Vec3]) -> Vec3 {
    let mut sum = Vec3::ZERO;
    for (i, &ai) in a.iter().enumerate() {
        let mut row = Vec3::ZERO;
        for (j, &bj) in b.iter().enumerate() {
            row += bj * p[i * B + j];
        }
        sum += ai * row;
    }
    sum
}

impl Patch {
    fn new(points: Net) -> Self {
        let du = std::array::from_fn(|k| points[k + 4] - points[k]);
        let dv = std::array::from_fn(|k| {
            let (i, j) = (k / 3, k % 3);
            points[i * 4 + j + 1] - points[i * 4 + j]
        });
        let duv = std::array::from_fn(|k| {
            let (i, j) = (k / 3, k % 3);
            du[i * 4 + j + 1] - du[i * 4 + j]
        });
        let bounds = Aabb::from_points(points);
        let magnitude = points.iter().map(|&p| max_abs(p)).fold(0.0, f64::max);
        Self {
            points,
            du,
            dv,
            duv,
            size: bounds.extent().length(),
            magnitude,
        }
    }

    #[inline]
    fn point(&self, u: f64, v: f64) -> Vec3 {
        tensor_sum(&cubic_basis(u), &cubic_basis(v), &self.points)
    }

    #[inline]
    fn local(&self, u: f64, v: f64) -> Local {
        #[cfg(target_arch = "x86_64")]
        if crate::accel::bvh::has_avx2_fma() {
            // SAFETY: the CPU has what `local_avx2` is compiled for.
            return unsafe { self.local_avx2(u, v) };
        }
        self.local_portable(u, v)
    }

    #[inline]
    fn local_portable(&self, u: f64, v: f64) -> Local {
        let (bu, bv) = (cubic_basis(u), cubic_basis(v));
        let (qu, qv) = (quadratic_basis(u), quadratic_basis(v));
        Local {
            point: tensor_sum(&bu, &bv, &self.points),
            du: 3.0 * tensor_sum(&qu, &bv, &self.du),
            dv: 3.0 * tensor_sum(&bu, &qv, &self.dv),
        }
    }

    /// [`Patch::local_portable`] with each point in one register (x, y, z
    /// and a lane that is ignored) and fused multiply–adds: one
    /// instruction per term instead of six. Results differ from the portable sums by rounding only
    /// (each term is rounded once instead of twice); zero differences still
    /// sum to exactly zero, as a collapsed edge needs.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn local_avx2(&self, u: f64, v: f64) -> Local {
        use std::arch::x86_64::*;
        use std::mem::offset_of;
        let (bu, bv) = (cubic_basis(u), cubic_basis(v));
        let (qu, qv) = (quadratic_basis(u), quadratic_basis(v));
        let base = (self as *const Self).cast::<f64>();
        // Point `k` of the array at byte offset `at`, and the f64 after it.
        // SAFETY: `repr(C)` puts another field after each array, so the
        // fourth f64 read is still within `self` (and the pointer comes
        // from all of `self`); unaligned loads.
        let load = |at: usize, k: usize| unsafe { _mm256_loadu_pd(base.add(at / 8 + 3 * k)) };
        let sum = |a: &[f64], b: &[f64], at: usize| {
            let mut total = _mm256_setzero_pd();
            for (i, &ai) in a.iter().enumerate() {
                let mut row = _mm256_setzero_pd();
                for (j, &bj) in b.iter().enumerate() {
                    row = _mm256_fmadd_pd(_mm256_set1_pd(bj), load(at, i * b.len() + j), row);
                }
                total = _mm256_fmadd_pd(_mm256_set1_pd(ai), row, total);
            }
            let mut out = [0.0; 4];
            // SAFETY: four writable f64s.
            unsafe { _mm256_storeu_pd(out.as_mut_ptr(), total) };
            Vec3::new(out[0], out[1], out[2])
        };
        Local {
            point: sum(&bu, &bv, offset_of!(Patch, points)),
            du: 3.0 * sum(&qu, &bv, offset_of!(Patch, du)),
            dv: 3.0 * sum(&bu, &qv, offset_of!(Patch, dv)),
        }
    }

    #[inline]
    fn twist(&self, u: f64, v: f64) -> Vec3 {
        9.0 * tensor_sum(&quadratic_basis(u), &quadratic_basis(v), &self.duv)
    }

    /// The unit normal `∂S/∂u × ∂S/∂v` at `(u, v)`, or its limit from
    /// inside the patch where an edge collapses (see the module docs).
    fn normal(&self, u: f64, v: f64) -> Vec3 {
        let floor = 1e-10 * self.size * self.size;
        let l = self.local(u, v);
        let n = l.du.cross(l.dv);
        if n.length() > floor {
            return n.normalize();
        }
        // One derivative vanishes along the edge through (u, v): it grows
        // linearly with the distance from that edge, at the twist's rate.
        let twist = self.twist(u, v);
        let limit = if l.dv.length() <= l.du.length() {
            l.du.cross(twist) * if u < 0.5 { 1.0 } else { -1.0 }
        } else {
            twist.cross(l.dv) * if v < 0.5 { 1.0 } else { -1.0 }
        };
        if limit.length() > floor {
            return limit.normalize();
        }
        // Both vanish (a corner where two edges collapse): just inside.
        let inside = |x: f64| x + (0.5 - x) * 1e-6;
        let l = self.local(inside(u), inside(v));
        let n = l.du.cross(l.dv);
        if n.length_squared() > 0.0 && n.is_finite() {
            n.normalize()
        } else {
            Vec3::Z
        }
    }
}

/// A flat piece of a patch: what the BVH leaf holds.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Piece {
    patch: u32,
    /// Whether the corner triangles (c00, c10, c11) and (c00, c11, c01)
    /// are too thin for their planes to guide Newton (see [`plane_hit`]):
    /// fixed per piece, so decided once.
    thin: [bool; 2],
    /// `[u0, u1, v0, v1]`: multiples of 2⁻¹² (`MAX_SPLITS` halvings of
    /// [0, 1]), so exact in `f32`, which keeps a piece at 128 bytes: two
    /// whole cache lines, the first of which the test reads first.
    range: [f32; 4],
    /// `S` at `(u0, v0)`: c00.
    origin: Vec3,
    /// The other corners relative to c00: `S` at `(u1, v0)`, `(u0, v1)`
    /// and `(u1, v1)` minus c00 (the corner triangles' edges).
    edges: [Vec3; 3],
}

const _: () = assert!(std::mem::size_of::<Piece>() == 128);

impl Piece {
    fn new(patch: u32, range: [f64; 4], [c00, c10, c01, c11]: [Vec3; 4]) -> Piece {
        let edges = [c10 - c00, c01 - c00, c11 - c00];
        let thin =
            |e1: Vec3, e2: Vec3| e1.cross(e2).length_squared() <= 1e-24 * e1.length_squared() * e2.length_squared();
        debug_assert!(range.iter().all(|&r| r as f32 as f64 == r));
        Piece {
            patch,
            thin: [thin(edges[0], edges[2]), thin(edges[2], edges[1])],
            range: range.map(|r| r as f32),
            origin: c00,
            edges,
        }
    }
}

/// Splits the cubic `p` at ½ (de Casteljau).
fn split_curve(p: [Vec3; 4]) -> ([Vec3; 4], [Vec3; 4]) {
    let (a, b, c) = ((p[0] + p[1]) * 0.5, (p[1] + p[2]) * 0.5, (p[2] + p[3]) * 0.5);
    let (ab, bc) = ((a + b) * 0.5, (b + c) * 0.5);
    let m = (ab + bc) * 0.5;
    ([p[0], a, ab, m], [m, bc, c, p[3]])
}

/// Splits a net at `u = ½` (`along_u`) or `v = ½`.
fn split_net(net: &Net, along_u: bool) -> (Net, Net) {
    let (mut lo, mut hi) = ([Vec3::ZERO; 16], [Vec3::ZERO; 16]);
    for k in 0..4 {
        // Along u a column (stride 4), along v a row (stride 1).
        let index = |m: usize| if along_u { m * 4 + k } else { k * 4 + m };
        let (a, b) = split_curve(std::array::from_fn(|m| net[index(m)]));
        for m in 0..4 {
            lo[index(m)] = a[m];
            hi[index(m)] = b[m];
        }
    }
    (lo, hi)
}

/// Largest distance of the net's points from the bilinear interpolation of
/// its corners at the points' parameters (i/3, j/3).
fn deviation_from_bilinear(net: &Net) -> f64 {
    let (c00, c01, c10, c11) = (net[0], net[3], net[12], net[15]);
    let mut worst: f64 = 0.0;
    for i in 0..4 {
        for j in 0..4 {
            let (s, t) = (i as f64 / 3.0, j as f64 / 3.0);
            let bilinear = (1.0 - s) * ((1.0 - t) * c00 + t * c01) + s * ((1.0 - t) * c10 + t * c11);
            worst = worst.max((net[i * 4 + j] - bilinear).length());
        }
    }
    worst
}

/// How much the net bends along u (`true`) or v: its largest second difference.
fn bending(net: &Net, along_u: bool) -> f64 {
    let mut worst: f64 = 0.0;
    for k in 0..4 {
        let at = |m: usize| if along_u { net[m * 4 + k] } else { net[k * 4 + m] };
        for m in 1..3 {
            worst = worst.max((at(m - 1) - 2.0 * at(m) + at(m + 1)).length());
        }
    }
    worst
}

/// Pieces of patch `patch` (net `net` over `range`), with their boxes.
fn subdivide(patch: u32, net: &Net, range: [f64; 4], tolerance: f64, depth: u32, out: &mut Vec<(Piece, Aabb)>) {
    if depth >= MAX_SPLITS || deviation_from_bilinear(net) <= tolerance {
        let piece = Piece::new(patch, range, [net[0], net[12], net[3], net[15]]);
        out.push((piece, Aabb::from_points(*net)));
        return;
    }
    let (bu, bv) = (bending(net, true), bending(net, false));
    let along_u = if bu != bv {
        bu > bv
    } else {
        // Bending alike (e.g. both flat but twisted): halve the longer side.
        (net[12] - net[0]).length() >= (net[3] - net[0]).length()
    };
    let [u0, u1, v0, v1] = range;
    let (lo, hi) = split_net(net, along_u);
    let (ra, rb) = if along_u {
        let um = 0.5 * (u0 + u1);
        ([u0, um, v0, v1], [um, u1, v0, v1])
    } else {
        let vm = 0.5 * (v0 + v1);
        ([u0, u1, v0, vm], [u0, u1, vm, v1])
    };
    subdivide(patch, &lo, ra, tolerance, depth + 1, out);
    subdivide(patch, &hi, rb, tolerance, depth + 1, out);
}

/// Bicubic Bézier patches with a BVH over their flat pieces (see the module docs).
#[derive(Debug)]
pub struct BezierPatches {
    patches: Vec<Patch>,
    /// Pieces in BVH order.
    pieces: Vec<Piece>,
    bvh: Bvh,
}

impl BezierPatches {
    /// Patches with 16 control points each, row-major; caller guarantees ≥ 1 patch and finite points.
    pub fn new(patches: Vec<[Vec3; 16]>) -> BezierPatches {
        let patches: Vec<Patch> = patches.into_iter().map(Patch::new).collect();
        let mut pieces = Vec::new();
        for (k, p) in patches.iter().enumerate() {
            let tolerance = FLATNESS * p.size;
            subdivide(k as u32, &p.points, [0.0, 1.0, 0.0, 1.0], tolerance, 0, &mut pieces);
        }
        let (bvh, order) = Bvh::build_with(pieces.len(), |i| pieces[i].1);
        let pieces = order.iter().map(|&i| pieces[i as usize].0).collect();
        BezierPatches { patches, pieces, bvh }
    }

    /// Number of patches.
    pub fn patch_count(&self) -> usize {
        self.patches.len()
    }

    /// Number of flat pieces in the BVH.
    #[cfg(test)]
    fn piece_count(&self) -> usize {
        self.pieces.len()
    }

    /// The root `(t, u, v)` that Newton finds from piece `k`, if it lies in
    /// the piece's widened range and in the ray's interval.
    #[inline]
    fn intersect_piece(&self, k: usize, ray: &Ray) -> Option<(f64, f64, f64)> {
        let piece = &self.pieces[k];
        let patch = &self.patches[piece.patch as usize];
        let (s, w, t) = first_guess(piece, ray)?;
        let [u0, u1, v0, v1] = piece.range.map(f64::from);
        let (u, v) = (u0 + s * (u1 - u0), v0 + w * (v1 - v0));
        let (t, u, v) = newton(patch, ray, u, v, t)?;
        if !ray.accepts(t) {
            return None;
        }
        // The piece's range, widened by MARGIN but not beyond the patch.
        let (mu, mv) = (MARGIN * (u1 - u0), MARGIN * (v1 - v0));
        let cu = u.clamp((u0 - mu).max(0.0), (u1 + mu).min(1.0));
        let cv = v.clamp((v0 - mv).max(0.0), (v1 + mv).min(1.0));
        if (cu, cv) == (u, v) {
            return Some((t, u, v));
        }
        // Outside: kept only if the nearest parameters in range are a root
        // too (a root a rounding beyond a shared edge, or at a collapsed
        // edge, where v says nothing about the point).
        let residual = max_abs(patch.point(cu, cv) - ray.at(t));
        (residual <= 2.0 * tolerance(patch, ray, t)).then_some((t, cu, cv))
    }
}

/// Where the ray meets the plane of the triangle `a, a + e1, a + e2`:
/// `(t, b1, b2)` with `p = a + b1 e1 + b2 e2`, or `None` for a ray
/// parallel to it (Möller–Trumbore without the bounds). `o` is the ray
/// origin minus `a`. The caller skips triangles too thin for their plane
/// to mean anything (`Piece::thin`).
#[inline]
fn plane_hit(dir: Vec3, o: Vec3, e1: Vec3, e2: Vec3) -> Option<(f64, f64, f64)> {
    let p = dir.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let q = o.cross(e1);
    let hit = (e2.dot(q) * inv, o.dot(p) * inv, dir.dot(q) * inv);
    (hit.0.is_finite() && hit.1.is_finite() && hit.2.is_finite()).then_some(hit)
}

/// A first guess `(s, w, t)` for Newton, with `(s, w)` the piece's local
/// parameters: from the corner triangle whose plane the ray meets more
/// inside, else the piece's centre. Clamped a little inside the piece, off
/// its edges, where a collapsed edge makes the Jacobian singular. `None`
/// when the ray meets both planes farther than `CULL` (in the piece's local
/// units) outside the piece: the piece is flat, so only a ray that grazes it
/// could then still cross it.
#[inline]
fn first_guess(piece: &Piece, ray: &Ray) -> Option<(f64, f64, f64)> {
    let [e10, e01, e11] = piece.edges;
    let o = ray.origin - piece.origin;
    let inside = |b1: f64, b2: f64| b1.min(b2).min(1.0 - b1 - b2);
    // Triangle (c00, c10, c11): local (b1 + b2, b2); (c00, c11, c01): (b1, b1 + b2).
    let lower = (!piece.thin[0])
        .then(|| plane_hit(ray.dir, o, e10, e11))
        .flatten()
        .map(|(t, b1, b2)| (inside(b1, b2), b1 + b2, b2, t));
    let upper = (!piece.thin[1])
        .then(|| plane_hit(ray.dir, o, e11, e01))
        .flatten()
        .map(|(t, b1, b2)| (inside(b1, b2), b1, b1 + b2, t));
    let best = match (lower, upper) {
        (Some(a), Some(b)) => Some(if a.0 >= b.0 { a } else { b }),
        (a, b) => a.or(b),
    };
    let clamp = |x: f64| x.clamp(1e-3, 1.0 - 1e-3);
    match best {
        Some((inside, _, _, _)) if inside < -CULL => None,
        Some((_, s, w, t)) => Some((clamp(s), clamp(w), t)),
        None => {
            let centre = piece.origin + 0.25 * (e10 + e01 + e11);
            let t = (centre - ray.origin).dot(ray.dir) / ray.dir.length_squared();
            Some((0.5, 0.5, t))
        }
    }
}

/// The residual Newton stops at: the rounding level of `S(u, v) − (o + t·d)`.
#[inline]
fn tolerance(patch: &Patch, ray: &Ray, t: f64) -> f64 {
    ERROR_SCALE * (patch.magnitude + max_abs(ray.origin) + t.abs() * max_abs(ray.dir))
}

/// Newton's method on `S(u, v) − (o + t·d) = 0` from `(u, v, t)`: the root
/// `(t, u, v)` once the residual is at rounding level, or `None` when the
/// system is singular, the iterate leaves the patch's neighbourhood, or it
/// has not converged after `NEWTON_STEPS` steps.
#[inline]
fn newton(patch: &Patch, ray: &Ray, mut u: f64, mut v: f64, mut t: f64) -> Option<(f64, f64, f64)> {
    for step in 0..=NEWTON_STEPS {
        let l = patch.local(u, v);
        let f = l.point - ray.at(t);
        if max_abs(f) <= tolerance(patch, ray, t) {
            return Some((t, u, v));
        }
        if step == NEWTON_STEPS {
            return None;
        }
        // Columns a = ∂S/∂u, b = ∂S/∂v, c = −d; solve J·δ = −F (Cramer).
        let (a, b, c, r) = (l.du, l.dv, -ray.dir, -f);
        let bc = b.cross(c);
        let det = a.dot(bc);
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let inv = 1.0 / det;
        u += r.dot(bc) * inv;
        v += a.dot(r.cross(c)) * inv;
        t += a.dot(b.cross(r)) * inv;
        if !(-0.5..=1.5).contains(&u) || !(-0.5..=1.5).contains(&v) || !t.is_finite() {
            return None;
        }
    }
    None
}

impl Shape for BezierPatches {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let c = self.intersect_candidate(ray)?;
        self.hit_from(ray, &c)
    }

    #[inline]
    fn intersect_candidate(&self, ray: &Ray) -> Option<Candidate> {
        let mut r = *ray;
        let mut best = None;
        self.bvh
            .traverse(&mut r, false, |k, r| match self.intersect_piece(k, r) {
                Some((t, u, v)) => {
                    r.t_max = t;
                    best = Some(Candidate {
                        t,
                        primitive: self.pieces[k].patch,
                        slot: k as u32,
                        barycentrics: [u, v],
                        member: 0,
                        surface: 0,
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
        self.bvh
            .traverse(&mut r, true, |k, r| self.intersect_piece(k, r).is_some())
    }

    fn hit_from(&self, ray: &Ray, c: &Candidate) -> Option<Hit> {
        let patch = &self.patches[self.pieces[c.slot as usize].patch as usize];
        let [u, v] = c.barycentrics;
        let point = patch.point(u, v);
        let residual = max_abs(point - ray.at(c.t));
        let error = residual + 2.0 * ERROR_SCALE * patch.magnitude;
        let normal = patch.normal(u, v);
        let uv = Vec2::new(u.clamp(0.0, 1.0), v.clamp(0.0, 1.0));
        let mut hit = Hit::new(c.t, point, error, normal, uv);
        hit.primitive = c.primitive;
        Some(hit)
    }

    fn bounds(&self) -> Aabb {
        self.bvh.bounds()
    }

    fn is_closed(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::patch_file::parse_patch_file;
    use crate::render::sampling::PixelRng;
    use crate::shapes::test_util::*;
    use crate::shapes::Triangle;

    const TEAPOT: &str = include_str!("../../tests/data/meshes/teapot.bpt");

    fn teapot_nets() -> Vec<Net> {
        parse_patch_file(TEAPOT).unwrap()
    }

    /// The net `(i/3, j/3, height(i, j))`, mapped by `place`.
    fn grid_net(height: impl Fn(usize, usize) -> f64, place: impl Fn(Vec3) -> Vec3) -> Net {
        std::array::from_fn(|k| {
            let (i, j) = (k / 4, k % 4);
            place(Vec3::new(i as f64 / 3.0, j as f64 / 3.0, height(i, j)))
        })
    }

    fn bernstein(c: [f64; 4], x: f64) -> f64 {
        cubic_basis(x).iter().zip(c).map(|(b, c)| b * c).sum()
    }

    fn bernstein_slope(c: [f64; 4], x: f64) -> f64 {
        let q = quadratic_basis(x);
        3.0 * (0..3).map(|i| q[i] * (c[i + 1] - c[i])).sum::<f64>()
    }

    fn random_unit(rng: &mut PixelRng) -> Vec3 {
        let z = 1.0 - 2.0 * rng.next_f64();
        let phi = std::f64::consts::TAU * rng.next_f64();
        let s = (1.0 - z * z).sqrt();
        Vec3::new(s * phi.cos(), s * phi.sin(), z)
    }

    /// Every query agrees with `intersect`, and its hit is valid.
    fn checked_hit(shape: &BezierPatches, ray: &Ray) -> Option<Hit> {
        let h = shape.intersect(ray);
        assert_eq!(shape.intersect_t(ray), h.map(|h| h.t), "{ray:?}");
        assert_eq!(shape.occluded(ray), h.is_some(), "{ray:?}");
        if let Some(h) = &h {
            assert_valid_hit(h);
            assert!(ray.accepts(h.t));
            assert!((ray.at(h.t) - h.point).abs().max_element() <= h.point_error, "{h:?}");
        }
        h
    }

    /// A flat patch at several scales and offsets: plane hits, (u, v) = (x, y)
    /// in the patch's own frame, exactly at the plane, and misses just off it.
    #[test]
    fn flat_patch_gives_plane_hits() {
        let mut rng = PixelRng::for_pixel(1, 2);
        for (scale, offset) in [
            (1.0, Vec3::ZERO),
            (1e6, Vec3::new(1e7, -3e7, 5e6)),
            (1e-6, Vec3::splat(2.0)),
        ] {
            let place = |p: Vec3| offset + scale * p;
            let shape = BezierPatches::new(vec![grid_net(|_, _| 0.0, place)]);
            assert_eq!(shape.patch_count(), 1);
            assert_eq!(shape.piece_count(), 1, "a flat patch needs no split");
            for k in 0..2000 {
                let (x, y) = (rng.next_f64(), rng.next_f64());
                let target = place(Vec3::new(x, y, 0.0));
                let from = random_unit(&mut rng);
                // Non-unit directions, from either side, some near grazing.
                let length = 0.1 + 10.0 * rng.next_f64();
                let origin = target + scale * (1.0 + 3.0 * rng.next_f64()) * from;
                let ray = Ray::new(origin, (target - origin).normalize() * length);
                let h = checked_hit(&shape, &ray).unwrap_or_else(|| panic!("ray {k} at ({x}, {y}) missed"));
                let tol = 1e-12 * (scale + max_abs(offset));
                assert!((h.point.z - offset.z).abs() <= tol.max(h.point_error), "{h:?}");
                assert!(
                    (h.uv - Vec2::new(x, y)).length() < 1e-9 / from.z.abs().max(1e-3),
                    "{h:?} ({x}, {y})"
                );
                assert!((h.point - target).length() <= 1e-9 * scale / from.z.abs().max(1e-3) + 4.0 * h.point_error);
                assert!(close(h.geometric_normal, Vec3::Z, 1e-15), "{h:?}");
                // Just beside the square: no hit.
                let outside = place(Vec3::new(1.0 + 1e-6, y, 0.0));
                let ray = Ray::new(origin, outside - origin);
                assert!(
                    checked_hit(&shape, &ray).is_none(),
                    "{scale} {ray:?} {:?}",
                    shape.intersect(&ray)
                );
            }
            // Along the plane itself (every point is a root): no panic;
            // parallel just above it: no hit.
            checked_hit(&shape, &Ray::new(place(Vec3::new(-1.0, 0.5, 0.0)), Vec3::X));
            let ray = Ray::new(place(Vec3::new(-1.0, 0.5, 1e-9)), Vec3::X);
            assert!(checked_hit(&shape, &ray).is_none());
        }
    }

    /// The patch (i/3, j/3, g_i·h_j) is the graph z = G(x)·H(y): hits lie on
    /// it, (u, v) = (x, y), normals are the graph's, and no nearer root of
    /// the graph lies along the ray.
    #[test]
    fn product_patch_hits_lie_on_the_graph() {
        let (g, h) = ([0.2, 1.0, -0.5, 0.3], [0.5, -0.4, 0.9, 0.1]);
        let shape = BezierPatches::new(vec![grid_net(|i, j| g[i] * h[j], |p| p)]);
        let height = |x: f64, y: f64| bernstein(g, x) * bernstein(h, y);
        let mut rng = PixelRng::for_pixel(7, 3);
        let (mut hits, mut far) = (0, 0);
        for k in 0..20_000 {
            let (x, y) = (rng.next_f64(), rng.next_f64());
            let target = Vec3::new(x, y, height(x, y));
            let mut from = random_unit(&mut rng);
            if k % 2 == 0 {
                from.z = from.z.abs() + 0.3; // mostly from above
            }
            let origin = target + 3.0 * from.normalize();
            let ray = Ray::new(origin, (target - origin) * (0.5 + rng.next_f64()));
            let normal_at = |x: f64, y: f64| {
                Vec3::new(
                    -bernstein_slope(g, x) * bernstein(h, y),
                    -bernstein(g, x) * bernstein_slope(h, y),
                    1.0,
                )
                .normalize()
            };
            if normal_at(x, y).dot(ray.dir.normalize()).abs() < 0.1 {
                // Grazing: Newton may find the other of two close roots.
                checked_hit(&shape, &ray);
                continue;
            }
            let Some(hit) = checked_hit(&shape, &ray) else {
                panic!("ray {k} aimed at the surface missed: {ray:?}");
            };
            hits += 1;
            let p = hit.point;
            assert!((p.z - height(p.x, p.y)).abs() < 1e-9, "{hit:?}");
            assert!((hit.uv - Vec2::new(p.x, p.y)).length() < 1e-12, "{hit:?}");
            let analytic = normal_at(p.x, p.y);
            assert!(
                (hit.geometric_normal - analytic).length() < 1e-9,
                "{hit:?} vs {analytic}"
            );
            // March to the hit: the graph's sign must not change before it.
            let side = |t: f64| {
                let q = ray.at(t);
                q.z - height(q.x, q.y)
            };
            let inside = |t: f64| {
                let q = ray.at(t);
                (0.0..=1.0).contains(&q.x) && (0.0..=1.0).contains(&q.y)
            };
            let steps = 400;
            let mut previous: Option<f64> = None;
            for s in 0..steps {
                let t = hit.t * (s as f64 + 0.5) / steps as f64 * (1.0 - 1e-6);
                let current = inside(t).then(|| side(t));
                if let (Some(a), Some(b)) = (previous, current) {
                    if a * b < 0.0 {
                        far += 1;
                        break;
                    }
                }
                previous = current;
            }
            // Aimed at a point of the surface: the hit is not past it.
            assert!(
                hit.point.distance(origin) <= target.distance(origin) + 1e-9,
                "{hit:?} past {target}"
            );
        }
        assert_eq!(far, 0, "{far} of {hits} hits are not the nearest root");
        assert!(hits > 15_000, "{hits} rays were not grazing");
    }

    /// A tessellation of every patch: `n × n` quads, two triangles each,
    /// and which patch and (u, v) cell each triangle came from.
    struct Tessellation {
        triangles: Vec<Triangle>,
        cells: Vec<(usize, usize, usize)>,
        bvh: Bvh,
        n: usize,
    }

    impl Tessellation {
        fn new(nets: &[Net], n: usize) -> Self {
            let mut triangles = Vec::new();
            let mut cells = Vec::new();
            for (k, net) in nets.iter().enumerate() {
                let patch = Patch::new(*net);
                let at = |i: usize, j: usize| patch.point(i as f64 / n as f64, j as f64 / n as f64);
                for i in 0..n {
                    for j in 0..n {
                        let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                        triangles.push(Triangle::new([a, b, c]));
                        triangles.push(Triangle::new([a, c, d]));
                        cells.extend([(k, i, j), (k, i, j)]);
                    }
                }
            }
            let (bvh, order) = Bvh::build_with(triangles.len(), |i| triangles[i].bounds());
            let triangles = order.iter().map(|&i| triangles[i as usize].clone()).collect();
            let cells = order.iter().map(|&i| cells[i as usize]).collect();
            Self {
                triangles,
                cells,
                bvh,
                n,
            }
        }

        /// The closest triangle hit: (t, triangle).
        fn hit(&self, ray: &Ray) -> Option<(f64, usize)> {
            let mut r = *ray;
            let mut best = None;
            self.bvh
                .traverse(&mut r, false, |k, r| match self.triangles[k].intersect_t(r) {
                    Some(t) => {
                        r.t_max = t;
                        best = Some((t, k));
                        true
                    }
                    None => false,
                });
            best
        }
    }

    /// The four edges of a net as their control points: u = 0, u = 1, v = 0, v = 1.
    fn edges(net: &Net) -> [[Vec3; 4]; 4] {
        [
            std::array::from_fn(|m| net[m]),
            std::array::from_fn(|m| net[12 + m]),
            std::array::from_fn(|m| net[m * 4]),
            std::array::from_fn(|m| net[m * 4 + 3]),
        ]
    }

    /// Per patch, its edges that no other patch edge shares (in either
    /// direction) and that do not collapse to a point.
    fn open_edges(nets: &[Net]) -> Vec<Vec<usize>> {
        let same = |a: &[Vec3; 4], b: &[Vec3; 4]| a == b || a.iter().rev().eq(b.iter());
        let shared = |k: usize, e: usize| {
            let edge = edges(&nets[k])[e];
            nets.iter()
                .enumerate()
                .any(|(m, other)| (0..4).any(|f| (m, f) != (k, e) && same(&edge, &edges(other)[f])))
        };
        (0..nets.len())
            .map(|k| {
                (0..4)
                    .filter(|&e| {
                        let edge = edges(&nets[k])[e];
                        !edge.iter().all(|&p| p == edge[0]) && !shared(k, e)
                    })
                    .collect()
            })
            .collect()
    }

    /// Dense grids of rays at the teapot from several directions, against a
    /// 64 × 64 tessellation of every patch: a ray that hits the tessellation
    /// away from silhouettes and open edges hits the patches (no cracks),
    /// at nearly the same distance; the other way round, disagreements are
    /// rare and near silhouettes.
    #[test]
    fn teapot_agrees_with_a_fine_tessellation() {
        let nets = teapot_nets();
        let shape = BezierPatches::new(nets.clone());
        let tess = Tessellation::new(&nets, 64);
        let open = open_edges(&nets);
        let b = shape.bounds();
        let (centre, radius) = (b.center(), 0.5 * b.extent().length());
        let n = 200;
        let (mut cracks, mut extra, mut both, mut total) = (0, 0, 0, 0);
        for dir in [
            Vec3::new(0.0, 0.0, -1.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(1.0, -2.0, 0.7).normalize(),
            Vec3::new(-0.3, 0.5, 1.0).normalize(),
        ] {
            let (e1, e2) = crate::math::orthonormal_basis(dir);
            for i in 0..n {
                for j in 0..n {
                    let s = (i as f64 + 0.5) / n as f64 * 2.0 - 1.0;
                    let w = (j as f64 + 0.5) / n as f64 * 2.0 - 1.0;
                    let origin = centre + radius * (s * e1 + w * e2) - 2.0 * radius * dir;
                    let ray = Ray::new(origin, dir);
                    total += 1;
                    let patch_hit = checked_hit(&shape, &ray);
                    let tess_hit = tess.hit(&ray);
                    match (patch_hit, tess_hit) {
                        (Some(p), Some((t, k))) => {
                            both += 1;
                            let cos = tess.triangles[k].normal().dot(dir).abs();
                            if cos.min(p.geometric_normal.dot(dir).abs()) > 0.2 {
                                assert!((p.t - t).abs() < 2e-3, "{} vs {t}: {ray:?}", p.t);
                            }
                        }
                        (None, Some((_, k))) => {
                            let cos = tess.triangles[k].normal().dot(dir).abs();
                            let (patch, ci, cj) = tess.cells[k];
                            let last = tess.n - 1;
                            let near_open = open[patch].iter().any(|&e| match e {
                                0 => ci <= 1,
                                1 => ci >= last - 1,
                                2 => cj <= 1,
                                _ => cj >= last - 1,
                            });
                            if cos > 0.05 && !near_open {
                                cracks += 1;
                                eprintln!("crack: {ray:?}, patch {patch} cell ({ci}, {cj}), cos {cos}");
                            }
                            extra += 1;
                        }
                        (Some(_), None) => extra += 1,
                        (None, None) => {}
                    }
                }
            }
        }
        assert_eq!(
            cracks, 0,
            "{cracks} rays through the tessellation's interior missed the patches"
        );
        assert!(both > total / 10, "{both} of {total}: the grid must mostly hit");
        assert!(
            extra * 200 < both,
            "{extra} disagreements near silhouettes, {both} agreements"
        );
    }

    /// Rays aimed at points of every edge two teapot patches share, from
    /// outside along the normal and obliquely: all hit, at that point.
    #[test]
    fn rays_at_shared_teapot_edges_hit() {
        let nets = teapot_nets();
        let shape = BezierPatches::new(nets.clone());
        let open = open_edges(&nets);
        let mut rng = PixelRng::for_pixel(11, 13);
        let mut checked = 0;
        for (k, net) in nets.iter().enumerate() {
            let patch = Patch::new(*net);
            for edge in (0..4).filter(|e| !open[k].contains(e)) {
                for m in 1..20 {
                    let s = m as f64 / 20.0;
                    let (u, v) = match edge {
                        0 => (0.0, s),
                        1 => (1.0, s),
                        2 => (s, 0.0),
                        _ => (s, 1.0),
                    };
                    let target = patch.point(u, v);
                    let n = patch.normal(u, v);
                    for tilt in [Vec3::ZERO, 0.5 * random_unit(&mut rng)] {
                        let from = (n + tilt).normalize();
                        let origin = target + 0.5 * from;
                        let ray = Ray::new(origin, target - origin);
                        let h = checked_hit(&shape, &ray)
                            .unwrap_or_else(|| panic!("patch {k} edge {edge} at {s}: {ray:?}"));
                        // Another part of the teapot may lie in front (the spout, the handle).
                        assert!(h.t <= 1.0 + 1e-9, "patch {k} edge {edge} at {s}: {h:?}");
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 1500, "{checked} edge rays");
    }

    /// At the collapsed edge of the lid's top and of the bottom (a whole row
    /// of control points is one point), the normal is finite, unit and the
    /// limit of the normals beside it; rays through the poles hit.
    /// Where the CPU has AVX2 and FMA, its sums agree with the portable
    /// ones to rounding, on every teapot patch (and a patch far from the
    /// origin), and a collapsed edge's derivative is exactly zero in both.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_sums_agree_with_the_portable_ones() {
        if !crate::accel::bvh::has_avx2_fma() {
            return;
        }
        let mut rng = PixelRng::for_pixel(7, 3);
        let mut nets = teapot_nets();
        nets.push(nets[5].map(|p| p * 1e-3 + Vec3::new(4e6, -2e6, 1e5)));
        for net in nets {
            let patch = Patch::new(net);
            let scale = patch.magnitude;
            for _ in 0..500 {
                let (u, v) = (rng.next_f64(), rng.next_f64());
                let (a, b) = (patch.local_portable(u, v), unsafe { patch.local_avx2(u, v) });
                for (x, y) in [(a.point, b.point), (a.du, b.du), (a.dv, b.dv)] {
                    let d = (x - y).abs().max_element();
                    assert!(d <= 64.0 * f64::EPSILON * scale, "({u}, {v}): {x} vs {y}");
                }
            }
            if net[..4].iter().all(|&p| p == net[0]) {
                for m in 0..=10 {
                    let v = m as f64 / 10.0;
                    assert_eq!(unsafe { patch.local_avx2(0.0, v) }.dv, Vec3::ZERO);
                    assert_eq!(patch.local_portable(0.0, v).dv, Vec3::ZERO);
                }
            }
        }
    }

    #[test]
    fn normals_at_collapsed_edges_are_the_limit() {
        let nets = teapot_nets();
        for k in [20, 21, 22, 23, 28, 29, 30, 31] {
            assert!(
                nets[k][..4].iter().all(|&p| p == nets[k][0]),
                "patch {k} collapses at u = 0"
            );
            let patch = Patch::new(nets[k]);
            for m in 0..=10 {
                let v = m as f64 / 10.0;
                let at_edge = patch.normal(0.0, v);
                assert!(at_edge.is_finite() && (at_edge.length() - 1.0).abs() < 1e-12);
                for du in [1e-4, 1e-8, 1e-12] {
                    let beside = patch.normal(du, v);
                    assert!(
                        (at_edge - beside).length() < 1e-3 * (du / 1e-4).max(1e-8),
                        "patch {k} v {v} du {du}: {at_edge} vs {beside}"
                    );
                }
            }
        }
        let shape = BezierPatches::new(nets);
        // The lid's top pole faces up, the bottom's faces along ±z.
        for (origin, dir) in [
            (Vec3::new(0.0, 0.0, 5.0), -Vec3::Z),
            (Vec3::new(0.0, 0.0, -2.0), Vec3::Z),
        ] {
            let h = checked_hit(&shape, &Ray::new(origin, dir)).unwrap();
            assert!(h.point.x.abs() < 1e-12 && h.point.y.abs() < 1e-12, "{h:?}");
            assert!(h.geometric_normal.z.abs() > 1.0 - 1e-9, "{h:?}");
            // Just off the pole, on every side: still hit, normal nearly vertical.
            for a in 0..16 {
                let phi = a as f64 * std::f64::consts::TAU / 16.0;
                for r in [1e-12, 1e-6, 1e-3] {
                    let o = origin + r * Vec3::new(phi.cos(), phi.sin(), 0.0);
                    let h2 = checked_hit(&shape, &Ray::new(o, dir)).unwrap_or_else(|| panic!("{o} missed"));
                    assert!(
                        (h2.geometric_normal - h.geometric_normal).length() < 1e-2,
                        "{h2:?} vs {h:?}"
                    );
                }
            }
        }
    }

    /// Grazing rays, rays along the axes, rays from inside and from the
    /// surface, huge and tiny direction lengths: valid answers, no panic;
    /// scaling the direction scales t; a ray leaving a hit does not hit
    /// its own start again.
    #[test]
    fn awkward_teapot_rays() {
        let nets = teapot_nets();
        let shape = BezierPatches::new(nets);
        let b = shape.bounds();
        let mut rng = PixelRng::for_pixel(21, 8);
        let mut self_hits = 0;
        for k in 0..20_000 {
            let inside_box = b.min + b.extent() * Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64());
            let dir = match k % 4 {
                0 => Vec3::X,
                1 => -Vec3::Z,
                _ => random_unit(&mut rng),
            };
            let ray = Ray::new(inside_box - 5.0 * dir, dir);
            let Some(h) = checked_hit(&shape, &ray) else { continue };
            // Same hit with a scaled direction.
            for scale in [1e-6, 3.0, 1e5] {
                let scaled = Ray::new(ray.origin, dir * scale);
                let h2 = checked_hit(&shape, &scaled).expect("scaled ray misses");
                assert!((h2.t * scale - h.t).abs() < 1e-9 * h.t, "{h:?} vs {h2:?}");
            }
            // Grazing: along the tangent plane, through the hit point.
            let (t1, _) = crate::math::orthonormal_basis(h.geometric_normal);
            checked_hit(&shape, &Ray::new(h.point - t1, t1));
            checked_hit(&shape, &Ray::new(h.point, t1));
            // Leaving the hit, reflected: the start point is not hit again.
            let n = h.geometric_normal;
            let out = dir - 2.0 * dir.dot(n) * n;
            let spawned = Ray::new(h.spawn_origin(out), out);
            if let Some(h3) = checked_hit(&shape, &spawned) {
                if (h3.point - h.point).length() < 1e-9 {
                    self_hits += 1;
                }
            }
        }
        assert_eq!(self_hits, 0, "{self_hits} spawned rays hit their own start");
        // From inside the body (its lower half is closed): every ray out hits.
        for _ in 0..5000 {
            let mut d = random_unit(&mut rng);
            d.z *= 0.3;
            let ray = Ray::new(Vec3::new(0.0, 0.0, 1.0), d);
            assert!(checked_hit(&shape, &ray).is_some(), "{ray:?} escaped");
        }
    }
}
