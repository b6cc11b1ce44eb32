//! Meshes from the command line: a bare OBJ or PLY renders with the default
//! view, `type = "mesh"` places one in a scene, and bad mesh files are
//! refused with the file and line, exit status 2 and no image.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../raycaster/tests/data/meshes")
        .join(name)
}

fn raycaster(dir: &Path) -> Command {
    let mut cmd = Command::cargo_bin("raycaster").expect("the raycaster binary is built");
    cmd.current_dir(dir);
    cmd
}

#[test]
fn bare_obj_and_ply_render_with_the_default_view() {
    let dir = tempfile::tempdir().unwrap();
    for (mesh, out) in [("cube.obj", "cube.png"), ("tetra_le.ply", "tetra.png")] {
        let r = raycaster(dir.path())
            .args([
                "render",
                data(mesh).to_str().unwrap(),
                "-o",
                out,
                "--width",
                "64",
                "--height",
                "48",
            ])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert!(r.status.success(), "{mesh}: {stderr}");
        assert!(stderr.contains("64×48"), "{stderr}");
        let img = image::open(dir.path().join(out)).unwrap().to_rgb8();
        // The view is fitted to the mesh: it covers much of the image, but
        // not all of it (its box's front face fills the height).
        let covered = img.pixels().filter(|p| p.0 != [0, 0, 0]).count();
        let share = covered as f64 / (64.0 * 48.0);
        assert!(
            share > 0.1 && share < 0.95,
            "{mesh}: the mesh covers {share} of the image"
        );
    }
}

#[test]
fn scene_mesh_with_transform_and_material() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(data("cube.obj"), dir.path().join("cube.obj")).unwrap();
    std::fs::copy(data("cube.mtl"), dir.path().join("cube.mtl")).unwrap();
    let scene = "[camera]\neye = [0.0, 0.0, 5.0]\nlook_at = [0.0, 0.0, 0.0]\n\
                 [image]\nwidth = 32\nheight = 32\n\
                 [materials.white]\ncolor = [1.0, 1.0, 1.0]\nambient = 1.0\ndiffuse = 0.0\n\
                 [[objects]]\ntype = \"mesh\"\nfile = \"cube.obj\"\nmaterial = \"white\"\n\
                 transform = [{ translate = [-0.5, -0.5, -0.5] }, { scale = 2.0 }]\n";
    std::fs::write(dir.path().join("s.toml"), scene).unwrap();
    let r = raycaster(dir.path())
        .args(["render", "s.toml", "-o", "s.png"])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let img = image::open(dir.path().join("s.png")).unwrap().to_rgb8();
    // Ambient 0.1 × white × ka 1 (sRGB 89) in the middle: the cube, moved
    // and scaled to −1..1, covers it; the corner sees the background.
    assert_eq!(img.get_pixel(16, 16).0, [89, 89, 89]);
    assert_eq!(img.get_pixel(0, 0).0, [0, 0, 0]);
    // Without the transform the unit cube (0..1) misses the centre ray's
    // neighbourhood on the left: pixel (10, 16) looks at x ≈ −0.6.
    let moved = scene.replace(
        "transform = [{ translate = [-0.5, -0.5, -0.5] }, { scale = 2.0 }]\n",
        "",
    );
    std::fs::write(dir.path().join("s.toml"), moved).unwrap();
    let r = raycaster(dir.path())
        .args(["render", "s.toml", "-o", "t.png"])
        .output()
        .unwrap();
    assert!(r.status.success());
    let img = image::open(dir.path().join("t.png")).unwrap().to_rgb8();
    assert_eq!(img.get_pixel(10, 16).0, [0, 0, 0]);
}

#[test]
fn map_kd_textures_apply_and_a_missing_one_is_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(data("cube.obj"), dir.path().join("cube.obj")).unwrap();
    // The sides (`red`) textured with a flat sRGB 188 image, Kd white.
    let mtl = |map: &str| format!("newmtl red\nKa 1 1 1\nKd 1 1 1\nmap_Kd {map}\nnewmtl glass\nKd 0 0 1\n");
    image::RgbImage::from_pixel(4, 4, image::Rgb([188, 60, 20]))
        .save(dir.path().join("flat.png"))
        .unwrap();
    // Seen face-on through its x = 0 side, lit by ambient light only.
    let scene = "[camera]\neye = [-2.0, 0.5, 0.5]\nlook_at = [0.0, 0.5, 0.5]\n\
                 [image]\nwidth = 16\nheight = 16\n[render]\nambient = [1.0, 1.0, 1.0]\n\
                 [[objects]]\ntype = \"mesh\"\nfile = \"cube.obj\"\n";
    std::fs::write(dir.path().join("s.toml"), scene).unwrap();
    let render = |mtl_text: String, out: &str| {
        std::fs::write(dir.path().join("cube.mtl"), mtl_text).unwrap();
        let r = raycaster(dir.path())
            .args(["render", "s.toml", "-o", out])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&r.stderr).into_owned();
        assert!(r.status.success(), "{stderr}");
        (image::open(dir.path().join(out)).unwrap().to_rgb8(), stderr)
    };
    let (img, stderr) = render(mtl("flat.png"), "a.png");
    assert!(!stderr.contains("warning"), "{stderr}");
    // Decoded to linear and encoded back for the PNG: the texel again.
    let p = img.get_pixel(8, 8).0;
    assert!(p.iter().zip([188u8, 60, 20]).all(|(&a, b)| a.abs_diff(b) <= 1), "{p:?}");
    let (img, stderr) = render(mtl("textures/missing.png"), "b.png");
    assert!(
        stderr.contains("warning: cube.mtl:4:8: ") && stderr.contains("textures/missing.png"),
        "{stderr}"
    );
    assert_eq!(img.get_pixel(8, 8).0, [255, 255, 255], "the plain Kd colour");
}

#[test]
fn bad_meshes_are_refused_with_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    for (name, text, needle) in [
        ("zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "zero.obj:4"),
        ("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "range.obj:4"),
        ("short.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n", "short.obj:3"),
        ("number.obj", "v 0 0 x\n", "number.obj:1"),
        ("empty.obj", "v 0 0 0\n", "empty.obj"),
        ("trunc.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\0\0\0\0", "vertex 0 of 3"),
    ] {
        std::fs::write(dir.path().join(name), text).unwrap();
        let r = raycaster(dir.path()).args(["render", name, "-o", "out.png"]).output().unwrap();
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{name}: {stderr}");
        assert!(stderr.starts_with("error: ") && stderr.contains(needle), "{name}: {stderr}");
        assert!(!stderr.contains("panicked"));
        assert!(!dir.path().join("out.png").exists());
    }
    // A scene naming a mesh that is not there.
    std::fs::write(
        dir.path().join("s.toml"),
        "[camera]\neye = [0.0, 0.0, 5.0]\nlook_at = [0.0, 0.0, 0.0]\n[[objects]]\ntype = \"mesh\"\nfile = \"missing.obj\"\n",
    )
    .unwrap();
    let r = raycaster(dir.path())
        .args(["render", "s.toml", "-o", "out.png"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("missing.obj"), "{stderr}");
}

/// A binary PLY point cloud of `n` spheres along x with radius and colour.
fn cloud_ply(n: usize, radius: Option<f32>) -> Vec<u8> {
    let mut b = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\n{}property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
        if radius.is_some() { "property float radius\n" } else { "" }
    )
    .into_bytes();
    for k in 0..n {
        for v in [k as f32 - (n as f32 - 1.0) / 2.0, 0.0, 0.0] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        if let Some(r) = radius {
            b.extend_from_slice(&r.to_le_bytes());
        }
        b.extend_from_slice(&[255, (k * 60) as u8, 0]);
    }
    b
}

#[test]
fn spheres_from_a_ply_point_cloud() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("cloud.ply"), cloud_ply(3, Some(0.4))).unwrap();
    std::fs::write(dir.path().join("bare.ply"), cloud_ply(3, None)).unwrap();
    let scene = |file: &str, radius: &str| {
        format!(
            "[camera]\neye = [0.0, 0.0, 6.0]\nlook_at = [0.0, 0.0, 0.0]\n[image]\nwidth = 48\nheight = 16\n\
             [materials.flat]\nambient = 1.0\ndiffuse = 0.0\n[render]\nambient = [1.0, 1.0, 1.0]\n\
             [[objects]]\ntype = \"spheres\"\nfile = \"{file}\"\nmaterial = \"flat\"\n{radius}"
        )
    };
    std::fs::write(dir.path().join("s.toml"), scene("cloud.ply", "")).unwrap();
    let r = raycaster(dir.path())
        .args(["render", "s.toml", "-o", "s.png"])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let img = image::open(dir.path().join("s.png")).unwrap().to_rgb8();
    // Each sphere shows its own vertex colour (ambient only, so exactly it).
    // 3.2 pixels a unit: the spheres at x = −1, 0, 1 are at columns 20, 23.5, 27.
    let (left, middle) = (img.get_pixel(20, 8).0, img.get_pixel(23, 8).0);
    assert_eq!(left[0], 255);
    assert_eq!(left[1], 0, "{left:?}");
    assert!(middle[1] > 100, "{middle:?}");
    assert_eq!(img.get_pixel(24, 1).0, [0, 0, 0]);

    // No radius in the file and none given: refused; given: used.
    std::fs::write(dir.path().join("b.toml"), scene("bare.ply", "")).unwrap();
    let r = raycaster(dir.path())
        .args(["render", "b.toml", "-o", "b.png"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("radius") && stderr.contains("b.toml"), "{stderr}");
    assert!(!dir.path().join("b.png").exists());
    std::fs::write(dir.path().join("b.toml"), scene("bare.ply", "radius = 0.3\n")).unwrap();
    let r = raycaster(dir.path())
        .args(["render", "b.toml", "-o", "b.png"])
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));

    // A negative radius in the file, a truncated file, a non-PLY file.
    let mut negative = cloud_ply(3, Some(0.4));
    let at = negative.len() - 4 - 3; // the last vertex's radius
    negative[at..at + 4].copy_from_slice(&(-1.0f32).to_le_bytes());
    std::fs::write(dir.path().join("cloud.ply"), &negative).unwrap();
    let mut truncated = cloud_ply(3, Some(0.4));
    truncated.truncate(truncated.len() - 5);
    std::fs::write(dir.path().join("short.ply"), &truncated).unwrap();
    std::fs::write(dir.path().join("points.obj"), "v 0 0 0\n").unwrap();
    for (file, needle) in [
        ("cloud.ply", "vertex 2"),
        ("short.ply", "vertex 2"),
        ("points.obj", ".ply"),
    ] {
        std::fs::write(dir.path().join("s.toml"), scene(file, "")).unwrap();
        let r = raycaster(dir.path())
            .args(["render", "s.toml", "-o", "x.png"])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{file}: {stderr}");
        assert!(
            stderr.contains(needle) && !stderr.contains("panicked"),
            "{file}: {stderr}"
        );
        assert!(!dir.path().join("x.png").exists());
    }
}
