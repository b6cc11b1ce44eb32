//! AOV output: the EXR written by `write_aov_exr` holds, for each pixel's
//! centre ray, the exact distance, normal, object and primitive ids and
//! (u, v) the issue's contract asks for.

use raycaster::formats;
use raycaster::output::exr::write_aov_exr;
use raycaster::render::{render, RenderOptions};
use std::collections::HashMap;
use std::path::Path;

/// Renders TOML `text` (written as `dir/name`) and reads the AOV EXR back:
/// channel name → values, row-major.
fn aovs(dir: &Path, name: &str, text: &str) -> (u32, HashMap<String, Vec<f32>>) {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    let scene = formats::read(&path).unwrap().build().unwrap();
    let out = render(&scene, RenderOptions { threads: 2, aov: true }, &|_, _| {}).unwrap();
    let exr_path = dir.join(format!("{name}.exr"));
    write_aov_exr(out.aov.as_ref().unwrap(), &exr_path).unwrap();
    let image = exr::prelude::read_all_flat_layers_from_file(&exr_path).unwrap();
    let layer = &image.layer_data[0];
    let mut channels = HashMap::new();
    for c in &layer.channel_data.list {
        channels.insert(c.name.to_string(), c.sample_data.values_as_f32().collect::<Vec<f32>>());
    }
    (scene.settings.width, channels)
}

fn tempdir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("raycaster-aov-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn sphere_distance_normal_ids_and_misses() {
    let dir = tempdir("sphere");
    let (w, c) = aovs(
        &dir,
        "s.toml",
        r#"
[camera]
eye = [0.0, 0.0, 5.0]
look_at = [0.0, 0.0, 0.0]
fov = 40.0
[image]
width = 9
height = 9
[[objects]]
type = "plane"
point = [0.0, 0.0, -100.0]
normal = [1.0, 0.0, 0.0]
[[objects]]
type = "sphere"
center = [0.0, 0.0, 0.0]
radius = 1.0
"#,
    );
    let names: Vec<&str> = {
        let mut n: Vec<&str> = c.keys().map(String::as_str).collect();
        n.sort();
        n
    };
    assert_eq!(names, ["N.X", "N.Y", "N.Z", "Z", "id", "prim", "u", "v"]);
    let centre = (4 * w + 4) as usize;
    assert_eq!(c["Z"][centre], 4.0);
    assert_eq!((c["N.X"][centre], c["N.Y"][centre], c["N.Z"][centre]), (0.0, 0.0, 1.0));
    assert_eq!(c["id"][centre], 1.0, "the sphere is the second object");
    assert_eq!(c["prim"][centre], 0.0);
    // A corner ray misses everything (the plane is parallel to the view).
    assert_eq!(c["Z"][0], f32::INFINITY);
    assert_eq!((c["id"][0], c["prim"][0]), (-1.0, -1.0));
    assert_eq!(
        (c["N.X"][0], c["N.Y"][0], c["N.Z"][0], c["u"][0], c["v"][0]),
        (0.0, 0.0, 0.0, 0.0, 0.0)
    );
    // Sphere (u, v): the centre ray hits the point facing +Z, u = 0.5 + atan2(0, 1)/2π = 0.5, v = 0.5.
    assert!((c["u"][centre] - 0.5).abs() < 1e-6 && (c["v"][centre] - 0.5).abs() < 1e-6);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn triangles_report_barycentrics_and_nff_ids_follow_file_order() {
    let dir = tempdir("nff");
    let nff = "v\nfrom 0 0 5\nat 0 0 0\nup 0 1 0\nangle 40\nhither 1\nresolution 9 9\n\
               s 100 100 100 1\np 3\n-2 -2 0\n2 -2 0\n0 2 0\n";
    let path = dir.join("t.nff");
    std::fs::write(&path, nff).unwrap();
    let scene = formats::read(&path).unwrap().build().unwrap();
    let out = render(&scene, RenderOptions { threads: 1, aov: true }, &|_, _| {}).unwrap();
    let a = out.aov.unwrap();
    let centre = a.samples[4 * 9 + 4];
    assert_eq!(centre.object, 1, "the triangle is the second primitive of the file");
    assert_eq!(centre.primitive, 0);
    assert_eq!(centre.depth, 5.0);
    // The centre ray hits (0, 0, 0): b1 = b2 = 0.25 (then b0 = 0.5 ... check against the plane geometry).
    let (u, v) = (centre.uv[0] as f64, centre.uv[1] as f64);
    let p =
        (1.0 - u - v) * glam::DVec2::new(-2.0, -2.0) + u * glam::DVec2::new(2.0, -2.0) + v * glam::DVec2::new(0.0, 2.0);
    assert!(
        p.length() < 1e-6,
        "barycentrics ({u}, {v}) do not reproduce the hit point: {p}"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn an_included_scene_is_one_object_whose_primitives_are_its_members() {
    let dir = tempdir("include");
    std::fs::write(
        dir.join("two.nff"),
        "v\nfrom 0 0 9\nat 0 0 0\nup 0 1 0\nangle 40\nhither 1\nresolution 9 9\ns -1.5 0 0 1\ns 1.5 0 0 1\n",
    )
    .unwrap();
    let (w, c) = aovs(
        &dir,
        "inc.toml",
        r#"
[camera]
eye = [0.0, 0.0, 10.0]
look_at = [0.0, 0.0, 0.0]
fov = 30.0
[image]
width = 31
height = 11
[[objects]]
type = "sphere"
center = [0.0, 100.0, 0.0]
radius = 1.0
[[objects]]
type = "scene"
file = "two.nff"
"#,
    );
    let row = 5 * w as usize;
    let left = row + 12;
    let right = row + 18;
    assert_eq!((c["id"][left], c["prim"][left]), (1.0, 0.0));
    assert_eq!((c["id"][right], c["prim"][right]), (1.0, 1.0));
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn exr_files_are_the_same_bytes_on_every_run() {
    let dir = tempdir("bytes");
    let mut loaded = formats::showcase();
    loaded.description.image.width = 96;
    loaded.description.image.height = 60;
    let scene = loaded.build().unwrap();
    let mut files = Vec::new();
    for run in 0..2 {
        let out = render(&scene, RenderOptions { threads: 2, aov: true }, &|_, _| {}).unwrap();
        let (image, aov) = (dir.join(format!("i{run}.exr")), dir.join(format!("a{run}.exr")));
        raycaster::output::exr::write_exr(&out.film, &image).unwrap();
        write_aov_exr(out.aov.as_ref().unwrap(), &aov).unwrap();
        files.push((std::fs::read(image).unwrap(), std::fs::read(aov).unwrap()));
    }
    assert!(files[0].0 == files[1].0, "image EXR bytes differ between runs");
    assert!(files[0].1 == files[1].1, "AOV EXR bytes differ between runs");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_scene_objects_material_applies_to_included_objects_without_one() {
    let dir = tempdir("material");
    std::fs::write(
        dir.join("inner.toml"),
        "[camera]\neye = [0, 0, 5]\nlook_at = [0, 0, 0]\n[[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\n",
    )
    .unwrap();
    let outer = dir.join("outer.toml");
    std::fs::write(
        &outer,
        "[camera]\neye = [0, 0, 5]\nlook_at = [0, 0, 0]\n[materials.red]\ncolor = [1, 0, 0]\n\
         [[objects]]\ntype = \"scene\"\nfile = \"inner.toml\"\nmaterial = \"red\"\n",
    )
    .unwrap();
    let scene = formats::read(&outer).unwrap().build().unwrap();
    let material = scene
        .intersect(&raycaster::geometry::Ray::new(
            glam::DVec3::new(0.0, 0.0, 5.0),
            -glam::DVec3::Z,
        ))
        .unwrap()
        .material;
    assert_eq!(
        scene.materials[material as usize].color,
        glam::DVec3::new(1.0, 0.0, 0.0)
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn an_error_inside_an_included_file_names_that_file_and_line() {
    let dir = tempdir("inner-error");
    std::fs::write(
        dir.join("inner.toml"),
        "[camera]\neye = [0, 0, 5]\nlook_at = [0, 0, 0]\n[[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"gold\"\n",
    )
    .unwrap();
    let outer = dir.join("outer.toml");
    std::fs::write(
        &outer,
        "[camera]\neye = [0, 0, 5]\nlook_at = [0, 0, 0]\n[[objects]]\ntype = \"scene\"\nfile = \"inner.toml\"\n",
    )
    .unwrap();
    let e = formats::read(&outer).unwrap_err();
    assert!(e.file.ends_with("inner.toml"), "{e}");
    assert_eq!(e.line, Some(8), "{e}");
    assert!(e.message.contains("unknown material `gold`"), "{e}");
    std::fs::remove_dir_all(dir).unwrap();
}
