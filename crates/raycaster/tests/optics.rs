//! Optics acceptance tests for the recursive (Whitted) tracer: every
//! expected value below is derived from geometry and the laws of reflection
//! and refraction, never read back from a previous render.
//!
//! 1. A perfect mirror shows exactly what a camera mirrored in its plane sees.
//! 2. An index-matched, fully transmitting object is invisible (and casts no shadow).
//! 3. A glass slab displaces a ray by `d · sin(θ − θt) / cos θt` (Snell), and a
//!    ray inside glass beyond the critical angle is totally reflected.
//! 4. `max_depth = 1` is pure ray casting: a perfect mirror is black.

use raycaster::geometry::Ray;
use raycaster::math::{Color, Vec3};
use raycaster::render::integrator::trace_primary;
use raycaster::render::{render, AovBuffer, Film, RenderOptions, TraceContext};
use raycaster::scene::Scene;
use std::path::Path;

// ---- helpers ----------------------------------------------------------------

/// Builds a scene from TOML text, panicking with the text on any error.
fn build(toml: &str) -> Scene {
    raycaster::formats::parse(toml.to_string(), Path::new("t.toml"))
        .and_then(|s| s.build())
        .unwrap_or_else(|e| panic!("{e:?}\n--- scene ---\n{toml}"))
}

/// A TOML array `[x, y, z]` that round-trips every f64 exactly.
fn v(p: [f64; 3]) -> String {
    format!("[{:?}, {:?}, {:?}]", p[0], p[1], p[2])
}

fn render_with_aov(scene: &Scene) -> (Film, AovBuffer) {
    let out = render(scene, RenderOptions { threads: 1, aov: true }, &|_, _| {}).expect("thread pool");
    (out.film, out.aov.expect("AOVs were asked for"))
}

fn render_film(scene: &Scene) -> Film {
    render_with_aov(scene).0
}

fn pixel(f: &Film, x: u32, y: u32) -> Color {
    f.pixels[(y * f.width + x) as usize]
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

// ---- 2. invisible object -----------------------------------------------------

fn invisible_scene(with_sphere: bool, shadows: bool, ior: f64) -> Scene {
    let sphere = if with_sphere {
        "[[objects]]\ntype = \"sphere\"\ncenter = [0.2, 1.0, 0.3]\nradius = 0.9\nmaterial = \"ghost\"\n"
    } else {
        ""
    };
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
         {sphere}"
    ))
}

#[test]
fn index_matched_transparent_sphere_is_invisible() {
    for shadows in [false, true] {
        let (with, aov) = render_with_aov(&invisible_scene(true, shadows, 1.0));
        let without = render_film(&invisible_scene(false, shadows, 1.0));
        let on_sphere = aov.samples.iter().filter(|s| s.object == 1).count();
        assert!(on_sphere > 100, "the sphere covers only {on_sphere} pixels");
        for (i, (a, b)) in with.pixels.iter().zip(&without.pixels).enumerate() {
            assert!(
                (*a - *b).abs().max_element() <= 1e-12,
                "shadows {shadows}, pixel {i}: {a} with the sphere, {b} without"
            );
        }
        // The same sphere with a real index of refraction is visible: the
        // comparison above can fail.
        let glass = render_film(&invisible_scene(true, shadows, 1.5));
        let differ = glass
            .pixels
            .iter()
            .zip(&without.pixels)
            .filter(|(a, b)| (**a - **b).abs().max_element() > 1e-3)
            .count();
        assert!(differ > 50, "a glass sphere changes only {differ} pixels");
    }
}

// ---- 3. glass slab: Snell's law and total internal reflection ---------------

/// The slab `-d ≤ z ≤ 0` (wide in x and y) of index `n`, a white diffuse
/// plane at `z = -depth` and a point light between them at `(xl, 0, -depth + h)`.
/// The plane's brightness, `cos` of the angle to the light, tells exactly
/// where a ray lands on it.
struct Slab {
    d: f64,
    n: f64,
    depth: f64,
    xl: f64,
    h: f64,
}

impl Slab {
    fn scene(&self, with_slab: bool) -> Scene {
        let slab = if with_slab {
            format!(
                "[[objects]]\ntype = \"box\"\nmin = [-50.0, -50.0, {:?}]\nmax = [50.0, 50.0, 0.0]\nmaterial = \"glass\"\n",
                -self.d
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
             [[objects]]\ntype = \"plane\"\npoint = [0.0, 0.0, {:?}]\nnormal = [0.0, 0.0, 1.0]\nmaterial = \"white\"\n\
             {slab}",
            self.n,
            v([self.xl, 0.0, -self.depth + self.h]),
            -self.depth
        ))
    }

    /// Brightness of the plane at `(x, 0, -depth)`.
    fn brightness(&self, x: f64) -> f64 {
        self.h / ((self.xl - x).powi(2) + self.h * self.h).sqrt()
    }
}

#[test]
fn glass_slab_displaces_rays_by_snells_law() {
    for (d, n) in [(0.7, 1.5), (0.35, 1.33), (1.2, 2.4)] {
        let slab = Slab {
            d,
            n,
            depth: 3.0,
            xl: 12.0,
            h: 1.5,
        };
        let (glass, air) = (slab.scene(true), slab.scene(false));
        for theta_deg in [0.0f64, 10.0, 35.0, 60.0, 75.0] {
            let theta = theta_deg.to_radians();
            let theta_t = (theta.sin() / n).asin();
            // A ray from (x0, 0, 1) at incidence θ, in the xz-plane.
            let (x0, z0) = (-3.0, 1.0);
            let origin = Vec3::new(x0, 0.0, z0);
            let dir = Vec3::new(theta.sin(), 0.0, -theta.cos());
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
