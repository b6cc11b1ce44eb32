//! Optics acceptance tests for the recursive (Whitted) tracer: every
//! expected value below is derived from geometry and the laws of reflection
//! and refraction, never read back from a previous render.
//!
//! 1. A perfect mirror shows exactly what a camera mirrored in its plane sees.
//! 2. An index-matched, fully transmitting object of any shape is invisible
//!    (and casts no shadow); partly transmitting ones weight shadow rays and
//!    camera rays alike, by `transmit` once per interface. Nested media take
//!    their relative index from the media around them.
//! 3. A glass slab displaces a ray by `d · sin(θ − θt) / cos θt` (Snell), a
//!    glass sphere deviates it by 2(θi − θt), and a ray inside glass beyond
//!    the critical angle is totally reflected.
//! 4. `max_depth = 1` is pure ray casting: a perfect mirror is black; two
//!    facing mirrors sum exactly `max_depth` terms of a geometric series.

use raycaster::geometry::Ray;
use raycaster::math::{Color, Vec3};
use raycaster::render::integrator::trace_primary;
use raycaster::render::{render, AovBuffer, Film, RenderOptions, TraceContext};
use raycaster::scene::Scene;

mod common;

use common::{build, pixel, v};

// ---- helpers ----------------------------------------------------------------

fn render_with_aov(scene: &Scene) -> (Film, AovBuffer) {
    let out = render(scene, RenderOptions { threads: 1, aov: true }, &|_, _| {}).expect("thread pool");
    (out.film, out.aov.expect("AOVs were asked for"))
}

fn render_film(scene: &Scene) -> Film {
    render_with_aov(scene).0
}

/// Whether two colours agree to `rel` relative (with a tiny absolute floor).
fn close(a: Color, b: Color, rel: f64) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() <= rel * a[i].abs().max(b[i].abs()) + 1e-12)
}

/// What the ray sees, traced with the crate's own integrator.
fn see(scene: &Scene, origin: Vec3, dir: Vec3) -> Color {
    let ray = Ray::new(origin, dir.normalize());
    trace_primary(scene, &ray, &mut TraceContext::new(scene)).0
}

fn mirror_z(p: [f64; 3]) -> [f64; 3] {
    [p[0], p[1], -p[2]]
}

// ---- 1. perfect mirror ------------------------------------------------------

/// The mirror: the plane z = 0, reflecting everything and adding nothing.
const MIRROR_MATERIAL: &str = "
[materials.mirror]
color = [1.0, 1.0, 1.0]
ambient = 0.0
diffuse = 0.0
specular = 0.0
reflect = 1.0
";

const MIRROR_OBJECT: &str = "
[[objects]]
type = \"plane\"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = \"mirror\"
";

/// Coloured materials; `lit` gives them diffuse and specular terms, else
/// they are pure ambient colour (`ambient = 1`, `diffuse = 0`).
fn coloured_materials(lit: bool) -> String {
    let mut s = String::new();
    for (name, c) in [
        ("red", [0.9, 0.1, 0.15]),
        ("green", [0.1, 0.85, 0.2]),
        ("blue", [0.15, 0.2, 0.95]),
        ("yellow", [0.9, 0.8, 0.1]),
    ] {
        let terms = if lit {
            "ambient = 0.3\ndiffuse = 0.7\nspecular = 0.5\nshininess = 20.0"
        } else {
            "ambient = 1.0\ndiffuse = 0.0\nspecular = 0.0"
        };
        s += &format!("\n[materials.{name}]\ncolor = {}\n{terms}\n", v(c));
    }
    s
}

/// Spheres and a box, each `(kind, data, material)`, transformed by `f`.
fn coloured_objects(objects: &[(&str, [f64; 3], f64, &str)], f: impl Fn([f64; 3]) -> [f64; 3]) -> String {
    let mut s = String::new();
    for &(kind, p, r, m) in objects {
        match kind {
            "sphere" => {
                s += &format!(
                    "\n[[objects]]\ntype = \"sphere\"\ncenter = {}\nradius = {r:?}\nmaterial = \"{m}\"\n",
                    v(f(p))
                )
            }
            "box" => {
                // A cube of half-size r around p (mirroring keeps it a box).
                let (a, b) = (f([p[0] - r, p[1] - r, p[2] - r]), f([p[0] + r, p[1] + r, p[2] + r]));
                let lo = [a[0].min(b[0]), a[1].min(b[1]), a[2].min(b[2])];
                let hi = [a[0].max(b[0]), a[1].max(b[1]), a[2].max(b[2])];
                s += &format!(
                    "\n[[objects]]\ntype = \"box\"\nmin = {}\nmax = {}\nmaterial = \"{m}\"\n",
                    v(lo),
                    v(hi)
                )
            }
            _ => unreachable!(),
        }
    }
    s
}

fn camera_and_image(eye: [f64; 3], look_at: [f64; 3], max_depth: u32, ambient: f64) -> String {
    format!(
        "[camera]\neye = {}\nlook_at = {}\nup = [0.0, 1.0, 0.0]\nfov = 50.0\n\
         [image]\nwidth = 40\nheight = 32\nbackground = [0.2, 0.3, 0.4]\n\
         [render]\nambient = [{ambient:?}, {ambient:?}, {ambient:?}]\nshadows = true\nmax_depth = {max_depth}\n",
        v(eye),
        v(look_at)
    )
}

/// Compares image `a` with image `b` flipped horizontally, pixel by pixel.
/// Returns the number of pixels that differ by more than `rel`.
fn flipped_mismatches(a: &Film, b: &Film, rel: f64) -> usize {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let mut bad = 0;
    for y in 0..a.height {
        for x in 0..a.width {
            if !close(pixel(a, x, y), pixel(b, a.width - 1 - x, y), rel) {
                bad += 1;
            }
        }
    }
    bad
}

/// Objects that sit *behind* camera A (z > 2): camera A sees them only in
/// the mirror; mirrored camera B (no mirror) sees them directly through the
/// place where the mirror was.
const BEHIND_CAMERA: &[(&str, [f64; 3], f64, &str)] = &[
    ("sphere", [-0.9, -0.6, 4.0], 0.9, "red"),
    ("sphere", [1.1, -1.3, 3.4], 0.7, "green"),
    ("sphere", [0.4, 0.4, 5.5], 1.0, "blue"),
    ("box", [-1.2, -2.1, 5.0], 0.6, "yellow"),
];

fn check_mirror_equals_mirrored_camera(lights: &str, lit: bool) {
    let eye = [0.3, 0.4, 2.0];
    let look_at = [0.1, -0.2, 0.0];
    let objects = coloured_objects(BEHIND_CAMERA, |p| p);
    let ambient = if lit { 0.3 } else { 1.0 };
    let a = build(&format!(
        "{}{MIRROR_MATERIAL}{}{lights}{MIRROR_OBJECT}{objects}",
        camera_and_image(eye, look_at, 2, ambient),
        coloured_materials(lit),
    ));
    let b = build(&format!(
        "{}{}{lights}{objects}",
        camera_and_image(mirror_z(eye), mirror_z(look_at), 2, ambient),
        coloured_materials(lit),
    ));
    let (fa, aov_a) = render_with_aov(&a);
    let fb = render_film(&b);
    // Every pixel of A looks at the mirror (object 0).
    assert!(
        aov_a.samples.iter().all(|s| s.object == 0),
        "camera A must see only the mirror"
    );
    // The mirror shows the objects: most pixels are not the background.
    let background = Color::new(0.2, 0.3, 0.4);
    let covered = fa.pixels.iter().filter(|&&c| !close(c, background, 1e-6)).count();
    assert!(covered > fa.pixels.len() / 8, "only {covered} pixels show objects");
    // The test distinguishes a flipped image from an unflipped one.
    let unflipped = fa
        .pixels
        .iter()
        .zip(&fb.pixels)
        .filter(|(p, q)| !close(**p, **q, 1e-6))
        .count();
    assert!(
        unflipped > 50,
        "the scene is too symmetric to test handedness ({unflipped})"
    );
    let bad = flipped_mismatches(&fa, &fb, 1e-9);
    assert_eq!(
        bad, 0,
        "{bad} pixels of the mirror image differ from the mirrored camera's view"
    );
}

#[test]
fn perfect_mirror_equals_mirrored_camera_ambient_only() {
    check_mirror_equals_mirrored_camera("", false);
}

#[test]
fn perfect_mirror_equals_mirrored_camera_with_lights_and_shadows() {
    // A point light on the camera's side of the mirror (shadow rays between
    // points with z > 0 never reach the mirror), and a directional light
    // travelling parallel to the mirror (its shadow rays never meet it).
    let lights = "
[[lights]]
type = \"point\"
position = [2.5, 3.0, 5.0]
intensity = 0.8

[[lights]]
type = \"directional\"
direction = [0.4, -1.0, 0.0]
intensity = 0.5
";
    check_mirror_equals_mirrored_camera(lights, true);
}

#[test]
fn perfect_mirror_equals_unfolded_world_with_objects_in_front() {
    // Objects between camera and mirror, lit by a directional light parallel
    // to the mirror. Unfolding the mirror: A (objects + mirror, seen from E)
    // equals the view from E of the objects plus their mirror images, and
    // that world is symmetric, so it also equals B (objects + mirror
    // images, no mirror, seen from the mirrored eye E') flipped.
    let objects: &[(&str, [f64; 3], f64, &str)] = &[
        ("sphere", [-0.9, 0.3, 1.2], 0.6, "red"),
        ("sphere", [1.0, -0.4, 1.9], 0.5, "green"),
        ("box", [0.2, 0.9, 0.8], 0.35, "yellow"),
    ];
    let light = "
[[lights]]
type = \"directional\"
direction = [0.5, -1.0, 0.0]
intensity = 0.9
";
    let eye = [1.8, 1.4, 4.5];
    let look_at = [0.0, 0.0, 0.0];
    let real = coloured_objects(objects, |p| p);
    let mirrored = coloured_objects(objects, mirror_z);
    let a = build(&format!(
        "{}{MIRROR_MATERIAL}{}{light}{MIRROR_OBJECT}{real}",
        camera_and_image(eye, look_at, 2, 0.3),
        coloured_materials(true),
    ));
    let b = build(&format!(
        "{}{}{light}{real}{mirrored}",
        camera_and_image(mirror_z(eye), mirror_z(look_at), 2, 0.3),
        coloured_materials(true),
    ));
    let (fa, aov_a) = render_with_aov(&a);
    let fb = render_film(&b);
    // Both direct views and reflections are in the picture.
    let direct = aov_a.samples.iter().filter(|s| s.object > 0).count();
    assert!(direct > 50, "only {direct} pixels see an object directly");
    let background = Color::new(0.2, 0.3, 0.4);
    let reflected = fa
        .pixels
        .iter()
        .zip(&aov_a.samples)
        .filter(|(c, s)| s.object == 0 && !close(**c, background, 1e-6))
        .count();
    assert!(reflected > 30, "only {reflected} mirror pixels show a reflection");
    let bad = flipped_mismatches(&fa, &fb, 1e-9);
    assert_eq!(
        bad, 0,
        "{bad} pixels differ from the unfolded world seen by the mirrored camera"
    );
}

// ---- 4. max_depth = 1 is ray casting -----------------------------------------

fn mirror_only(max_depth: u32) -> Scene {
    build(&format!(
        "[camera]\neye = [0.2, 0.1, 3.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 40.0\n\
         [image]\nwidth = 16\nheight = 16\nbackground = [0.25, 0.5, 0.75]\n\
         [render]\nambient = [0.0, 0.0, 0.0]\nmax_depth = {max_depth}\n\
         [[lights]]\ntype = \"point\"\nposition = [1.0, 2.0, 3.0]\n\
         {MIRROR_MATERIAL}{MIRROR_OBJECT}"
    ))
}

#[test]
fn max_depth_one_renders_a_perfect_mirror_black() {
    let (film, aov) = render_with_aov(&mirror_only(1));
    assert!(
        aov.samples.iter().all(|s| s.object == 0),
        "every pixel must see the mirror"
    );
    for (i, c) in film.pixels.iter().enumerate() {
        assert_eq!(*c, Color::ZERO, "pixel {i}: a mirror at max_depth 1 reflects nothing");
    }
    // One bounce more: the mirror shows exactly the background behind the camera.
    let film = render_film(&mirror_only(2));
    for (i, c) in film.pixels.iter().enumerate() {
        assert_eq!(*c, Color::new(0.25, 0.5, 0.75), "pixel {i}");
    }
}

/// Two parallel mirrors facing each other (reflect ρ, ambient colour c):
/// every camera ray bounces between them, and with max_depth N it sees
/// exactly c · (1 + ρ + … + ρ^(N−1)), for every pixel.
#[test]
fn parallel_mirrors_sum_a_geometric_series_up_to_max_depth() {
    let c = Color::new(0.3, 0.5, 0.7);
    for rho in [0.5f64, 0.9, 1.0] {
        for max_depth in [1u32, 2, 3, 7, 12] {
            let scene = build(&format!(
                "[camera]\neye = [0.1, 0.2, 0.6]\nlook_at = [0.3, 0.1, 0.0]\nfov = 60.0\n\
                 [image]\nwidth = 12\nheight = 10\nbackground = [5.0, 5.0, 5.0]\n\
                 [render]\nambient = [1.0, 1.0, 1.0]\nmax_depth = {max_depth}\n\
                 [materials.m]\ncolor = {}\nambient = 1.0\ndiffuse = 0.0\nreflect = {rho:?}\n\
                 [[objects]]\ntype = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\nmaterial = \"m\"\n\
                 [[objects]]\ntype = \"plane\"\npoint = [0.0, 0.0, 1.0]\nnormal = [0.0, 0.0, -1.0]\nmaterial = \"m\"\n",
                v(c.to_array())
            ));
            let series: f64 = (0..max_depth).map(|k| rho.powi(k as i32)).sum();
            let expect = series * c;
            for (i, p) in render_film(&scene).pixels.iter().enumerate() {
                assert!(
                    close(*p, expect, 1e-12),
                    "ρ {rho}, max_depth {max_depth}, pixel {i}: {p}, expected {expect}"
                );
            }
        }
    }
}

// ---- 2. invisible object -----------------------------------------------------

/// Ghost objects: every kind of surface, closed or open, placed over the floor.
const GHOSTS: &[(&str, &str)] = &[
    ("sphere", "type = \"sphere\"\ncenter = [0.2, 1.0, 0.3]\nradius = 0.9"),
    ("box", "type = \"box\"\nmin = [-0.7, 0.3, -0.5]\nmax = [0.9, 1.6, 0.8]"),
    (
        "rotated box",
        "type = \"box\"\nmin = [-0.6, -0.5, -0.6]\nmax = [0.6, 0.5, 0.6]\n\
         transform = [{ rotate = { axis = [1.0, 1.0, 0.3], degrees = 40.0 } }, { translate = [0.1, 1.1, 0.2] }]",
    ),
    (
        "cylinder",
        "type = \"cylinder\"\nbase = [-0.8, 0.4, 0.1]\napex = [0.9, 1.3, 0.4]\nradius = 0.5\ncapped = true",
    ),
    ("open tube", "type = \"cylinder\"\nbase = [0.0, 0.2, 0.0]\napex = [0.0, 1.5, 0.0]\nradius = 0.7\ncapped = false"),
    (
        "cone",
        "type = \"cone\"\nbase = [0.0, 0.2, 0.2]\nbase_radius = 0.9\napex = [0.3, 1.8, 0.0]\napex_radius = 0.2\ncapped = true",
    ),
    ("ellipsoid", "type = \"ellipsoid\"\ncenter = [0.1, 1.0, 0.2]\nradii = [1.2, 0.6, 0.8]"),
    ("triangle", "type = \"triangle\"\nvertices = [[-1.0, 0.3, 0.5], [1.2, 0.4, 0.9], [0.1, 1.9, -0.4]]"),
    (
        "polygon",
        "type = \"polygon\"\nvertices = [[-1.0, 0.5, 0.0], [1.0, 0.5, 0.0], [1.0, 1.5, 0.0], [0.2, 0.9, 0.0], [-1.0, 1.5, 0.0]]",
    ),
];

fn invisible_scene(ghost: Option<&str>, shadows: bool, ior: f64) -> Scene {
    let ghost = ghost.map_or(String::new(), |g| format!("[[objects]]\n{g}\nmaterial = \"ghost\"\n"));
    build(&format!(
        "[camera]\neye = [0.31, 2.7, 5.2]\nlook_at = [0.05, 0.4, 0.0]\nfov = 45.0\n\
         [image]\nwidth = 40\nheight = 32\nbackground = [0.3, 0.4, 0.6]\n\
         [render]\nambient = [0.2, 0.2, 0.2]\nshadows = {shadows}\nmax_depth = 8\n\
         [materials.floor]\nambient = 1.0\ndiffuse = 0.7\nspecular = 0.4\nshininess = 15.0\nreflect = 0.25\n\
         texture = {{ checker = {{ even = [0.9, 0.9, 0.85], odd = [0.1, 0.2, 0.5], scale = 1.3 }} }}\n\
         [materials.ghost]\nambient = 0.0\ndiffuse = 0.0\nspecular = 0.0\nreflect = 0.0\ntransmit = 1.0\nior = {ior:?}\n\
         [[lights]]\ntype = \"point\"\nposition = [2.0, 5.0, 3.0]\n\
         [[lights]]\ntype = \"directional\"\ndirection = [-0.3, -1.0, 0.2]\nintensity = 0.3\n\
         [[objects]]\ntype = \"plane\"\npoint = [0.123, 0.0, 0.377]\nnormal = [0.0, 1.0, 0.0]\nmaterial = \"floor\"\n\
         {ghost}"
    ))
}

#[test]
fn index_matched_transparent_objects_are_invisible() {
    for shadows in [false, true] {
        let without = render_film(&invisible_scene(None, shadows, 1.0));
        for &(what, ghost) in GHOSTS {
            let (with, aov) = render_with_aov(&invisible_scene(Some(ghost), shadows, 1.0));
            let covered = aov.samples.iter().filter(|s| s.object == 1).count();
            assert!(covered > 50, "{what}: the ghost covers only {covered} pixels");
            for (i, (a, b)) in with.pixels.iter().zip(&without.pixels).enumerate() {
                assert!(
                    (*a - *b).abs().max_element() <= 1e-12,
                    "{what}, shadows {shadows}, pixel {i}: {a} with the ghost, {b} without"
                );
            }
            // The same object with a real index of refraction is visible:
            // the comparison above can fail.
            let glass = render_film(&invisible_scene(Some(ghost), shadows, 1.5));
            let differ = glass
                .pixels
                .iter()
                .zip(&without.pixels)
                .filter(|(a, b)| (**a - **b).abs().max_element() > 1e-3)
                .count();
            assert!(differ > 20, "{what}: a glass version changes only {differ} pixels");
        }
    }
}

/// Shadow rays are not refracted; like camera rays, they are weighted by
/// `transmit` at every interface they cross (twice through a sphere), so a
/// clear sphere darkens its shadow exactly as much as what is seen through
/// it, and an opaque surface blocks the light.
/// Two index-matched spheres (transmit 0.5 and 0.4) and an opaque box over
/// a floor under a directional light: every floor pixel, seen directly or
/// through the spheres, gets its exact colour.
#[test]
fn shadows_and_views_through_transparent_objects_are_weighted_by_transmit() {
    let spheres = [
        (Vec3::new(-0.6, 1.2, 0.0), 0.6, 0.5),
        (Vec3::new(0.5, 1.6, 0.4), 0.5, 0.4),
    ];
    let (box_min, box_max) = (Vec3::new(1.2, 0.0, -1.2), Vec3::new(1.8, 0.5, -0.6));
    let direction = Vec3::new(0.25, -1.0, 0.15);
    let to_light = -direction.normalize();
    let base = Color::new(0.6, 0.7, 0.8);
    let mut toml = format!(
        "[camera]\neye = [0.3, 4.0, 4.5]\nlook_at = [0.2, 0.3, 0.0]\nfov = 50.0\n\
         [image]\nwidth = 48\nheight = 48\n\
         [render]\nambient = [0.15, 0.15, 0.15]\nshadows = true\nmax_depth = 8\n\
         [materials.floor]\ncolor = {}\nambient = 1.0\ndiffuse = 0.9\n\
         [materials.g0]\nambient = 0.0\ndiffuse = 0.0\ntransmit = 0.5\n\
         [materials.g1]\nambient = 0.0\ndiffuse = 0.0\ntransmit = 0.4\n\
         [[lights]]\ntype = \"directional\"\ndirection = {}\n\
         [[objects]]\ntype = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\nmaterial = \"floor\"\n\
         [[objects]]\ntype = \"box\"\nmin = {}\nmax = {}\n",
        v(base.to_array()),
        v(direction.to_array()),
        v(box_min.to_array()),
        v(box_max.to_array()),
    );
    for (i, (c, r, _)) in spheres.iter().enumerate() {
        toml += &format!(
            "[[objects]]\ntype = \"sphere\"\ncenter = {}\nradius = {r:?}\nmaterial = \"g{i}\"\n",
            v(c.to_array())
        );
    }
    let scene = build(&toml);
    let (film, _) = render_with_aov(&scene);

    // Our own slab test: entry and exit parameters of the line o + t·d.
    let slab = |o: Vec3, d: Vec3, lo: Vec3, hi: Vec3| -> Option<(f64, f64)> {
        let (a, b) = ((lo - o) / d, (hi - o) / d);
        let (t0, t1) = (a.min(b).max_element(), a.max(b).min_element());
        (t0 <= t1 && t1 > 0.0).then_some((t0, t1))
    };
    // Whether the ray o + t·d (t > 0) meets sphere k; None when too close to call.
    let crosses = |o: Vec3, d: Vec3, k: usize| -> Option<bool> {
        let (c, r, _) = spheres[k];
        let b = (o - c).dot(d);
        let dist = ((o - c) - b * d).length() / r;
        if (dist - 1.0).abs() < 1e-4 {
            return None;
        }
        Some(dist < 1.0 && b < 0.0)
    };
    let (mut checked, mut through, mut shadowed) = (0, 0, 0);
    'pixels: for y in 0..film.height {
        for x in 0..film.width {
            let ray = scene.camera.ray(x as f64 + 0.5, y as f64 + 0.5);
            let (o, d) = (ray.origin, ray.dir);
            let p = o + (-o.y / d.y) * d;
            // Skip pixels that see the box, or nearly its edges.
            let grow = Vec3::splat(1e-6);
            if slab(o, d, box_min - grow, box_max + grow).is_some() {
                continue;
            }
            // Camera ray: both interfaces of every sphere it passes through.
            let mut weight = 1.0;
            for (k, &(_, _, transmit)) in spheres.iter().enumerate() {
                match crosses(o, d, k) {
                    None => continue 'pixels,
                    Some(true) => {
                        weight *= transmit * transmit;
                        through += 1;
                    }
                    Some(false) => {}
                }
            }
            // Shadow ray from the floor: both interfaces of every sphere it
            // passes through, as for the camera ray; the box blocks.
            let mut visibility = 1.0;
            for (k, &(_, _, transmit)) in spheres.iter().enumerate() {
                match crosses(p, to_light, k) {
                    None => continue 'pixels,
                    Some(true) => visibility *= transmit * transmit,
                    Some(false) => {}
                }
            }
            let blocked = slab(p, to_light, box_min + grow, box_max - grow).is_some();
            if blocked != slab(p, to_light, box_min - grow, box_max + grow).is_some() {
                continue;
            }
            if blocked {
                visibility = 0.0;
            }
            if visibility < 1.0 {
                shadowed += 1;
            }
            let expect = weight * (0.15 * base + 0.9 * to_light.y * visibility * base);
            let got = pixel(&film, x, y);
            assert!(
                close(got, expect, 1e-9),
                "pixel ({x}, {y}): {got}, expected {expect} (view weight {weight}, light {visibility})"
            );
            checked += 1;
        }
    }
    assert!(
        checked > 1800 && through > 150 && shadowed > 80,
        "checked {checked}, {through} through spheres, {shadowed} in shadow"
    );
}

// ---- 3. glass slab: Snell's law and total internal reflection ---------------

/// A rotation matrix (Rodrigues' formula), to place a test scene in a
/// general orientation; written into scene files as a `matrix` step.
#[derive(Clone, Copy)]
struct Rotation([[f64; 3]; 3]);

impl Rotation {
    const IDENTITY: Rotation = Rotation([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);

    fn about(axis: Vec3, degrees: f64) -> Rotation {
        let k = axis.normalize();
        let (s, c) = degrees.to_radians().sin_cos();
        let mut m = [[0.0; 3]; 3];
        for (i, row) in m.iter_mut().enumerate() {
            for (j, e) in row.iter_mut().enumerate() {
                let delta = if i == j { 1.0 } else { 0.0 };
                // ε_ijk k_k: the cross-product matrix [k]×.
                let cross = match (i, j) {
                    (0, 1) => -k.z,
                    (0, 2) => k.y,
                    (1, 0) => k.z,
                    (1, 2) => -k.x,
                    (2, 0) => -k.y,
                    (2, 1) => k.x,
                    _ => 0.0,
                };
                *e = c * delta + s * cross + (1.0 - c) * k[i] * k[j];
            }
        }
        Rotation(m)
    }

    fn apply(&self, p: Vec3) -> Vec3 {
        let m = &self.0;
        Vec3::new(
            m[0][0] * p.x + m[0][1] * p.y + m[0][2] * p.z,
            m[1][0] * p.x + m[1][1] * p.y + m[1][2] * p.z,
            m[2][0] * p.x + m[2][1] * p.y + m[2][2] * p.z,
        )
    }

    /// The `transform = [...]` line placing an object by this rotation.
    fn toml(&self) -> String {
        let m = &self.0;
        format!(
            "transform = [{{ matrix = [{:?}, {:?}, {:?}, 0.0, {:?}, {:?}, {:?}, 0.0, {:?}, {:?}, {:?}, 0.0, 0.0, 0.0, 0.0, 1.0] }}]\n",
            m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2]
        )
    }
}

/// The slab `-d ≤ z ≤ 0` (wide in x and y) of index `n`, a white diffuse
/// plane at `z = -depth` and a point light between them at `(xl, 0, -depth + h)`,
/// all turned by `rot`. The plane's brightness, `cos` of the angle to the
/// light, tells exactly where a ray lands on it.
struct Slab {
    d: f64,
    n: f64,
    depth: f64,
    xl: f64,
    h: f64,
    rot: Rotation,
}

impl Slab {
    fn scene(&self, with_slab: bool) -> Scene {
        let r = |p: [f64; 3]| v(self.rot.apply(Vec3::from_array(p)).to_array());
        let slab = if with_slab {
            format!(
                "[[objects]]\ntype = \"box\"\nmin = [-50.0, -50.0, {:?}]\nmax = [50.0, 50.0, 0.0]\nmaterial = \"glass\"\n{}",
                -self.d,
                self.rot.toml()
            )
        } else {
            String::new()
        };
        build(&format!(
            "[camera]\neye = [0.0, 0.0, 5.0]\nlook_at = [0.0, 0.0, 0.0]\n\
             [image]\nwidth = 4\nheight = 4\n\
             [render]\nambient = [0.0, 0.0, 0.0]\nmax_depth = 8\n\
             [materials.glass]\nambient = 0.0\ndiffuse = 0.0\nspecular = 0.0\ntransmit = 1.0\nior = {:?}\n\
             [materials.white]\ncolor = [1.0, 1.0, 1.0]\nambient = 0.0\ndiffuse = 1.0\n\
             [[lights]]\ntype = \"point\"\nposition = {}\n\
             [[objects]]\ntype = \"plane\"\npoint = {}\nnormal = {}\nmaterial = \"white\"\n\
             {slab}",
            self.n,
            r([self.xl, 0.0, -self.depth + self.h]),
            r([0.0, 0.0, -self.depth]),
            r([0.0, 0.0, 1.0]),
        ))
    }

    /// Brightness of the plane at `(x, 0, -depth)` (before the rotation).
    fn brightness(&self, x: f64) -> f64 {
        self.h / ((self.xl - x).powi(2) + self.h * self.h).sqrt()
    }
}

#[test]
fn glass_slab_displaces_rays_by_snells_law() {
    let turned = Rotation::about(Vec3::new(0.3, 1.0, 0.5), 37.0);
    for (d, n, rot) in [
        (0.7, 1.5, Rotation::IDENTITY),
        (0.35, 1.33, Rotation::IDENTITY),
        (1.2, 2.4, Rotation::IDENTITY),
        // The same through a slab placed by a transform: normals must come
        // back through the inverse transpose.
        (0.7, 1.5, turned),
        (1.2, 2.4, turned),
    ] {
        let slab = Slab {
            d,
            n,
            depth: 3.0,
            xl: 12.0,
            h: 1.5,
            rot,
        };
        let (glass, air) = (slab.scene(true), slab.scene(false));
        for theta_deg in [0.0f64, 10.0, 35.0, 60.0, 75.0] {
            let theta = theta_deg.to_radians();
            let theta_t = (theta.sin() / n).asin();
            // A ray from (x0, 0, 1) at incidence θ, in the xz-plane.
            let (x0, z0) = (-3.0, 1.0);
            let origin = rot.apply(Vec3::new(x0, 0.0, z0));
            let dir = rot.apply(Vec3::new(theta.sin(), 0.0, -theta.cos()));
            let straight = x0 + (z0 + slab.depth) * theta.tan();
            // Lateral shift, perpendicular to the ray; along the plane it is
            // shift / cos θ, towards the normal.
            let shift = d * (theta - theta_t).sin() / theta_t.cos();
            let landed = straight - shift / theta.cos();
            assert!((landed - (x0 + (z0 + slab.depth - d) * theta.tan() + d * theta_t.tan())).abs() < 1e-12);

            let seen = see(&glass, origin, dir);
            let expect = slab.brightness(landed);
            for c in 0..3 {
                assert!(
                    (seen[c] - expect).abs() < 1e-12,
                    "d {d}, n {n}, θ {theta_deg}°: brightness {} but Snell predicts {expect} \
                     (undisplaced: {})",
                    seen[c],
                    slab.brightness(straight)
                );
            }
            // Without the slab the ray lands undisplaced.
            let seen = see(&air, origin, dir);
            assert!((seen.x - slab.brightness(straight)).abs() < 1e-12);
            if theta_deg > 0.0 {
                assert!((slab.brightness(landed) - slab.brightness(straight)).abs() > 1e-4);
            }
        }
    }
}

/// A tiny sphere exactly where Snell's law sends the ray is hit; the same
/// sphere three radii to the side is missed.
#[test]
fn glass_slab_ray_hits_a_tiny_target_on_the_refracted_path() {
    let (d, n, r) = (0.8, 1.5, 1e-6);
    let theta = 40f64.to_radians();
    let theta_t = (theta.sin() / n).asin();
    let origin = Vec3::new(0.0, 0.0, 1.0);
    let dir = Vec3::new(theta.sin(), 0.0, -theta.cos());
    // The exit point on z = -d, then 1.5 further along the original direction.
    let exit = Vec3::new(theta.tan() + d * theta_t.tan(), 0.0, -d);
    let target = exit + 1.5 * dir;
    let undisplaced = origin + (1.0 + d) / theta.cos() * dir + 1.5 * dir;
    let scene_with_target = |c: Vec3| {
        build(&format!(
            "[camera]\neye = [0.0, 0.0, 5.0]\nlook_at = [0.0, 0.0, 0.0]\n\
             [image]\nwidth = 4\nheight = 4\nbackground = [0.0, 0.0, 0.0]\n\
             [render]\nambient = [1.0, 1.0, 1.0]\nmax_depth = 4\n\
             [materials.glass]\nambient = 0.0\ndiffuse = 0.0\ntransmit = 1.0\nior = {n:?}\n\
             [materials.target]\ncolor = [1.0, 0.0, 0.0]\nambient = 1.0\ndiffuse = 0.0\n\
             [[objects]]\ntype = \"box\"\nmin = [-50.0, -50.0, {:?}]\nmax = [50.0, 50.0, 0.0]\nmaterial = \"glass\"\n\
             [[objects]]\ntype = \"sphere\"\ncenter = {}\nradius = {r:?}\nmaterial = \"target\"\n",
            -d,
            v(c.to_array())
        ))
    };
    let red = Color::new(1.0, 0.0, 0.0);
    assert_eq!(
        see(&scene_with_target(target), origin, dir),
        red,
        "target on the Snell path"
    );
    // Perpendicular to the ray within the plane of incidence, and out of it.
    let side = Vec3::new(theta.cos(), 0.0, theta.sin());
    for off in [3.0 * r * side, -3.0 * r * side, 3.0 * r * Vec3::Y] {
        assert_eq!(
            see(&scene_with_target(target + off), origin, dir),
            Color::ZERO,
            "offset {off}"
        );
    }
    assert_eq!(
        see(&scene_with_target(undisplaced), origin, dir),
        Color::ZERO,
        "undisplaced"
    );
}

/// A ray inside the glass slab `-1 ≤ z ≤ 1` meets the top face at incidence θ.
/// Beyond the critical angle (41.81° for n = 1.5) it must be reflected back into
/// the glass, where a red sphere waits; below it, it leaves by Snell's law
/// and meets a green sphere outside.
#[test]
fn total_internal_reflection_beyond_the_critical_angle() {
    let n: f64 = 1.5;
    let critical = (1.0 / n).asin().to_degrees();
    for theta_deg in [30.0f64, 41.0, 42.5, 45.0, 60.0, 80.0] {
        let theta = theta_deg.to_radians();
        let dir = Vec3::new(theta.sin(), 0.0, theta.cos());
        let top = Vec3::new(theta.tan(), 0.0, 1.0);
        // Mirror path: back down to z = 0.
        let reflected_target = Vec3::new(2.0 * theta.tan(), 0.0, 0.0);
        let tir = theta_deg > critical;
        let out_dir = if tir {
            dir // the straight continuation (never reached)
        } else {
            let s = n * theta.sin();
            Vec3::new(s, 0.0, (1.0 - s * s).sqrt())
        };
        let outside_target = top + 0.5 * out_dir;
        let scene = build(&format!(
            "[camera]\neye = [0.0, 0.0, 0.0]\nlook_at = [0.0, 0.0, 1.0]\n\
             [image]\nwidth = 4\nheight = 4\nbackground = [0.0, 0.0, 0.0]\n\
             [render]\nambient = [1.0, 1.0, 1.0]\nmax_depth = 4\n\
             [materials.glass]\nambient = 0.0\ndiffuse = 0.0\ntransmit = 1.0\nior = {n:?}\n\
             [materials.red]\ncolor = [1.0, 0.0, 0.0]\nambient = 1.0\ndiffuse = 0.0\n\
             [materials.green]\ncolor = [0.0, 1.0, 0.0]\nambient = 1.0\ndiffuse = 0.0\n\
             [[objects]]\ntype = \"box\"\nmin = [-100.0, -100.0, -1.0]\nmax = [100.0, 100.0, 1.0]\nmaterial = \"glass\"\n\
             [[objects]]\ntype = \"sphere\"\ncenter = {}\nradius = 0.02\nmaterial = \"red\"\n\
             [[objects]]\ntype = \"sphere\"\ncenter = {}\nradius = 0.02\nmaterial = \"green\"\n",
            v(reflected_target.to_array()),
            v(outside_target.to_array())
        ));
        let seen = see(&scene, Vec3::ZERO, dir);
        let expect = if tir {
            Color::new(1.0, 0.0, 0.0)
        } else {
            Color::new(0.0, 1.0, 0.0)
        };
        assert_eq!(seen, expect, "θ = {theta_deg}° (critical {critical:.3}°)");
    }
}

/// A ray at impact parameter b on a glass sphere of radius 1 enters at
/// incidence θi = asin b, refracts to θt = asin(b / n), and leaves at the
/// polar angle 2θt − θi deviated by 2(θi − θt). A tiny target on that path
/// is hit at exactly max_depth 3 (entry, exit, target); the same target a
/// few radii aside is missed, and at max_depth 2 the ray stops inside.
#[test]
fn glass_sphere_deviates_rays_by_twice_the_refraction_angle() {
    let r = 1e-6;
    for (n, b) in [(1.5f64, 0.3f64), (1.5, 0.8), (1.33, 0.55), (2.0, 0.95)] {
        let (ti, tt) = (b.asin(), (b / n).asin());
        let exit = Vec3::new((2.0 * tt - ti).cos(), (2.0 * tt - ti).sin(), 0.0);
        let deviation = 2.0 * (ti - tt);
        let out = Vec3::new(deviation.cos(), -deviation.sin(), 0.0);
        let target = exit + 2.0 * out;
        let scene = |c: Vec3, max_depth: u32| {
            build(&format!(
                "[camera]\neye = [-5.0, 0.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\n\
                 [image]\nwidth = 4\nheight = 4\nbackground = [0.0, 0.0, 0.0]\n\
                 [render]\nambient = [1.0, 1.0, 1.0]\nmax_depth = {max_depth}\n\
                 [materials.glass]\nambient = 0.0\ndiffuse = 0.0\ntransmit = 1.0\nior = {n:?}\n\
                 [materials.target]\ncolor = [0.0, 0.0, 1.0]\nambient = 1.0\ndiffuse = 0.0\n\
                 [[objects]]\ntype = \"sphere\"\ncenter = [0.0, 0.0, 0.0]\nradius = 1.0\nmaterial = \"glass\"\n\
                 [[objects]]\ntype = \"sphere\"\ncenter = {}\nradius = {r:?}\nmaterial = \"target\"\n",
                v(c.to_array())
            ))
        };
        let origin = Vec3::new(-5.0, b, 0.0);
        let blue = Color::new(0.0, 0.0, 1.0);
        assert_eq!(see(&scene(target, 3), origin, Vec3::X), blue, "n {n}, b {b}");
        assert_eq!(
            see(&scene(target, 2), origin, Vec3::X),
            Color::ZERO,
            "n {n}, b {b}, depth 2"
        );
        let side = Vec3::new(out.y, -out.x, 0.0);
        for off in [3.0 * r * side, -3.0 * r * side, 3.0 * r * Vec3::Z] {
            assert_eq!(
                see(&scene(target + off, 3), origin, Vec3::X),
                Color::ZERO,
                "n {n}, b {b}, off {off}"
            );
        }
    }
}
