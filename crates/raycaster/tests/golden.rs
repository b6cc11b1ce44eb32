//! Golden-image tests: whole renders compared with reference PNGs in
//! `tests/data/golden/` within a tolerance that allows for floating-point
//! differences between machines, not for visible changes.
//!
//! Regenerate the references after an intended change with
//! `RAYCASTER_BLESS=1 cargo test -p raycaster --test golden`, and look at them.

use raycaster::formats;
use raycaster::output::png::to_srgb8;
use raycaster::render::{render, RenderOptions};
use std::path::{Path, PathBuf};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(rel)
}

/// Renders `loaded` at `width`×`height` and compares it with the golden PNG `name`.
fn check(mut loaded: formats::LoadedScene, name: &str, width: u32, height: u32) {
    loaded.description.image.width = width;
    loaded.description.image.height = height;
    let scene = loaded.build().expect("scene builds");
    let out = render(&scene, RenderOptions { threads: 0, aov: false }, &|_, _| {}).expect("render");
    let got = to_srgb8(&out.film);
    let path = data(&format!("golden/{name}.png"));
    if std::env::var_os("RAYCASTER_BLESS").is_some() {
        image::save_buffer(&path, &got, width, height, image::ExtendedColorType::Rgb8).expect("write golden");
        return;
    }
    let want = image::open(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (run with RAYCASTER_BLESS=1 to create it)", path.display()))
        .to_rgb8();
    assert_eq!((want.width(), want.height()), (width, height), "{name}: size");
    let want = want.into_raw();
    let diffs: Vec<u8> = got.iter().zip(&want).map(|(a, b)| a.abs_diff(*b)).collect();
    let mean = diffs.iter().map(|&d| d as f64).sum::<f64>() / diffs.len() as f64;
    let big = diffs.iter().filter(|&&d| d > 16).count();
    // Edges may flip between neighbouring colours on another FPU; a changed
    // shading model or geometry moves the mean and many pixels.
    assert!(
        mean < 0.5 && (big as f64) < 0.002 * diffs.len() as f64,
        "{name}: mean difference {mean:.3}/255, {big} channel values off by more than 16"
    );
}

#[test]
fn showcase() {
    check(formats::showcase(), "showcase", 200, 125);
}

#[test]
fn spd_balls() {
    check(formats::read(&data("spd/balls-1.nff")).unwrap(), "balls-1", 96, 96);
}

#[test]
fn spd_gears_concave_polygons_and_refraction() {
    check(formats::read(&data("spd/gears-1.nff")).unwrap(), "gears-1", 96, 96);
}

#[test]
fn spd_teapot_smooth_patches() {
    check(formats::read(&data("spd/teapot-1.nff")).unwrap(), "teapot-1", 96, 96);
}

#[test]
fn spd_tree_cones() {
    check(formats::read(&data("spd/tree-1.nff")).unwrap(), "tree-1", 96, 96);
}

#[test]
fn spd_rings_cylinders() {
    check(formats::read(&data("spd/rings-1.nff")).unwrap(), "rings-1", 96, 96);
}

/// Every surface type at once (examples/scenes/gallery.toml, the README's
/// picture): quadric, torus, superquadrics, the teapot's Bézier patches, an
/// implicit surface and instances, beside the closed-form shapes.
#[test]
fn gallery_every_surface_type() {
    check(formats::read(&data("gallery.toml")).unwrap(), "gallery", 160, 90);
}

/// tests/data/gallery.toml is examples/scenes/gallery.toml with the patch
/// file's path pointing into tests/data: keep the two the same.
#[test]
fn gallery_copy_matches_the_example() {
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/scenes/gallery.toml");
    let Ok(example) = std::fs::read_to_string(&example) else {
        return; // not in a full checkout (a packaged crate)
    };
    let copy = std::fs::read_to_string(data("gallery.toml")).unwrap();
    assert_eq!(
        copy,
        example.replace("file = \"teapot.bpt\"", "file = \"meshes/teapot.bpt\""),
        "tests/data/gallery.toml differs from examples/scenes/gallery.toml"
    );
}

/// A wrong image must fail: guards against a comparison that cannot fail.
#[test]
fn a_different_image_fails_the_comparison() {
    let result = std::panic::catch_unwind(|| {
        let mut loaded = formats::showcase();
        loaded.description.render.ambient = [0.5, 0.0, 0.0];
        check(loaded, "showcase", 200, 125);
    });
    if std::env::var_os("RAYCASTER_BLESS").is_none() {
        assert!(
            result.is_err(),
            "a visibly different render passed the golden comparison"
        );
    }
}
