//! An OBJ or PLY file given directly to the renderer: the mesh with the
//! spec's default view — embree-bench's camera (so that both cast the very
//! same rays), a 1024 × 1024 image, one point light at the eye.

use super::mesh_data::MeshData;
use crate::scene::description::{
    CameraDesc, ImageDesc, LightDesc, ObjectDesc, RenderDesc, SceneDescription, ShapeDesc,
};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// The box `(lo, hi)` of the vertices that triangles use, in `f32` as
/// embree-bench computes it.
pub fn used_bounds(mesh: &MeshData) -> ([f32; 3], [f32; 3]) {
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for t in &mesh.triangles {
        for &i in t {
            let p = mesh.positions[i as usize];
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    (lo, hi)
}

/// embree-bench's default camera for the box `(lo, hi)` and a `width` ×
/// `height` image, computed as it does, in `f32`: looking down −Z at the
/// box centre from where the box's front face just fills the view in its
/// tighter dimension; vertical field of view 45°.
pub fn fitted_camera(lo: [f32; 3], hi: [f32; 3], width: u32, height: u32) -> CameraDesc {
    let fov: f32 = 45.0;
    let c = [0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k]));
    let fy = (fov.to_radians() * 0.5).tan();
    let fx = fy * width as f32 / height as f32;
    let size = [0, 1, 2].map(|k| hi[k] - lo[k]);
    let diagonal = (size[0] * size[0] + size[1] * size[1] + size[2] * size[2]).sqrt();
    let mut d = ((hi[1] - lo[1]) / 2.0 / fy).max((hi[0] - lo[0]) / 2.0 / fx);
    if d <= 1e-3 * diagonal {
        d = if diagonal > 0.0 { diagonal } else { 1.0 };
    }
    let eye = [c[0], c[1], hi[2] + d];
    CameraDesc {
        eye: eye.map(f64::from),
        look_at: c.map(f64::from),
        up: [0.0, 1.0, 0.0],
        fov: fov as f64,
    }
}

/// The scene of a bare mesh file (already read into `mesh`).
pub fn bare_mesh_scene(mesh: MeshData, file: &Path) -> SceneDescription {
    let image = ImageDesc {
        width: 1024,
        height: 1024,
        ..ImageDesc::default()
    };
    let (lo, hi) = used_bounds(&mesh);
    let camera = fitted_camera(lo, hi, image.width, image.height);
    let light = LightDesc::Point {
        position: camera.eye,
        color: [1.0; 3],
        intensity: 1.0,
    };
    let object = ObjectDesc {
        shape: ShapeDesc::Mesh {
            file: file
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            smooth: true,
            data: Some(Arc::new(mesh)),
        },
        material: None,
        transform: Vec::new(),
    };
    SceneDescription {
        version: 1,
        camera,
        image,
        render: RenderDesc::default(),
        materials: BTreeMap::new(),
        lights: vec![light],
        objects: vec![object],
        defines: BTreeMap::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// embree-bench's rule: the front face of the box just fills the view
    /// in its tighter dimension; a box of no size is seen from 1 away.
    #[test]
    fn camera_fits_the_front_face_as_embree_bench_does() {
        let fy = (22.5f64).to_radians().tan();
        let c = fitted_camera([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0], 512, 512);
        assert_eq!(c.look_at, [0.0; 3]);
        assert!((c.eye[2] - (1.0 + 1.0 / fy)).abs() < 1e-6, "{:?}", c.eye);
        // Wide image: the height limits. Wide box: its width does.
        let c = fitted_camera([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0], 1024, 512);
        assert!((c.eye[2] - (1.0 + 1.0 / fy)).abs() < 1e-6);
        let c = fitted_camera([-4.0, -1.0, 0.0], [4.0, 1.0, 2.0], 512, 512);
        assert!((c.eye[2] - (2.0 + 4.0 / fy)).abs() < 1e-5);
        let c = fitted_camera([3.0, 2.0, 1.0], [3.0, 2.0, 1.0], 512, 512);
        assert_eq!(c.eye, [3.0, 2.0, 2.0]);
        assert_eq!(c.fov, 45.0);
    }
}
