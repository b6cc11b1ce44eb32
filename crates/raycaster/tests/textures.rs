//! Image textures end to end: a scene's `texture = { image = … }` and an
//! MTL's `map_Kd`, read from files written here, rendered with ambient
//! light only so that each pixel is the texture's colour at the hit's
//! (u, v). Expected colours come from an independent bilinear formula on
//! the sRGB-decoded texels, never from the renderer's own sampler.

use raycaster::math::Color;
use raycaster::render::{render, Film, RenderOptions};
use raycaster::scene::Scene;
use raycaster::shading::Texture;
use std::path::Path;

mod common;

use common::pixel;

/// The sRGB decoding curve, written out again.
fn decode(b: u8) -> f64 {
    let c = b as f64 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// An 8-bit sRGB image, row 0 at the top.
struct Srgb {
    width: usize,
    height: usize,
    rgb: Vec<[u8; 3]>,
}

impl Srgb {
    /// 2 × 2: red-ish, green-ish on top; blue-ish, grey 188 at the bottom.
    fn two_by_two() -> Self {
        Self {
            width: 2,
            height: 2,
            rgb: vec![[230, 40, 20], [30, 200, 60], [10, 50, 240], [188, 188, 188]],
        }
    }

    fn save(&self, path: &Path) {
        let raw = self.rgb.iter().flatten().copied().collect();
        image::RgbImage::from_raw(self.width as u32, self.height as u32, raw)
            .unwrap()
            .save(path)
            .unwrap();
    }

    fn texel(&self, column: usize, row: usize) -> Color {
        let p = self.rgb[row * self.width + column];
        Color::new(decode(p[0]), decode(p[1]), decode(p[2]))
    }

    /// Bilinear with repeat, v = 0 at the bottom, texel centres at
    /// (i + 0.5) / n.
    fn expected(&self, u: f64, v: f64) -> Color {
        let (w, h) = (self.width as f64, self.height as f64);
        let x = u.rem_euclid(1.0) * w - 0.5;
        let y = (1.0 - v.rem_euclid(1.0)) * h - 0.5;
        let (fx, fy) = (x - x.floor(), y - y.floor());
        let col = |i: f64| (i as i64).rem_euclid(self.width as i64) as usize;
        let row = |j: f64| (j as i64).rem_euclid(self.height as i64) as usize;
        let (c0, c1, r0, r1) = (
            col(x.floor()),
            col(x.floor() + 1.0),
            row(y.floor()),
            row(y.floor() + 1.0),
        );
        let top = self.texel(c0, r0) * (1.0 - fx) + self.texel(c1, r0) * fx;
        let bottom = self.texel(c0, r1) * (1.0 - fx) + self.texel(c1, r1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

fn render_film(scene: &Scene) -> Film {
    render(scene, RenderOptions { threads: 0, aov: false }, &|_, _| {})
        .expect("thread pool")
        .film
}

/// Reads the scene file `name` in `dir` and builds it.
fn build_file(dir: &Path, name: &str, text: &str) -> Scene {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    raycaster::formats::read(&path)
        .and_then(|s| s.build())
        .unwrap_or_else(|e| panic!("{e}\n--- scene ---\n{text}"))
}

#[track_caller]
fn assert_close(got: Color, want: Color, what: &str) {
    assert!(
        (got - want).abs().max_element() < 1e-6,
        "{what}: got {got}, want {want}"
    );
}

/// A square [−1, 1]² in z = 0 with uvs (0, 0) … (1, 1), seen from z = 1
/// with a 90° view, so that it exactly fills an n × n image: pixel (x, y)
/// sees (u, v) = ((x + 0.5)/n, 1 − (y + 0.5)/n).
fn textured_square(n: u32, shape: &str, texture_dir: &str) -> String {
    let geometry = match shape {
        "polygon" => "vertices = [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]]\n\
                      uvs = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]\n"
            .to_string(),
        // Two triangles of the same square.
        _ => "vertices = [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0]]\n\
              uvs = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]\nmaterial = \"tex\"\n\
              [[objects]]\ntype = \"triangle\"\n\
              vertices = [[-1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]]\n\
              uvs = [[0.0, 0.0], [1.0, 1.0], [0.0, 1.0]]\n"
            .to_string(),
    };
    format!(
        "[camera]\neye = [0.0, 0.0, 1.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 90.0\n\
         [image]\nwidth = {n}\nheight = {n}\nbackground = [1.0, 0.0, 1.0]\n\
         [render]\nambient = [1.0, 1.0, 1.0]\n\
         [materials.tex]\nambient = 1.0\ndiffuse = 0.0\ncolor = [0.0, 0.0, 0.0]\n\
         texture = {{ image = \"{texture_dir}checker.png\" }}\n\
         [[objects]]\ntype = \"{shape}\"\n{geometry}material = \"tex\"\n"
    )
}

#[test]
fn a_textured_square_shows_the_texture_upright_in_linear_colour() {
    let dir = tempfile::tempdir().unwrap();
    let tex = Srgb::two_by_two();
    std::fs::create_dir(dir.path().join("maps")).unwrap();
    tex.save(&dir.path().join("maps/checker.png"));
    for shape in ["polygon", "triangle"] {
        // 2 × 2 pixels: each sees a texel centre, so the image is the
        // texture, top row on top.
        let film = render_film(&build_file(dir.path(), "s.toml", &textured_square(2, shape, "maps/")));
        for (x, y) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            assert_close(pixel(&film, x, y), tex.texel(x as usize, y as usize), shape);
        }
        // The grey 188 is decoded to linear 0.5029.
        assert!((pixel(&film, 1, 1).x - 0.502886).abs() < 1e-5);
        // 8 × 8 pixels: between the centres, bilinear blends, wrapping at
        // the square's edges.
        let n = 8;
        let film = render_film(&build_file(dir.path(), "s.toml", &textured_square(n, shape, "maps/")));
        for y in 0..n {
            for x in 0..n {
                let (u, v) = ((x as f64 + 0.5) / n as f64, 1.0 - (y as f64 + 0.5) / n as f64);
                assert_close(
                    pixel(&film, x, y),
                    tex.expected(u, v),
                    &format!("{shape} pixel ({x}, {y})"),
                );
            }
        }
    }
}

#[test]
fn materials_that_share_an_image_share_one_decoded_copy() {
    let dir = tempfile::tempdir().unwrap();
    Srgb::two_by_two().save(&dir.path().join("checker.png"));
    let text = format!(
        "{}[materials.other]\ntexture = {{ image = \"./checker.png\" }}\n",
        textured_square(2, "polygon", "")
    );
    let scene = build_file(dir.path(), "s.toml", &text);
    let images: Vec<_> = scene
        .materials
        .iter()
        .filter_map(|m| match &m.texture {
            Texture::Image { image, .. } => Some(image.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(images.len(), 2);
    assert!(std::sync::Arc::ptr_eq(&images[0], &images[1]));
}

#[test]
fn a_missing_or_broken_image_is_an_error_at_the_material() {
    let dir = tempfile::tempdir().unwrap();
    let text = textured_square(2, "polygon", "");
    let line = text.lines().position(|l| l.starts_with("texture")).unwrap() + 1;
    for contents in [None, Some(&b"not a PNG"[..])] {
        if let Some(bytes) = contents {
            std::fs::write(dir.path().join("checker.png"), bytes).unwrap();
        }
        let path = dir.path().join("s.toml");
        std::fs::write(&path, &text).unwrap();
        let e = raycaster::formats::read(&path).unwrap_err();
        assert_eq!(e.file, path);
        assert_eq!(e.line, Some(line), "{e}");
        assert!(e.message.contains("checker.png"), "{e}");
        assert!(
            e.message
                .starts_with("materials.tex.texture: cannot read the image texture"),
            "{e}"
        );
    }
}

/// cube.obj beside an MTL whose `red` material (the four sides) has
/// `map_Kd MAP`, seen face-on through its x = 0 side, where (u, v) = (z, y).
fn textured_cube(dir: &Path, map: &str) -> Film {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/meshes");
    std::fs::copy(data.join("cube.obj"), dir.join("cube.obj")).unwrap();
    std::fs::write(
        dir.join("cube.mtl"),
        format!("newmtl red\nKa 1 1 1\nKd 1 0.5 0.25\nmap_Kd {map}\n\nnewmtl glass\nKd 0.9 0.9 1\nTr 0.75\n"),
    )
    .unwrap();
    // A 90° view from x = −1 at the face's centre: the face fills the
    // middle 4 × 4 of 8 × 8 pixels, pixel (x, y) seeing z = (x − 1.5)/4
    // and y = (5.5 − y)/4.
    let scene = "[camera]\neye = [-1.0, 0.5, 0.5]\nlook_at = [0.0, 0.5, 0.5]\nfov = 90.0\n\
                 [image]\nwidth = 8\nheight = 8\n\
                 [render]\nambient = [1.0, 1.0, 1.0]\n\
                 [[objects]]\ntype = \"mesh\"\nfile = \"cube.obj\"\n";
    render_film(&build_file(dir, "cube.toml", scene))
}

#[test]
fn map_kd_textures_a_mesh_through_its_uvs_times_kd() {
    let dir = tempfile::tempdir().unwrap();
    let tex = Srgb::two_by_two();
    tex.save(&dir.path().join("cube.png"));
    let film = textured_cube(dir.path(), "cube.png");
    let kd = Color::new(1.0, 0.5, 0.25);
    for y in 2..6 {
        for x in 2..6 {
            let (u, v) = ((x as f64 - 1.5) / 4.0, (5.5 - y as f64) / 4.0);
            assert_close(
                pixel(&film, x, y),
                tex.expected(u, v) * kd,
                &format!("pixel ({x}, {y})"),
            );
        }
    }
    // Not a flat colour: the texture shows.
    assert!((pixel(&film, 2, 2) - pixel(&film, 5, 5)).abs().max_element() > 0.1);
}

#[test]
fn a_missing_map_kd_is_only_a_warning_and_the_mesh_gets_kd() {
    let dir = tempfile::tempdir().unwrap();
    let film = textured_cube(dir.path(), "missing.png");
    for y in 2..6 {
        for x in 2..6 {
            assert_close(
                pixel(&film, x, y),
                Color::new(1.0, 0.5, 0.25),
                &format!("pixel ({x}, {y})"),
            );
        }
    }
}

#[test]
fn an_included_scene_finds_its_images_beside_itself() {
    let dir = tempfile::tempdir().unwrap();
    let tex = Srgb::two_by_two();
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    tex.save(&dir.path().join("sub/checker.png"));
    // The square scene, moved into sub/, included from the top folder.
    std::fs::write(dir.path().join("sub/inner.toml"), textured_square(2, "polygon", "")).unwrap();
    let outer = textured_square(2, "polygon", "sub/").replace(
        "[[objects]]\ntype = \"polygon\"",
        "[[objects]]\ntype = \"scene\"\nfile = \"sub/inner.toml\"\n\n[[objects]]\ntype = \"polygon\"",
    );
    let film = render_film(&build_file(dir.path(), "outer.toml", &outer));
    for (x, y) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
        assert_close(pixel(&film, x, y), tex.texel(x as usize, y as usize), "included");
    }
    // Not beside the including file: an error in the included file.
    std::fs::rename(dir.path().join("sub/checker.png"), dir.path().join("checker.png")).unwrap();
    let path = dir.path().join("outer.toml");
    std::fs::write(&path, outer.replace("sub/checker.png", "checker.png")).unwrap();
    let e = raycaster::formats::read(&path).unwrap_err();
    assert_eq!(e.file, dir.path().join("sub/inner.toml"), "{e}");
    assert!(e.message.contains("checker.png"), "{e}");
}

#[test]
fn the_parser_alone_reads_no_image_and_building_then_refuses_it() {
    // parse_toml reads no file: the image is named but not loaded, and
    // Scene::build (which reads no file either) says so at the material.
    let text = textured_square(2, "polygon", "");
    let d = raycaster::formats::native::parse_toml(&text, Path::new("s.toml")).unwrap();
    match &d.materials["tex"].texture {
        Some(raycaster::scene::description::TextureDesc::Image(image)) => {
            assert_eq!(image.file, "checker.png");
            assert!(image.data.is_none());
        }
        other => panic!("{other:?}"),
    }
    let e = Scene::build(&d).unwrap_err();
    assert_eq!(e.path, "materials.tex.texture");
    assert!(
        e.message.contains("checker.png") && e.message.contains("not loaded"),
        "{e}"
    );
    // An empty name is refused by the parser, with its line.
    let e = raycaster::formats::native::parse_toml(&text.replace("\"checker.png\"", "\"\""), Path::new("s.toml"))
        .unwrap_err();
    assert!(e.message.contains("empty"), "{e}");
    assert!(e.line.is_some(), "{e}");
}
