//! Mesh files by extension: `.obj` ([`super::obj`]) or `.ply`
//! ([`super::ply`]), in any case.

use std::path::Path;

use super::mesh_data::MeshData;
use super::{obj, ply};
use crate::shading::TextureCache;
use crate::SceneError;

/// Reads the mesh file at `path`, choosing the reader by its extension
/// (`.obj` or `.ply`, case-insensitive).
///
/// # Errors
///
/// A [`SceneError`] for any other extension, or whatever the reader
/// refuses.
pub fn read_mesh(path: &Path) -> Result<MeshData, SceneError> {
    read_mesh_with_textures(path, &mut TextureCache::new())
}

/// As [`read_mesh`], the OBJ's `map_Kd` images read through `textures`
/// (so that files several meshes share are decoded once).
///
/// # Errors
///
/// As [`read_mesh`].
pub fn read_mesh_with_textures(path: &Path, textures: &mut TextureCache) -> Result<MeshData, SceneError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("obj") => obj::read_obj_with_textures(path, textures),
        Some("ply") => ply::read_ply(path),
        other => Err(SceneError::new(
            path,
            format!(
                "unknown mesh format {}: expected a Wavefront .obj or a .ply file",
                other.map_or("(no extension)".to_string(), |e| format!("`.{e}`"))
            ),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dispatches_on_the_extension_in_any_case() {
        let dir = tempfile::tempdir().unwrap();
        let obj = dir.path().join("T.OBJ");
        std::fs::write(&obj, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        assert_eq!(read_mesh(&obj).unwrap().triangles, vec![[0, 1, 2]]);
        let ply = dir.path().join("t.Ply");
        std::fs::write(
            &ply,
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
             element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
        )
        .unwrap();
        assert_eq!(read_mesh(&ply).unwrap().triangles, vec![[0, 1, 2]]);
    }

    #[test]
    fn other_extensions_are_refused() {
        let e = read_mesh(Path::new("model.stl")).unwrap_err();
        assert_eq!(
            e.message,
            "unknown mesh format `.stl`: expected a Wavefront .obj or a .ply file"
        );
        let e = read_mesh(Path::new("model")).unwrap_err();
        assert!(e.message.contains("(no extension)"), "{e}");
    }
}
