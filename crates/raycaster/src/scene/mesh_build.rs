//! Turning a mesh read from a file into a render-ready [`Mesh`]: the
//! object's transform baked into the vertices (normals through the inverse
//! transpose), the file's MTL materials added to the scene's, and the
//! triangles' materials resolved to scene indices.

use crate::formats::mesh_data::{MeshData, MeshMaterial};
use crate::math::{Color, Transform, Vec3};
use crate::shading::{Material, Texture};
use crate::shapes::{Mesh, MeshParts, Surface};
use std::borrow::Cow;
use std::sync::Arc;

/// The mesh surface of `data` placed by `transform`. With `material`
/// given, every triangle gets it; else the file's own materials are
/// appended to `materials` and used (the default material when it has none).
pub fn mesh_surface(
    data: &MeshData,
    smooth: bool,
    transform: Option<&Transform>,
    material: Option<u32>,
    materials: &mut Vec<Material>,
) -> Result<(Surface, u32), String> {
    let (positions, normals) = match transform {
        None => (data.positions.clone(), data.normals.clone()),
        Some(t) => {
            let to_f32 = |v: Vec3| [v.x as f32, v.y as f32, v.z as f32];
            let f64_of = |p: &[f32; 3]| Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            (
                data.positions
                    .iter()
                    .map(|p| to_f32(t.point_to_world(f64_of(p))))
                    .collect(),
                data.normals
                    .iter()
                    .map(|n| to_f32(t.normal_to_world(f64_of(n))))
                    .collect(),
            )
        }
    };
    // The object's one material, or the file's.
    let (object_material, triangle_materials) = match material {
        Some(m) => (m, Vec::new()),
        None if data.materials.is_empty() => (0, Vec::new()),
        None => {
            let first = materials.len() as u32;
            materials.extend(data.materials.iter().map(phong_of_mtl));
            let per_triangle = data.triangle_materials.iter().map(|&k| first + k).collect();
            (first, per_triangle)
        }
    };
    // A mirroring transform turns the winding inside out: swap two corners
    // so that the geometric normal still points outwards.
    let mirrored = transform.is_some_and(|t| t.world_from_object.matrix3.determinant() < 0.0);
    let triangles: Cow<[[u32; 3]]> = if mirrored {
        data.triangles.iter().map(|&[a, b, c]| [a, c, b]).collect()
    } else {
        Cow::Borrowed(&data.triangles)
    };
    // Smooth shading of a file without normals: area-weighted vertex
    // normals, as most renderers make them.
    let normals = match (smooth, normals.is_empty()) {
        (false, _) => Vec::new(),
        (true, false) => normals,
        (true, true) => vertex_normals(&positions, &triangles),
    };
    let mesh = Mesh::new(MeshParts {
        positions,
        normals,
        uvs: data.uvs.clone(),
        colors: data.colors.clone(),
        triangles,
        check_closed: transmits(object_material, &triangle_materials, materials),
        materials: triangle_materials,
    })
    .map_err(|e| e.to_string())?;
    Ok((Surface::Mesh(Arc::new(mesh)), object_material))
}

/// Whether any of the mesh's materials lets light through (then whether the
/// mesh is closed matters: only a closed one is a medium).
fn transmits(object_material: u32, per_triangle: &[u32], materials: &[Material]) -> bool {
    let clear = |k: u32| materials.get(k as usize).is_some_and(|m| m.transmit > 0.0);
    // Per-triangle materials are the file's, appended from `object_material` on.
    let last = per_triangle.iter().copied().max().unwrap_or(object_material);
    (object_material..=last).any(clear)
}

/// Per-vertex normals: the sum of the (area-weighted) normals of the
/// triangles around each vertex, and of any other vertex at the same place.
/// Triangles with out-of-range indices are skipped here; the mesh build
/// reports them.
pub fn vertex_normals(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let p = |i: u32| {
        positions
            .get(i as usize)
            .map(|p| Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
    };
    let mut sums = vec![Vec3::ZERO; positions.len()];
    for t in triangles {
        let (Some(a), Some(b), Some(c)) = (p(t[0]), p(t[1]), p(t[2])) else {
            continue;
        };
        let n = (b - a).cross(c - a);
        if n.is_finite() {
            for &i in t {
                sums[i as usize] += n;
            }
        }
    }
    // Vertices at the same place (patch seams written twice) share one
    // normal, so seams do not show: sort the vertices by position and add
    // up each run of equal ones.
    let mut by_place: Vec<u32> = (0..positions.len() as u32).collect();
    // (+ 0.0 makes −0.0 and 0.0 one key.)
    let key = |i: u32| positions[i as usize].map(|x| (x + 0.0).to_bits());
    by_place.sort_unstable_by_key(|&i| key(i));
    for run in by_place.chunk_by(|&a, &b| key(a) == key(b)) {
        if run.len() > 1 {
            let total: Vec3 = run.iter().map(|&i| sums[i as usize]).sum();
            for &i in run {
                sums[i as usize] = total;
            }
        }
    }
    sums.into_iter()
        .map(|n| {
            let n = n.normalize_or_zero();
            [n.x as f32, n.y as f32, n.z as f32]
        })
        .collect()
}

/// An MTL material in our Phong terms: `Kd` is the colour (kd = 1), `Ks`
/// the highlight (ks = its largest component, the colour scaled to it),
/// `Ns` the exponent, `Ka` the ambient coefficient (its mean; the default
/// 0.1 when `Ka` is black or absent, as most exporters write it), and
/// `d` < 1 makes the surface transmit 1 − d with index 1. A loaded
/// `map_Kd` image becomes the texture, its colour multiplied by `Kd` (the
/// MTL convention; most files write `Kd 1 1 1` beside a map).
pub fn phong_of_mtl(m: &MeshMaterial) -> Material {
    let c = |a: [f32; 3]| Color::new(a[0] as f64, a[1] as f64, a[2] as f64);
    let ks = c(m.specular).max_element();
    let ka = c(m.ambient).element_sum() / 3.0;
    Material {
        color: c(m.diffuse),
        ambient: if ka > 0.0 { ka } else { Material::default().ambient },
        diffuse: 1.0,
        specular: ks,
        shininess: (m.shininess as f64).max(1.0),
        specular_color: if ks > 0.0 { c(m.specular) / ks } else { Color::ONE },
        transmit: (1.0 - m.dissolve as f64).clamp(0.0, 1.0),
        texture: match &m.diffuse_texture {
            Some(image) => Texture::Image {
                image: image.clone(),
                tint: c(m.diffuse),
            },
            None => Texture::Solid,
        },
        ..Material::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two triangles folded along the x axis, the shared edge written twice
    /// (as patch seams are): the seam vertices get one normal, the average
    /// of both faces', and the other vertices their own face's.
    #[test]
    fn vertex_normals_weld_vertices_at_the_same_place() {
        let positions = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            // The seam again, then the second face's own vertex (it lies in y = 0).
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
        ];
        let triangles = vec![[0, 1, 2], [3, 5, 4]];
        let n = vertex_normals(&positions, &triangles);
        let h = std::f32::consts::FRAC_1_SQRT_2;
        for i in [0, 1, 3, 4] {
            assert!(
                (n[i][1] - h).abs() < 1e-6 && (n[i][2] - h).abs() < 1e-6,
                "{i}: {:?}",
                n[i]
            );
        }
        assert_eq!(n[2], [0.0, 0.0, 1.0]);
        assert_eq!(n[5], [0.0, 1.0, 0.0]);
        // A seam written once as 0 and once as −0 (symmetry planes) welds too.
        let mut signed = positions.clone();
        signed[3] = [-0.0, 0.0, -0.0];
        assert_eq!(vertex_normals(&signed, &triangles), n);
    }
}
