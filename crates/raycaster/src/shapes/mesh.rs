//! Triangle mesh: `f32` triangles in blocks of four, optional per-vertex
//! normals, colours and texture coordinates, and a BVH of its own over its
//! triangles. A mesh answers the same
//! questions as any shape, so the scene's BVH holds it as one primitive (a
//! two-level BVH, the pattern instancing builds on).
//!
//! Storage: the triangles' vertices in BVH leaf order, four to a
//! `TriangleBlock` (36 bytes a slot, each leaf padded to whole blocks),
//! and the file's number of each slot's triangle (4 bytes). Vertex
//! positions are not kept apart: a block holds what the test reads, with
//! no gather through an index list (Embree's `Triangle4`). Three indices a
//! slot and the per-vertex normals, colours and (u, v) are kept only when
//! the file has attributes; a material index a slot only when it uses
//! several.
//!
//! Intersection is two-phase: the walk finds the closest triangle's
//! [`Candidate`] (t, the slot, its barycentrics); the full [`Hit`] is
//! built once, for the winner, by [`Shape::hit_from`]. The walk is compiled
//! three times (see `dispatch`): the portable one tests a block's
//! triangles one after another, the AVX2 one all four at once, and the
//! AVX-512 one is the AVX2 code with 32 vector registers.
//!
//! Guarantees: the ray–triangle test is Woop, Benthin and Wald's watertight
//! algorithm (JCGT 2013), in `f64` on vertices that are exact in `f64`
//! (see `triangle_block.rs`). The ray's permutation and shear are
//! computed once per ray; each vertex is transformed the same way in every
//! triangle that shares it, so the 2-D edge function of a shared edge is
//! exactly negated between its two triangles: a ray through a shared edge
//! or vertex hits at least one of them, and a degenerate triangle (zero
//! determinant) is never hit. All the walks give bit-identical results. The
//! hit point's error bound is pbrt-v4's γ₇·Σ|bᵢ pᵢ|.

#[cfg(target_arch = "x86_64")]
use super::triangle_block::Sheared4;
use super::triangle_block::{Sheared, TriangleBlock, LANES};
use super::{Candidate, Shape};
use crate::accel::Bvh;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::{max_abs, Vec2, Vec3, ERROR_SCALE};
use std::borrow::Cow;

/// A triangle mesh ready to intersect (see the module docs).
#[derive(Clone, Debug)]
pub struct Mesh {
    /// The triangles' vertices and the file's number of each (`u32::MAX`:
    /// padding), in BVH leaf order, each leaf in whole blocks.
    blocks: Vec<TriangleBlock>,
    normals: Vec<[f32; 3]>,
    uvs: Vec<[f32; 2]>,
    colors: Vec<[f32; 3]>,
    /// Vertex indices of each slot of `blocks`, for the attributes; empty
    /// when there are none.
    triangles: Vec<[u32; 3]>,
    /// Scene material of each slot; empty when the triangles share one.
    materials: Vec<u32>,
    /// Whether the mesh bounds a solid (see [`MeshParts::check_closed`]).
    closed: bool,
    bvh: Bvh,
}

/// Why a mesh cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// No triangles at all.
    #[error("the mesh has no triangles")]
    Empty,
    /// An index beyond the vertex list.
    #[error("triangle {triangle} uses vertex {index}, but there are only {count} vertices")]
    IndexOutOfRange {
        /// The triangle's number.
        triangle: usize,
        /// The bad index.
        index: u32,
        /// Number of vertices.
        count: usize,
    },
    /// A triangle uses a NaN or infinite vertex.
    #[error("triangle {triangle} uses vertex {index}, which is not finite")]
    NotFinite {
        /// The triangle's number.
        triangle: usize,
        /// The bad vertex.
        index: u32,
    },
    /// An attribute list of the wrong length.
    #[error("{what}: {got} entries for {count} vertices")]
    AttributeCount {
        /// Which list.
        what: &'static str,
        /// Its length.
        got: usize,
        /// Number of vertices.
        count: usize,
    },
}

/// The geometry and attributes a mesh is built from (see [`Mesh::new`]).
#[derive(Clone, Debug, Default)]
pub struct MeshParts<'a> {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Per-vertex shading normals, or empty (flat shading).
    pub normals: Vec<[f32; 3]>,
    /// Per-vertex texture coordinates, or empty.
    pub uvs: Vec<[f32; 2]>,
    /// Per-vertex colours, or empty.
    pub colors: Vec<[f32; 3]>,
    /// Triangles, in file order; borrowed where the caller keeps them
    /// anyway (the mesh stores its own copy, in BVH order).
    pub triangles: Cow<'a, [[u32; 3]]>,
    /// Per-triangle scene material, or empty.
    pub materials: Vec<u32>,
    /// Check whether the mesh is closed (every edge shared by exactly two
    /// triangles), which decides whether refracted rays enter and leave it
    /// as a medium. Costs a sort of the edges, so it is asked for only when
    /// the mesh transmits light; unchecked meshes count as closed.
    pub check_closed: bool,
}

/// Whether every edge of `triangles` is shared by exactly two of them,
/// vertices at the same place counting as one (files split a vertex where
/// its normal or (u, v) changes).
fn is_closed(triangles: &[[u32; 3]], positions: &[[f32; 3]]) -> bool {
    let key = |i: u32| positions[i as usize].map(|x| (x + 0.0).to_bits());
    let mut by_place: Vec<u32> = (0..positions.len() as u32).collect();
    by_place.sort_unstable_by_key(|&i| key(i));
    let mut place = vec![0u32; positions.len()];
    for run in by_place.chunk_by(|&a, &b| key(a) == key(b)) {
        for &i in run {
            place[i as usize] = run[0];
        }
    }
    let mut edges: Vec<u64> = triangles
        .iter()
        .map(|t| t.map(|i| place[i as usize]))
        .flat_map(|[a, b, c]| [(a, b), (b, c), (c, a)])
        .map(|(p, q)| (p.min(q) as u64) << 32 | p.max(q) as u64)
        .collect();
    edges.sort_unstable();
    edges.chunk_by(|x, y| x == y).all(|run| run.len() == 2)
}

#[inline]
fn v3(p: [f32; 3]) -> Vec3 {
    Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

impl Mesh {
    /// Builds the mesh and its BVH. Attribute lists must be empty or have
    /// one entry per position; every index must name a finite vertex.
    pub fn new(parts: MeshParts<'_>) -> Result<Self, MeshError> {
        let MeshParts {
            positions,
            normals,
            uvs,
            colors,
            triangles,
            materials,
            check_closed,
        } = parts;
        let count = positions.len();
        for (what, got) in [("normals", normals.len()), ("uvs", uvs.len()), ("colors", colors.len())] {
            if got != 0 && got != count {
                return Err(MeshError::AttributeCount { what, got, count });
            }
        }
        if triangles.is_empty() {
            return Err(MeshError::Empty);
        }
        for (i, tri) in triangles.iter().enumerate() {
            for &index in tri {
                let p = positions.get(index as usize).ok_or(MeshError::IndexOutOfRange {
                    triangle: i,
                    index,
                    count,
                })?;
                if !p.iter().all(|c| c.is_finite()) {
                    return Err(MeshError::NotFinite { triangle: i, index });
                }
            }
        }
        let (mut bvh, order) = Bvh::build_blocked(triangles.len(), LANES, |i| {
            Aabb::from_points(triangles[i].iter().map(|&k| v3(positions[k as usize])))
        });
        let closed = !check_closed || is_closed(&triangles, &positions);
        // Slot j holds triangle `file[j]` (u32::MAX: padding).
        let file: Vec<u32> = bvh
            .pad_leaves(LANES)
            .into_iter()
            .map(|k| if k == u32::MAX { k } else { order[k as usize] })
            .collect();
        bvh.name_leaves_by_block(LANES);
        drop(order);
        // A padding lane repeats lane 0 of its block (padding ends a leaf,
        // which starts a block) rather than holding an empty triangle: the
        // repeat never wins, since of equal hits the first lane is kept,
        // and unlike an empty triangle, which lies on the edge lines of
        // every ray, it lets a block that the ray misses be rejected early.
        let mut blocks = crate::accel::huge_pages::vec_with_capacity(file.len() / LANES);
        blocks.resize(file.len() / LANES, TriangleBlock::default());
        for (j, &i) in file.iter().enumerate() {
            let i = if i == u32::MAX { file[j - j % LANES] } else { i };
            let tri = triangles[i as usize].map(|k| positions[k as usize]);
            blocks[j / LANES].set(j % LANES, tri);
            blocks[j / LANES].set_id(j % LANES, file[j]);
        }
        drop(positions);
        let has_attributes = !(normals.is_empty() && uvs.is_empty() && colors.is_empty());
        let stored = if has_attributes {
            let t = &triangles;
            file.iter()
                .map(|&i| if i == u32::MAX { [0; 3] } else { t[i as usize] })
                .collect()
        } else {
            Vec::new()
        };
        drop(triangles);
        let materials = if materials.is_empty() {
            materials
        } else {
            file.iter()
                .map(|&i| if i == u32::MAX { 0 } else { materials[i as usize] })
                .collect()
        };
        Ok(Self {
            blocks,
            normals,
            uvs,
            colors,
            triangles: stored,
            materials,
            closed,
            bvh,
        })
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        let ids = self.blocks.iter().flat_map(|b| (0..LANES).map(|lane| b.id(lane)));
        ids.filter(|&i| i != u32::MAX).count()
    }

    /// Bytes held by the mesh and its BVH.
    pub fn memory_bytes(&self) -> usize {
        use std::mem::size_of_val;
        size_of_val(&self.blocks[..])
            + size_of_val(&self.normals[..])
            + size_of_val(&self.uvs[..])
            + size_of_val(&self.colors[..])
            + size_of_val(&self.triangles[..])
            + size_of_val(&self.materials[..])
            + self.bvh.memory_bytes()
    }

    /// The scene material of the candidate's triangle, when the mesh has
    /// one per triangle.
    #[inline]
    pub fn material(&self, c: &Candidate) -> Option<u32> {
        self.materials.get(c.slot as usize).copied()
    }

    /// Whether the mesh bounds a solid.
    pub fn closed(&self) -> bool {
        self.closed
    }

    /// Whether the triangles have materials of their own.
    pub fn has_triangle_materials(&self) -> bool {
        !self.materials.is_empty()
    }

    /// For a mesh with materials per triangle: the fraction of light that
    /// passes along the segment `ray`, the product of `transmit(material)`
    /// over the triangles it crosses (0 as soon as one is opaque).
    pub fn transmittance(&self, ray: &Ray, transmit: impl Fn(u32) -> f64) -> f64 {
        let sheared = Sheared::new(ray);
        let (mut r, mut through) = (*ray, 1.0);
        let blocked = self.bvh.traverse_leaves(&mut r, true, |first, count, r| {
            for b in Self::leaf_blocks(first, count) {
                let mut m = sheared.hit4_portable(&self.blocks[b], r).mask;
                while m != 0 {
                    let slot = b * LANES + m.trailing_zeros() as usize;
                    m &= m - 1;
                    if self.blocks[b].id(slot % LANES) == u32::MAX {
                        continue; // a padding repeat
                    }
                    through *= transmit(self.materials.get(slot).copied().unwrap_or(0));
                    if through == 0.0 {
                        return true;
                    }
                }
            }
            false
        });
        if blocked {
            0.0
        } else {
            through
        }
    }

    /// The blocks of the leaf the walk names `(first, count)`: its first
    /// block and their number (`Bvh::name_leaves_by_block`).
    #[inline(always)]
    fn leaf_blocks(first: usize, count: usize) -> std::ops::Range<usize> {
        first..first + count
    }

    #[inline]
    fn vertices(&self, slot: usize) -> [[f32; 3]; 3] {
        self.blocks[slot / LANES].get(slot % LANES)
    }
}

/// The closest-hit and any-hit walks, written once for the leaf tests
/// `$closest` and `$any` (methods of [`Sheared`]) and compiled once per kind
/// of CPU.
macro_rules! mesh_walks {
    ($closest_walk:ident, $occluded_walk:ident, $walk:ident, $sheared:ty, $make:expr, $closest:ident, $any:ident $(, #[$attr:meta])*) => {
        $(#[$attr])*
        #[allow(unused_unsafe)]
        fn $closest_walk(mesh: &Mesh, ray: &Ray) -> Option<Candidate> {
            // Made at the first leaf: most rays that miss reach none.
            let mut sheared = None;
            // The closest hit so far: its slot, t and barycentrics (the
            // candidate is made once, after the walk).
            let mut best = (0, 0.0, 0.0, 0.0);
            // SAFETY: the AVX2 walk runs only where the CPU has AVX2.
            let hit = unsafe { mesh.bvh.$walk(&mut ray.clone(), false, |first, count: usize, r: &mut Ray| {
                // SAFETY: the AVX2 copy runs only where the CPU has AVX2.
                let sheared: &$sheared = sheared.get_or_insert_with(|| unsafe { $make(ray) });
                let blocks = Mesh::leaf_blocks(first, count);
                let base = blocks.start * LANES;
                // SAFETY: leaves name whole blocks (`Bvh::pad_leaves`); the
                // AVX2 copy runs only where the CPU has AVX2.
                let Some(h) = (unsafe { sheared.$closest(mesh.blocks.get_unchecked(blocks), r) }) else {
                    return false;
                };
                best = (base + h.slot, h.t, h.b1, h.b2);
                true
            }) };
            // A miss returns at once: no candidate's fields to write.
            if !hit {
                return None;
            }
            let (slot, t, b1, b2) = best;
            // SAFETY: the hit's block is one of the mesh's.
            let block = unsafe { mesh.blocks.get_unchecked(slot / LANES) };
            Some(Candidate {
                t,
                primitive: block.id(slot % LANES),
                slot: slot as u32,
                barycentrics: [b1, b2],
                member: 0,
                surface: 0,
            })
        }

        $(#[$attr])*
        #[allow(unused_unsafe)]
        fn $occluded_walk(mesh: &Mesh, ray: &Ray) -> bool {
            let mut sheared = None;
            // SAFETY: as in the closest-hit walk.
            unsafe { mesh.bvh.$walk(&mut ray.clone(), true, |first, count: usize, r: &mut Ray| {
                // SAFETY: the AVX2 copy runs only where the CPU has AVX2.
                let sheared: &$sheared = sheared.get_or_insert_with(|| unsafe { $make(ray) });
                sheared.$any(mesh.blocks.get_unchecked(Mesh::leaf_blocks(first, count)), r)
            }) }
        }
    };
}

/// The mesh walks for the portable baseline and, on x86-64, for AVX2
/// (which tests a block's four `f64` lanes in one register) and for
/// AVX-512 (the AVX2 code with 32 vector registers: the node test's and
/// the triangle test's per-ray terms then all stay in registers), chosen
/// at run time by what the CPU has. All give the same bits.
mod dispatch {
    use super::*;

    mesh_walks!(
        closest_portable,
        occluded_portable,
        walk,
        Sheared,
        Sheared::new,
        closest_portable,
        any_portable
    );
    #[cfg(target_arch = "x86_64")]
    mesh_walks!(
        closest_avx2,
        occluded_avx2,
        walk_avx2,
        Sheared4,
        Sheared4::from_ray,
        closest_avx2,
        any_avx2,
        #[target_feature(enable = "avx2,fma,bmi1,popcnt")]
    );
    #[cfg(target_arch = "x86_64")]
    mesh_walks!(
        closest_avx512,
        occluded_avx512,
        walk_avx2,
        Sheared4,
        Sheared4::from_ray,
        closest_avx512,
        any_avx512,
        #[target_feature(enable = "avx2,fma,bmi1,popcnt,avx512f,avx512vl")]
    );

    #[cfg(target_arch = "x86_64")]
    use crate::accel::bvh::{has_avx2_fma, has_avx512};

    #[inline(always)]
    pub fn closest(mesh: &Mesh, ray: &Ray) -> Option<Candidate> {
        #[cfg(target_arch = "x86_64")]
        if has_avx512() {
            // SAFETY: the CPU has the features `closest_avx512` is compiled for.
            return unsafe { closest_avx512(mesh, ray) };
        } else if has_avx2_fma() {
            // SAFETY: the CPU has the features `closest_avx2` is compiled for.
            return unsafe { closest_avx2(mesh, ray) };
        }
        closest_portable(mesh, ray)
    }

    #[inline]
    pub fn occluded(mesh: &Mesh, ray: &Ray) -> bool {
        #[cfg(target_arch = "x86_64")]
        if has_avx512() {
            // SAFETY: as above.
            return unsafe { occluded_avx512(mesh, ray) };
        } else if has_avx2_fma() {
            // SAFETY: as above.
            return unsafe { occluded_avx2(mesh, ray) };
        }
        occluded_portable(mesh, ray)
    }

    /// Every copy of the walks this CPU can run, by name (for tests that
    /// hold them to the same answers).
    #[cfg(test)]
    #[allow(clippy::type_complexity)]
    pub fn all() -> Vec<(
        &'static str,
        fn(&Mesh, &Ray) -> Option<Candidate>,
        fn(&Mesh, &Ray) -> bool,
    )> {
        let mut walks: Vec<(
            &'static str,
            fn(&Mesh, &Ray) -> Option<Candidate>,
            fn(&Mesh, &Ray) -> bool,
        )> = vec![("portable", closest_portable, occluded_portable)];
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY (both): each copy is listed only where the CPU has
            // what it is compiled for.
            if has_avx2_fma() {
                walks.push((
                    "avx2",
                    |m, r| unsafe { closest_avx2(m, r) },
                    |m, r| unsafe { occluded_avx2(m, r) },
                ));
            }
            if has_avx512() {
                walks.push((
                    "avx512",
                    |m, r| unsafe { closest_avx512(m, r) },
                    |m, r| unsafe { occluded_avx512(m, r) },
                ));
            }
        }
        walks
    }
}

impl Shape for Mesh {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let c = self.intersect_candidate(ray)?;
        self.hit_from(ray, &c)
    }

    #[inline(always)]
    fn intersect_candidate(&self, ray: &Ray) -> Option<Candidate> {
        dispatch::closest(self, ray)
    }

    #[inline]
    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.intersect_candidate(ray).map(|c| c.t)
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        dispatch::occluded(self, ray)
    }

    fn hit_from(&self, _ray: &Ray, c: &Candidate) -> Option<Hit> {
        let k = c.slot as usize;
        let [b1, b2] = c.barycentrics;
        let b = [1.0 - b1 - b2, b1, b2];
        let [p0, p1, p2] = self.vertices(k).map(v3);
        let (w0, w1, w2) = (b[0] * p0, b[1] * p1, b[2] * p2);
        let point = w0 + w1 + w2;
        let error = ERROR_SCALE * max_abs(w0.abs() + w1.abs() + w2.abs());
        let n = (p1 - p0).cross(p2 - p0);
        let normal = if n.length_squared() > 0.0 {
            n.normalize()
        } else {
            Vec3::Z
        };
        let mut hit = Hit::new(c.t, point, error, normal, Vec2::new(b1, b2));
        hit.primitive = c.primitive;
        let Some(&idx) = self.triangles.get(k) else {
            return Some(hit);
        };
        let idx = idx.map(|i| i as usize);
        let blend3 = |a: &[[f32; 3]]| b[0] * v3(a[idx[0]]) + b[1] * v3(a[idx[1]]) + b[2] * v3(a[idx[2]]);
        if !self.normals.is_empty() {
            let ns = blend3(&self.normals);
            // A zero normal (a vertex without one) falls back to the face's.
            if ns.length_squared() > 0.0 && ns.is_finite() {
                hit.shading_normal = ns.normalize();
            }
        }
        if !self.colors.is_empty() {
            hit.vertex_color = Some(blend3(&self.colors));
        }
        if !self.uvs.is_empty() {
            let uv = |i: usize| Vec2::new(self.uvs[i][0] as f64, self.uvs[i][1] as f64);
            hit.uv = b[0] * uv(idx[0]) + b[1] * uv(idx[1]) + b[2] * uv(idx[2]);
        }
        Some(hit)
    }

    fn bounds(&self) -> Aabb {
        self.bvh.bounds()
    }

    fn is_closed(&self) -> bool {
        self.closed
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::render::sampling::PixelRng;
    use crate::shapes::Triangle;
    use std::collections::HashMap;

    /// A closed unit sphere: an octahedron subdivided `levels` times, with
    /// shared vertices (each edge's midpoint made once), pushed out to radius 1.
    pub(crate) fn geosphere(levels: u32) -> MeshParts<'static> {
        let mut positions: Vec<[f32; 3]> = vec![
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        let mut triangles: Vec<[u32; 3]> = vec![
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ];
        for _ in 0..levels {
            let mut midpoints: HashMap<(u32, u32), u32> = HashMap::new();
            let mut mid = |a: u32, b: u32, positions: &mut Vec<[f32; 3]>| {
                *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    let (p, q) = (v3(positions[a as usize]), v3(positions[b as usize]));
                    let m = ((p + q) * 0.5).normalize();
                    positions.push([m.x as f32, m.y as f32, m.z as f32]);
                    positions.len() as u32 - 1
                })
            };
            let mut next = Vec::with_capacity(triangles.len() * 4);
            for [a, b, c] in triangles {
                let (ab, bc, ca) = (
                    mid(a, b, &mut positions),
                    mid(b, c, &mut positions),
                    mid(c, a, &mut positions),
                );
                next.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
            }
            triangles = next;
        }
        MeshParts {
            positions,
            triangles: triangles.into(),
            ..Default::default()
        }
    }

    fn random_unit(rng: &mut PixelRng) -> Vec3 {
        let z = 1.0 - 2.0 * rng.next_f64();
        let phi = std::f64::consts::TAU * rng.next_f64();
        let s = (1.0 - z * z).sqrt();
        Vec3::new(s * phi.cos(), s * phi.sin(), z)
    }

    /// A million rays from inside a closed mesh, a third aimed exactly at
    /// its vertices and a third at points on its edges (where a test that is
    /// not watertight lets rays slip through): every one hits.
    #[test]
    fn no_ray_escapes_a_closed_mesh() {
        let parts = geosphere(4);
        let mesh = Mesh::new(parts.clone()).unwrap();
        let mut rng = PixelRng::for_pixel(17, 4);
        let mut escaped = 0;
        for i in 0..1_000_000u32 {
            let origin = 0.9 * rng.next_f64().cbrt() * random_unit(&mut rng);
            let tri = parts.triangles[(rng.next_u64() % parts.triangles.len() as u64) as usize];
            let (a, b) = (
                v3(parts.positions[tri[0] as usize]),
                v3(parts.positions[tri[1] as usize]),
            );
            let dir = match i % 3 {
                0 => a - origin,
                1 => a + rng.next_f64() * (b - a) - origin,
                _ => random_unit(&mut rng),
            };
            let ray = Ray::new(origin, dir.normalize());
            if !mesh.occluded(&ray) || mesh.intersect_candidate(&ray).is_none() {
                escaped += 1;
            }
        }
        assert_eq!(escaped, 0, "{escaped} of a million rays escaped the closed mesh");
    }

    /// The mesh finds the same closest triangle and distance as testing every
    /// triangle on its own, and its full hit is that triangle's.
    #[test]
    fn agrees_with_brute_force_over_its_triangles() {
        let mut parts = geosphere(2);
        // Shuffle the file order so that ids and BVH slots differ.
        parts.triangles.to_mut().reverse();
        let mesh = Mesh::new(parts.clone()).unwrap();
        let singles: Vec<Triangle> = parts
            .triangles
            .iter()
            .map(|t| Triangle::new(t.map(|i| v3(parts.positions[i as usize]))))
            .collect();
        let mut rng = PixelRng::for_pixel(3, 9);
        let (mut hits, mut checked) = (0, 0);
        for _ in 0..20_000 {
            let origin = 3.0 * random_unit(&mut rng);
            let target = 0.8 * random_unit(&mut rng);
            let ray = Ray::new(origin, (target - origin).normalize());
            let brute = singles
                .iter()
                .enumerate()
                .filter_map(|(i, t)| t.intersect_t(&ray).map(|t| (t, i)))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let got = mesh.intersect_candidate(&ray);
            match (brute, got) {
                (None, None) => {}
                (Some((t, i)), Some(c)) => {
                    // The single triangle's edge functions are computed
                    // with one rounding fewer: t agrees to a few ulps.
                    assert!((c.t - t).abs() <= 1e-14 * t, "{} against {t}", c.t);
                    // Rays through a shared edge may report either triangle.
                    if c.primitive as usize != i {
                        let other = singles[c.primitive as usize].intersect_t(&ray).unwrap();
                        assert!((other - t).abs() <= 1e-14 * t);
                    }
                    let h = mesh.hit_from(&ray, &c).unwrap();
                    let reference = singles[c.primitive as usize].intersect(&ray).unwrap();
                    assert!((h.point - reference.point).length() < 1e-12);
                    assert!((h.geometric_normal - reference.geometric_normal).length() < 1e-6);
                    assert_eq!(h.primitive, c.primitive);
                    hits += 1;
                }
                other => panic!("brute force and mesh disagree: {other:?}"),
            }
            checked += 1;
        }
        assert!(hits > 10_000 && checked == 20_000, "{hits} hits");
    }

    /// The portable, AVX2 and AVX-512 walks (those this CPU has) give the
    /// same candidates, bit for bit, and the same shadow answers: rays
    /// from outside and inside, some through vertices and edges.
    #[test]
    fn every_compiled_walk_gives_the_same_bits() {
        let parts = geosphere(3);
        let mesh = Mesh::new(parts.clone()).unwrap();
        let walks = dispatch::all();
        let mut rng = PixelRng::for_pixel(11, 2);
        let mut hits = 0;
        for i in 0..20_000u32 {
            let origin = if i % 2 == 0 {
                3.0 * random_unit(&mut rng)
            } else {
                0.5 * random_unit(&mut rng)
            };
            let tri = parts.triangles[(rng.next_u64() % parts.triangles.len() as u64) as usize];
            let target = match i % 3 {
                0 => v3(parts.positions[tri[0] as usize]),
                1 => (v3(parts.positions[tri[0] as usize]) + v3(parts.positions[tri[1] as usize])) * 0.5,
                _ => 0.9 * random_unit(&mut rng),
            };
            let mut ray = Ray::new(origin, (target - origin).normalize());
            if i % 5 == 0 {
                ray.t_max = 1.5 + rng.next_f64();
            }
            let (name, closest, occluded) = walks[0];
            let reference = closest(&mesh, &ray);
            let blocked = occluded(&mesh, &ray);
            hits += usize::from(reference.is_some());
            for &(other, closest, occluded) in &walks[1..] {
                let got = closest(&mesh, &ray);
                let key = |c: &Option<Candidate>| {
                    c.map(|c| (c.t.to_bits(), c.primitive, c.slot, c.barycentrics.map(f64::to_bits)))
                };
                assert_eq!(key(&got), key(&reference), "{other} against {name}: {ray:?}");
                assert_eq!(occluded(&mesh, &ray), blocked, "{other} against {name}: {ray:?}");
            }
        }
        assert!(hits > 10_000, "{hits} hits");
    }

    #[test]
    fn closedness_is_checked_when_asked() {
        let sphere = geosphere(2);
        let mut open = sphere.clone();
        open.triangles.to_mut().pop();
        assert!(Mesh::new(MeshParts {
            check_closed: true,
            ..sphere
        })
        .unwrap()
        .closed());
        assert!(!Mesh::new(MeshParts {
            check_closed: true,
            ..open.clone()
        })
        .unwrap()
        .closed());
        assert!(Mesh::new(open).unwrap().closed(), "unchecked meshes count as closed");
    }

    #[test]
    fn degenerate_triangles_are_never_hit() {
        let mesh = Mesh::new(MeshParts {
            positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            // Collinear, a repeated vertex, and one real triangle far away.
            triangles: vec![[0, 1, 2], [0, 0, 3], [1, 1, 1]].into(),
            ..Default::default()
        })
        .unwrap();
        let mut rng = PixelRng::for_pixel(5, 5);
        for _ in 0..10_000 {
            let target = Vec3::new(2.0 * rng.next_f64(), rng.next_f64() * 1e-9, 0.0);
            let origin = target + random_unit(&mut rng);
            let ray = Ray::new(origin, (target - origin).normalize());
            assert!(!mesh.occluded(&ray) && mesh.intersect_candidate(&ray).is_none());
        }
    }

    #[test]
    fn smooth_normals_colours_and_uvs_are_interpolated() {
        let mesh = Mesh::new(MeshParts {
            positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            normals: vec![[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 0.0, 0.0]],
            colors: vec![[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            uvs: vec![[0.0, 0.0], [1.0, 0.0], [0.0, 2.0]],
            triangles: vec![[0, 1, 2]].into(),
            materials: Vec::new(),
            check_closed: false,
        })
        .unwrap();
        let ray = Ray::new(Vec3::new(0.25, 0.5, 1.0), -Vec3::Z);
        let h = mesh.intersect(&ray).unwrap();
        let b = [0.25, 0.25, 0.5];
        assert!((h.barycentrics - Vec2::new(0.25, 0.5)).length() < 1e-12);
        assert!((h.shading_normal - Vec3::new(0.25, 0.0, 0.5).normalize()).length() < 1e-12);
        assert!((h.vertex_color.unwrap() - Vec3::from(b)).length() < 1e-12);
        assert!((h.uv - Vec2::new(0.25, 1.0)).length() < 1e-12);
        assert_eq!(h.geometric_normal, Vec3::Z);
    }

    #[test]
    fn bad_meshes_are_refused() {
        assert_eq!(Mesh::new(MeshParts::default()).unwrap_err(), MeshError::Empty);
        let bad = MeshParts {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, f32::NAN, 0.0]],
            triangles: vec![[0, 1, 3]].into(),
            ..Default::default()
        };
        assert!(matches!(
            Mesh::new(bad.clone()),
            Err(MeshError::IndexOutOfRange { index: 3, .. })
        ));
        let nan = MeshParts {
            triangles: vec![[0, 1, 2]].into(),
            ..bad
        };
        assert!(matches!(Mesh::new(nan), Err(MeshError::NotFinite { index: 2, .. })));
    }
}
