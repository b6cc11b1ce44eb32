//! A triangle mesh as read from a file (OBJ, PLY): plain arrays, the
//! triangles numbered as embree-bench numbers them (faces in file order, an
//! n-gon fanned into (v0 v1 v2), (v0 v2 v3), …). Nothing here is per
//! triangle but the three indices and, with several materials, one index.

use crate::shading::ImageTexture;
use std::path::PathBuf;
use std::sync::Arc;

/// A mesh's geometry and attributes, single-indexed: attribute lists are
/// either empty or hold one entry per position.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshData {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Per-vertex shading normals (any length), or empty.
    pub normals: Vec<[f32; 3]>,
    /// Per-vertex texture coordinates, or empty.
    pub uvs: Vec<[f32; 2]>,
    /// Per-vertex linear RGB colours in [0, 1], or empty.
    pub colors: Vec<[f32; 3]>,
    /// Triangles as indices into `positions`, in embree-bench's numbering.
    pub triangles: Vec<[u32; 3]>,
    /// Materials the file defines (OBJ's MTL), in the order first used.
    pub materials: Vec<MeshMaterial>,
    /// Per triangle: an index into `materials`; empty when the file uses at
    /// most one material (then every triangle has material 0, if any).
    pub triangle_materials: Vec<u32>,
}

/// A material from an MTL file, in the terms of our Phong model.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshMaterial {
    /// `newmtl` name.
    pub name: String,
    /// `Kd`.
    pub diffuse: [f32; 3],
    /// `Ks`.
    pub specular: [f32; 3],
    /// `Ka`.
    pub ambient: [f32; 3],
    /// `Ns`.
    pub shininess: f32,
    /// `d` (1 = opaque); `Tr` is read as 1 − d.
    pub dissolve: f32,
    /// `map_Kd`, resolved against the MTL file's folder.
    pub diffuse_map: Option<PathBuf>,
    /// The `map_Kd` image, when the reader could load it (a used
    /// material's only: an OBJ reader does not decode what no face uses).
    pub diffuse_texture: Option<Arc<ImageTexture>>,
}

impl Default for MeshMaterial {
    fn default() -> Self {
        Self {
            name: String::new(),
            diffuse: [0.8; 3],
            specular: [0.0; 3],
            ambient: [0.0; 3],
            shininess: 32.0,
            dissolve: 1.0,
            diffuse_map: None,
            diffuse_texture: None,
        }
    }
}
