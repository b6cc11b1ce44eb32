//! Robustness of whole renders: no self-intersection acne at any scene
//! scale, clean shadows from grazing lights, rays from inside closed
//! surfaces always hit, images independent of the thread count, and no NaN
//! from a light placed on a surface.
//!
//! Expected colours are computed here from the documented Phong model and
//! our own ray–plane / ray–sphere intersections, never read back from a
//! previous render.

use raycaster::math::{Color, Vec3};
use raycaster::render::{render, AovBuffer, Film, RenderOptions};
use raycaster::scene::Scene;

mod common;

use common::{build, pixel, v};

// ---- helpers ----------------------------------------------------------------

fn vv(p: Vec3) -> String {
    v(p.to_array())
}

fn render_with_aov(scene: &Scene, threads: usize) -> (Film, AovBuffer) {
    let out = render(scene, RenderOptions { threads, aov: true }, &|_, _| {}).expect("thread pool");
    (out.film, out.aov.expect("AOVs were asked for"))
}

/// Whether two colours agree to `rel` relative (with a tiny absolute floor).
fn close(a: Color, b: Color, rel: f64) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() <= rel * a[i].abs().max(b[i].abs()) + 1e-13)
}

/// The pixel-centre camera ray of pixel (x, y) (the integrator's ray for
/// one sample per pixel).
fn camera_ray(scene: &Scene, x: u32, y: u32) -> (Vec3, Vec3) {
    let r = scene.camera.ray(x as f64 + 0.5, y as f64 + 0.5);
    (r.origin, r.dir)
}

/// Our own ray–sphere intersection: the nearest positive root, and how close
/// to the silhouette the ray passes (distance of the line from the centre
/// over the radius).
fn hit_sphere(o: Vec3, d: Vec3, c: Vec3, r: f64) -> Option<(Vec3, f64)> {
    let oc = o - c;
    let b = oc.dot(d);
    let f = oc - b * d;
    let graze = f.length() / r;
    if graze >= 1.0 {
        return None;
    }
    let t = -b - (r * r - f.length_squared()).sqrt();
    (t > 0.0).then(|| (o + t * d, graze))
}

/// Our own slab test: whether the ray `o + t·d`, t > 0, meets the box `[lo, hi]`.
fn slab(o: Vec3, d: Vec3, lo: Vec3, hi: Vec3) -> bool {
    let (a, b) = ((lo - o) / d, (hi - o) / d);
    let (t0, t1) = (a.min(b).max_element(), a.max(b).min_element());
    t0 <= t1 && t1 > 0.0
}

/// A light of the test scenes: unit direction towards it from `p`, and its
/// colour × intensity.
#[derive(Clone, Copy)]
enum TestLight {
    Point(Vec3, f64),
    Directional(Vec3, f64),
}

impl TestLight {
    fn toml(&self) -> String {
        match *self {
            TestLight::Point(p, i) => format!(
                "[[lights]]\ntype = \"point\"\nposition = {}\nintensity = {i:?}\n",
                vv(p)
            ),
            TestLight::Directional(d, i) => {
                format!(
                    "[[lights]]\ntype = \"directional\"\ndirection = {}\nintensity = {i:?}\n",
                    vv(d)
                )
            }
        }
    }

    fn direction_from(&self, p: Vec3) -> (Vec3, f64) {
        match *self {
            TestLight::Point(q, i) => ((q - p).normalize(), i),
            TestLight::Directional(d, i) => (-d.normalize(), i),
        }
    }
}

/// The Phong colour of an unshadowed, non-reflective point with unit normal
/// `n` (facing the viewer) seen along `d`: the scene-format contract.
#[allow(clippy::too_many_arguments)]
fn phong(
    p: Vec3,
    n: Vec3,
    d: Vec3,
    base: Color,
    (ambient, ka, kd, ks, shininess): (f64, f64, f64, f64, f64),
    lights: &[TestLight],
) -> Option<Color> {
    let mut c = ambient * ka * base;
    for l in lights {
        let (l, radiance) = l.direction_from(p);
        let n_dot_l = n.dot(l);
        if n_dot_l.abs() < 1e-6 {
            return None; // too close to the terminator to call
        }
        if n_dot_l < 0.0 {
            continue;
        }
        let mut term = kd * n_dot_l * base;
        if ks > 0.0 {
            let r_dot_v = (2.0 * n_dot_l * n - l).dot(-d);
            if r_dot_v > 0.0 {
                term += ks * r_dot_v.powf(shininess) * Color::ONE;
            }
        }
        c += radiance * term;
    }
    Some(c)
}

// ---- 5. the same picture at every scale ----------------------------------------

/// Where the unit-scale scene is placed: `p ↦ s · p + t`.
#[derive(Clone, Copy, Debug)]
struct Placement {
    s: f64,
    t: Vec3,
}

impl Placement {
    fn p(&self, p: [f64; 3]) -> Vec3 {
        self.s * Vec3::from_array(p) + self.t
    }
    fn unit(&self, p: Vec3) -> Vec3 {
        (p - self.t) / self.s
    }
}

const FLOOR: (f64, f64, f64, f64, f64) = (0.2, 1.0, 0.8, 0.0, 1.0);
const FLOOR_COLOR: [f64; 3] = [0.7, 0.7, 0.6];
const MATTE: (f64, f64, f64, f64, f64) = (0.2, 1.0, 0.7, 0.3, 20.0);
const MATTE_COLOR: [f64; 3] = [0.8, 0.25, 0.2];
const SPHERE: ([f64; 3], f64) = ([-1.2, 0.8, 0.0], 0.8);

fn lights_of(at: Placement, point_light: bool) -> Vec<TestLight> {
    let mut lights = vec![TestLight::Directional(Vec3::new(-0.3, -1.0, -0.4), 0.4)];
    if point_light {
        lights.push(TestLight::Point(at.p([3.0, 6.0, 5.0]), 0.7));
    }
    lights
}

/// A sphere on a plane, a box, a triangle, a polygon, a capped cylinder and
/// a rotated box, with reflective materials on some, shadows on.
fn scale_scene(at: Placement, point_light: bool) -> Scene {
    let p = |q: [f64; 3]| vv(at.p(q));
    let l = |x: f64| format!("{:?}", at.s * x);
    let lights: String = lights_of(at, point_light).iter().map(TestLight::toml).collect();
    // The rotated box: rotation about the origin commutes with the uniform
    // scale, so only its translation moves with the placement.
    let rotated_box = format!(
        "[[objects]]\ntype = \"box\"\nmin = {}\nmax = {}\nmaterial = \"shiny\"\n\
         transform = [{{ rotate = {{ axis = [0.0, 1.0, 0.0], degrees = 25.0 }} }}, {{ translate = {} }}]\n",
        vv(at.s * Vec3::new(-0.3, 0.0, -0.3)),
        vv(at.s * Vec3::new(0.3, 0.6, 0.3)),
        p([-2.6, 0.0, 0.8]),
    );
    build(&format!(
        "[camera]\neye = {}\nlook_at = {}\nup = [0.0, 1.0, 0.0]\nfov = 45.0\n\
         [image]\nwidth = 64\nheight = 64\nbackground = [0.05, 0.07, 0.1]\n\
         [render]\nambient = [0.2, 0.2, 0.2]\nshadows = true\nmax_depth = 4\n\
         [materials.floor]\ncolor = {}\nambient = 1.0\ndiffuse = 0.8\nspecular = 0.0\n\
         [materials.matte]\ncolor = {}\nambient = 1.0\ndiffuse = 0.7\nspecular = 0.3\nshininess = 20.0\n\
         [materials.shiny]\ncolor = [0.2, 0.5, 0.8]\nambient = 1.0\ndiffuse = 0.5\nspecular = 0.4\nshininess = 50.0\nreflect = 0.5\n\
         [materials.chrome]\ncolor = [0.9, 0.9, 0.9]\nambient = 0.2\ndiffuse = 0.1\nspecular = 0.8\nshininess = 100.0\nreflect = 0.8\n\
         {lights}\
         [[objects]]\ntype = \"plane\"\npoint = {}\nnormal = [0.0, 1.0, 0.0]\nmaterial = \"floor\"\n\
         [[objects]]\ntype = \"sphere\"\ncenter = {}\nradius = {}\nmaterial = \"matte\"\n\
         [[objects]]\ntype = \"box\"\nmin = {}\nmax = {}\nmaterial = \"shiny\"\n\
         [[objects]]\ntype = \"triangle\"\nvertices = [{}, {}, {}]\nmaterial = \"chrome\"\n\
         [[objects]]\ntype = \"polygon\"\nvertices = [{}, {}, {}, {}, {}, {}]\nmaterial = \"shiny\"\n\
         [[objects]]\ntype = \"cylinder\"\nbase = {}\napex = {}\nradius = {}\ncapped = true\nmaterial = \"chrome\"\n\
         {rotated_box}",
        p([0.0, 2.5, 6.5]),
        p([0.0, 0.6, 0.0]),
        v(FLOOR_COLOR),
        v(MATTE_COLOR),
        p([0.0, 0.0, 0.0]),
        p(SPHERE.0),
        l(SPHERE.1),
        p([0.4, 0.0, -0.9]),
        p([1.4, 1.0, 0.1]),
        p([-2.5, 0.0, -2.0]),
        p([-0.5, 0.0, -2.5]),
        p([-1.5, 1.8, -2.2]),
        p([0.3, 0.0, -2.0]),
        p([2.3, 0.0, -2.0]),
        p([2.3, 0.5, -2.0]),
        p([0.9, 0.5, -2.0]),
        p([0.9, 1.6, -2.0]),
        p([0.3, 1.6, -2.0]),
        p([2.2, 0.0, 0.8]),
        p([2.2, 1.2, 0.8]),
        l(0.4),
    ))
}

/// Checks the pixels whose colour we can predict exactly: the floor in
/// front of every object (z > 1.6 in unit coordinates: no object lies
/// between it and the camera or the lights, and the floor does not
/// reflect), and the matte sphere (unshadowed: nothing lies between it and
/// the lights). Any acne (a shadow ray hitting its own surface) would
/// darken some of these pixels. Returns the number of pixels checked on
/// the floor and on the sphere.
fn check_predictable_pixels(scene: &Scene, film: &Film, at: Placement, point_light: bool) -> (usize, usize) {
    let lights = lights_of(at, point_light);
    let (mut floor, mut sphere) = (0, 0);
    let floor_colour = Vec3::from_array(FLOOR_COLOR);
    for y in 0..film.height {
        for x in 0..film.width {
            let (o, d) = camera_ray(scene, x, y);
            let got = pixel(film, x, y);
            let (c, r) = (at.p(SPHERE.0), at.s * SPHERE.1);
            if let Some((p, graze)) = hit_sphere(o, d, c, r) {
                if graze > 0.999 {
                    continue;
                }
                let n = (p - c) / r;
                if let Some(expect) = phong(p, n, d, Vec3::from_array(MATTE_COLOR), MATTE, &lights) {
                    assert!(
                        close(got, expect, 1e-9),
                        "placement {at:?}: sphere pixel ({x}, {y}) is {got}, expected {expect}"
                    );
                    sphere += 1;
                }
                continue;
            }
            if d.y >= 0.0 {
                continue;
            }
            let t = (at.t.y - o.y) / d.y;
            let p = o + t * d;
            if at.unit(p).z <= 1.6 {
                continue;
            }
            let expect = phong(p, Vec3::Y, d, floor_colour, FLOOR, &lights).expect("lights well above the floor");
            assert!(
                close(got, expect, 1e-9),
                "placement {at:?}: floor pixel ({x}, {y}) is {got}, expected {expect}"
            );
            floor += 1;
        }
    }
    (floor, sphere)
}

fn scale_invariance(point_light: bool) {
    let unit = Placement { s: 1.0, t: Vec3::ZERO };
    let placements = [
        unit,
        Placement {
            s: 1e4,
            t: Vec3::new(1e6, -1e6, 1e6),
        },
        Placement { s: 1e-4, t: Vec3::ZERO },
    ];
    let mut films = Vec::new();
    for at in placements {
        let scene = scale_scene(at, point_light);
        let (film, aov) = render_with_aov(&scene, 0);
        // Every object is in the picture.
        for id in 0..7 {
            let n = aov.samples.iter().filter(|s| s.object == id).count();
            assert!(n >= 10, "placement {at:?}: object {id} covers only {n} pixels");
        }
        let (floor, sphere) = check_predictable_pixels(&scene, &film, at, point_light);
        assert!(
            floor > 500 && sphere > 150,
            "checked only {floor} floor and {sphere} sphere pixels"
        );
        films.push(film);
    }
    let reference = &films[0];
    for (at, film) in placements.iter().zip(&films).skip(1) {
        let differ = reference
            .pixels
            .iter()
            .zip(&film.pixels)
            .filter(|(a, b)| (**a - **b).abs().max_element() >= 1e-6)
            .count();
        // Silhouette, shadow and contact edges may fall on either side of a
        // pixel centre; nothing else may change by more than rounding.
        let allowed = reference.pixels.len() / 200;
        assert!(
            differ <= allowed,
            "placement {at:?}: {differ} of {} pixels differ from the unit-scale image (at most {allowed} may)",
            reference.pixels.len()
        );
    }
}

#[test]
fn same_image_at_every_scale_with_point_and_directional_light() {
    scale_invariance(true);
}

#[test]
fn same_image_at_every_scale_with_directional_light_and_flat_floor() {
    // With only a directional light the floor in front of the objects is
    // lit uniformly: `check_predictable_pixels` then asserts that all of it
    // has one colour.
    scale_invariance(false);
}

// ---- 6. grazing light -------------------------------------------------------------

/// A light at elevation `e` above the floor y = 0, towards +x (a
/// directional light, or a point light 10⁴ away), and a box 1 high and 2
/// wide (|z| ≤ 1) at 50 ≤ x ≤ 51: its shadow is a strip over the whole
/// picture (it is about 1 / tan e ≫ 50 long). Every floor pixel is either
/// exactly lit or exactly ambient, as our own shadow test says.
#[test]
fn grazing_light_gives_clean_light_and_shadow_at_every_offset() {
    for elevation_deg in [0.01f64, 0.001] {
        for point_light in [false, true] {
            for offset in [Vec3::ZERO, Vec3::new(1e6, -1e6, 1e6), Vec3::new(-3e4, 2e3, 7e5)] {
                grazing_floor(elevation_deg, point_light, offset);
            }
        }
    }
}

fn grazing_floor(elevation_deg: f64, point_light: bool, offset: Vec3) {
    let e = elevation_deg.to_radians();
    let towards = Vec3::new(e.cos(), e.sin(), 0.0);
    let light = if point_light {
        TestLight::Point(offset + 1e4 * towards, 1.0)
    } else {
        TestLight::Directional(-towards, 1.0)
    };
    let scene = build(&format!(
        "[camera]\neye = {}\nlook_at = {}\nfov = 60.0\n\
         [image]\nwidth = 48\nheight = 48\n\
         [render]\nambient = [0.2, 0.2, 0.2]\nshadows = true\n\
         [materials.floor]\ncolor = [0.5, 0.6, 0.7]\nambient = 1.0\ndiffuse = 1.0\n\
         {}\
         [[objects]]\ntype = \"plane\"\npoint = {}\nnormal = [0.0, 1.0, 0.0]\nmaterial = \"floor\"\n\
         [[objects]]\ntype = \"box\"\nmin = {}\nmax = {}\n",
        vv(offset + Vec3::new(0.0, 6.0, 3.0)),
        vv(offset),
        light.toml(),
        vv(offset),
        vv(offset + Vec3::new(50.0, 0.0, -1.0)),
        vv(offset + Vec3::new(51.0, 1.0, 1.0)),
    ));
    let (film, aov) = render_with_aov(&scene, 1);
    let base = Color::new(0.5, 0.6, 0.7);
    let shadow = 0.2 * base;
    let (mut n_lit, mut n_shadow) = (0, 0);
    for y in 0..film.height {
        for x in 0..film.width {
            let (o, d) = camera_ray(&scene, x, y);
            assert_eq!(
                aov.samples[(y * film.width + x) as usize].object,
                0,
                "every pixel sees the floor"
            );
            let p = o + (offset.y - o.y) / d.y * d;
            let (l, _) = light.direction_from(p);
            let (lo, hi) = (offset + Vec3::new(50.0, 0.0, -1.0), offset + Vec3::new(51.0, 1.0, 1.0));
            let margin = Vec3::splat(1e-6);
            let surely_blocked = slab(p, l, lo + margin, hi - margin);
            let maybe_blocked = slab(p, l, lo - margin, hi + margin);
            let z = (p.z - offset.z).abs();
            let got = pixel(&film, x, y);
            let what = format!(
                "elevation {elevation_deg}°, point light {point_light}, offset {offset}, pixel ({x}, {y}), z {z}"
            );
            if surely_blocked {
                assert!(
                    close(got, shadow, 1e-9),
                    "{what}: {got} in the shadow, expected {shadow}"
                );
                n_shadow += 1;
            } else if !maybe_blocked {
                let lit = (0.2 + l.y) * base;
                assert!(close(got, lit, 1e-9), "{what}: {got} in the light, expected {lit}");
                n_lit += 1;
            }
        }
    }
    assert!(
        n_lit > 300 && n_shadow > 300,
        "{n_lit} lit and {n_shadow} shadowed pixels"
    );
}

/// A tilted plane far from the origin under a light at ±0.01° from it:
/// every pixel is lit (or, from below, unlit) with one exact colour.
#[test]
fn grazing_light_on_a_tilted_plane_far_from_the_origin_has_no_speckle() {
    let n = Vec3::new(0.3, 1.0, 0.2).normalize();
    let t1 = n.cross(Vec3::Z).normalize();
    let t2 = n.cross(t1);
    for offset in [Vec3::ZERO, Vec3::new(1e5, -2e5, 3e4), Vec3::new(-1e7, 1e6, 1e7)] {
        for elevation_deg in [0.01f64, -0.01] {
            let e = elevation_deg.to_radians();
            let q = offset + Vec3::new(0.37, -0.2, 0.11);
            let to_light = e.cos() * t1 + e.sin() * n;
            let scene = build(&format!(
                "[camera]\neye = {}\nlook_at = {}\nup = {}\nfov = 60.0\n\
                 [image]\nwidth = 40\nheight = 40\n\
                 [render]\nambient = [0.2, 0.2, 0.2]\nshadows = true\n\
                 [materials.floor]\ncolor = [0.5, 0.6, 0.7]\nambient = 1.0\ndiffuse = 1.0\n\
                 [[lights]]\ntype = \"directional\"\ndirection = {}\n\
                 [[objects]]\ntype = \"plane\"\npoint = {}\nnormal = {}\nmaterial = \"floor\"\n",
                vv(q + 5.0 * n + 0.5 * t1),
                vv(q),
                vv(t2),
                vv(-to_light),
                vv(q),
                vv(n),
            ));
            let (film, aov) = render_with_aov(&scene, 1);
            assert!(aov.samples.iter().all(|s| s.object == 0), "every pixel sees the plane");
            let base = Color::new(0.5, 0.6, 0.7);
            let expect = (0.2 + e.sin().max(0.0)) * base;
            for (i, c) in film.pixels.iter().enumerate() {
                assert!(
                    close(*c, expect, 1e-9),
                    "offset {offset}, elevation {elevation_deg}°: pixel {i} is {c}, expected {expect}"
                );
            }
        }
    }
}

/// A sphere lit by a directional light from the side: every pixel on the
/// lit side up to the terminator gets its exact Lambert colour (no shadow
/// ray may hit the sphere it leaves), every pixel past it is ambient.
#[test]
fn sphere_terminator_is_clean_at_every_scale() {
    let to_light = Vec3::new(1.0, 0.2, 0.3).normalize();
    for (s, offset) in [
        (1.0, Vec3::ZERO),
        (1e4, Vec3::new(1e6, -1e6, 1e6)),
        (1e-4, Vec3::ZERO),
        (1e-3, Vec3::new(-1e3, 2e2, 5e2)),
    ] {
        let c = offset;
        let scene = build(&format!(
            "[camera]\neye = {}\nlook_at = {}\nfov = 40.0\n\
             [image]\nwidth = 48\nheight = 48\n\
             [render]\nambient = [0.2, 0.2, 0.2]\nshadows = true\n\
             [materials.m]\ncolor = [0.9, 0.5, 0.3]\nambient = 1.0\ndiffuse = 1.0\n\
             [[lights]]\ntype = \"directional\"\ndirection = {}\n\
             [[objects]]\ntype = \"sphere\"\ncenter = {}\nradius = {s:?}\nmaterial = \"m\"\n",
            vv(c + s * Vec3::new(0.0, 0.5, 3.2)),
            vv(c),
            vv(-to_light),
            vv(c),
        ));
        let (film, _) = render_with_aov(&scene, 1);
        let base = Color::new(0.9, 0.5, 0.3);
        let light = [TestLight::Directional(-to_light, 1.0)];
        let (mut lit, mut dark) = (0, 0);
        for y in 0..film.height {
            for x in 0..film.width {
                let (o, d) = camera_ray(&scene, x, y);
                let Some((p, graze)) = hit_sphere(o, d, c, s) else {
                    continue;
                };
                if graze > 0.999 {
                    continue;
                }
                let n = (p - c) / s;
                let Some(expect) = phong(p, n, d, base, (0.2, 1.0, 1.0, 0.0, 1.0), &light) else {
                    continue;
                };
                let got = pixel(&film, x, y);
                assert!(
                    close(got, expect, 1e-9),
                    "scale {s}, offset {offset}: pixel ({x}, {y}) with N·L = {} is {got}, expected {expect}",
                    n.dot(to_light)
                );
                if n.dot(to_light) > 0.0 {
                    lit += 1;
                } else {
                    dark += 1;
                }
            }
        }
        assert!(lit > 200 && dark > 100, "{lit} lit and {dark} dark sphere pixels");
    }
}

// ---- 7. rays from inside closed surfaces ---------------------------------------

/// Renders 16×16 views with a 150° field of view along ±x, ±y, ±z from
/// each eye and checks that every pixel-centre ray hits object 0.
fn every_ray_from_inside_hits(what: &str, object: &str, eyes: &[Vec3]) {
    let dirs = [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
    for &eye in eyes {
        for dir in dirs {
            let up = if dir.y != 0.0 { Vec3::Z } else { Vec3::Y };
            // look_at one unit of the eye's own size away, so that the view
            // direction keeps its precision far from the origin.
            let reach = eye.abs().max_element().max(1.0);
            let scene = build(&format!(
                "[camera]\neye = {}\nlook_at = {}\nup = {}\nfov = 150.0\n\
                 [image]\nwidth = 16\nheight = 16\n\
                 [render]\nshadows = true\n\
                 [[lights]]\ntype = \"point\"\nposition = {}\n\
                 {object}",
                vv(eye),
                vv(eye + reach * dir),
                vv(up),
                vv(eye),
            ));
            let (_, aov) = render_with_aov(&scene, 1);
            for (i, s) in aov.samples.iter().enumerate() {
                assert!(
                    s.object == 0 && s.depth.is_finite() && s.depth >= 0.0,
                    "{what}: from {eye} looking along {dir}, pixel {i} missed ({s:?})"
                );
            }
        }
    }
}

#[test]
fn rays_from_inside_a_sphere_always_hit() {
    let unit = "[[objects]]\ntype = \"sphere\"\ncenter = [0.0, 0.0, 0.0]\nradius = 1.0\n";
    every_ray_from_inside_hits(
        "unit sphere",
        unit,
        &[
            Vec3::ZERO,
            Vec3::new(0.3, -0.2, 0.1),
            Vec3::new(0.999, 0.0, 0.0),
            Vec3::new(0.0, -0.999999, 0.0),
            Vec3::new(0.57, 0.57, -0.57),
        ],
    );
    let c = Vec3::new(1e6, -1e6, 1e6);
    every_ray_from_inside_hits(
        "small sphere far away",
        &format!("[[objects]]\ntype = \"sphere\"\ncenter = {}\nradius = 1e-3\n", vv(c)),
        &[c, c + Vec3::new(9e-4, 0.0, 0.0), c + Vec3::new(-3e-4, 5e-4, 2e-4)],
    );
    every_ray_from_inside_hits(
        "tiny sphere",
        "[[objects]]\ntype = \"sphere\"\ncenter = [0.0, 0.0, 0.0]\nradius = 1e-6\n",
        &[Vec3::new(5e-7, 0.0, 0.0), Vec3::new(-1e-7, 2e-7, -3e-7)],
    );
    every_ray_from_inside_hits(
        "ellipsoid",
        "[[objects]]\ntype = \"ellipsoid\"\ncenter = [1.0, 2.0, 3.0]\nradii = [2.0, 0.5, 1.0]\n",
        &[
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::new(2.9, 2.1, 3.1),
            Vec3::new(1.3, 2.3, 2.6),
        ],
    );
}

#[test]
fn rays_from_inside_a_box_always_hit() {
    every_ray_from_inside_hits(
        "box",
        "[[objects]]\ntype = \"box\"\nmin = [-1.0, -2.0, -0.5]\nmax = [1.0, 2.0, 0.5]\n",
        &[
            Vec3::ZERO,
            Vec3::new(0.999, 1.999, 0.499),
            Vec3::new(-0.99999, 0.0, 0.0),
            Vec3::new(0.3, -1.7, -0.2),
        ],
    );
    let c = Vec3::new(-2e6, 3e5, 1e6);
    every_ray_from_inside_hits(
        "box far away",
        &format!(
            "[[objects]]\ntype = \"box\"\nmin = {}\nmax = {}\n",
            vv(c - Vec3::splat(0.5)),
            vv(c + Vec3::new(0.5, 1.0, 2.0))
        ),
        &[c, c + Vec3::new(0.49, 0.99, 1.99)],
    );
    every_ray_from_inside_hits(
        "rotated, scaled box",
        "[[objects]]\ntype = \"box\"\nmin = [-1.0, -1.0, -1.0]\nmax = [1.0, 1.0, 1.0]\n\
         transform = [{ scale = [2.0, 1.0, 0.5] }, { rotate = { axis = [1.0, 1.0, 0.0], degrees = 33.0 } }, \
         { translate = [10.0, 20.0, 30.0] }]\n",
        &[Vec3::new(10.0, 20.0, 30.0), Vec3::new(10.2, 20.1, 30.05)],
    );
}

#[test]
fn rays_from_inside_a_capped_cylinder_or_cone_always_hit() {
    every_ray_from_inside_hits(
        "upright cylinder",
        "[[objects]]\ntype = \"cylinder\"\nbase = [0.0, 0.0, 0.0]\napex = [0.0, 2.0, 0.0]\nradius = 0.5\ncapped = true\n",
        &[
            Vec3::new(0.1, 1.0, -0.2),
            Vec3::new(0.0, 0.001, 0.0),
            Vec3::new(0.499, 1.0, 0.0),
            Vec3::new(0.0, 1.999, 0.0),
        ],
    );
    every_ray_from_inside_hits(
        "tilted cylinder",
        "[[objects]]\ntype = \"cylinder\"\nbase = [1.0, 2.0, 3.0]\napex = [2.0, 4.0, 1.0]\nradius = 0.3\ncapped = true\n",
        &[Vec3::new(1.5, 3.0, 2.0), Vec3::new(1.1, 2.2, 2.8)],
    );
    let b = Vec3::new(1e6, 1e6, -1e6);
    every_ray_from_inside_hits(
        "cylinder far away",
        &format!(
            "[[objects]]\ntype = \"cylinder\"\nbase = {}\napex = {}\nradius = 10.0\ncapped = true\n",
            vv(b),
            vv(b + Vec3::new(0.0, 1e3, 0.0))
        ),
        &[b + Vec3::new(0.0, 500.0, 0.0), b + Vec3::new(9.9, 1.0, 0.0)],
    );
    every_ray_from_inside_hits(
        "capped cone",
        "[[objects]]\ntype = \"cone\"\nbase = [0.0, 0.0, 0.0]\nbase_radius = 1.0\napex = [0.0, 1.5, 0.0]\n\
         apex_radius = 0.3\ncapped = true\n",
        &[
            Vec3::new(0.1, 0.5, 0.0),
            Vec3::new(0.0, 1.49, 0.0),
            Vec3::new(0.0, 0.001, 0.9),
        ],
    );
}

// ---- 8. determinism ---------------------------------------------------------------

fn showcase_small() -> Scene {
    let mut loaded = raycaster::formats::showcase();
    loaded.description.image.width = 96;
    loaded.description.image.height = 60;
    loaded.description.image.samples = 2;
    Scene::build(&loaded.description).expect("the showcase builds")
}

fn bits(f: &Film) -> Vec<[u64; 3]> {
    f.pixels
        .iter()
        .map(|c| [c.x.to_bits(), c.y.to_bits(), c.z.to_bits()])
        .collect()
}

#[test]
fn showcase_is_bit_identical_for_any_thread_count_and_run() {
    let scene = showcase_small();
    let one = render(&scene, RenderOptions { threads: 1, aov: true }, &|_, _| {}).unwrap();
    let two = render(&scene, RenderOptions { threads: 2, aov: true }, &|_, _| {}).unwrap();
    let again = render(&scene, RenderOptions { threads: 2, aov: true }, &|_, _| {}).unwrap();
    let all = render(&scene, RenderOptions { threads: 0, aov: false }, &|_, _| {}).unwrap();
    assert_eq!((one.film.width, one.film.height), (96, 60));
    let reference = bits(&one.film);
    // Not a blank image: the test can fail.
    let distinct: std::collections::HashSet<_> = reference.iter().collect();
    assert!(distinct.len() > 1000, "only {} distinct colours", distinct.len());
    assert!(reference == bits(&two.film), "1 and 2 threads differ");
    assert!(reference == bits(&again.film), "two runs with 2 threads differ");
    assert!(reference == bits(&all.film), "1 thread and all cores differ");
    assert_eq!(one.aov, two.aov);
    assert_eq!(one.rays, two.rays);
}

/// A grid of small spheres over a floor, more than the BVH builds in
/// parallel, so that the parallel build path runs.
fn many_spheres_scene() -> String {
    let mut toml = String::from(
        "[camera]\neye = [0.0, 30.0, 60.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 50.0\n\
         [image]\nwidth = 80\nheight = 48\n\
         [render]\nambient = [0.1, 0.1, 0.1]\nshadows = true\n\
         [materials.m]\ncolor = [0.8, 0.5, 0.3]\ndiffuse = 0.8\nspecular = 0.3\nreflect = 0.3\n\
         [[lights]]\ntype = \"point\"\nposition = [10.0, 40.0, 20.0]\n\
         [[objects]]\ntype = \"plane\"\npoint = [0.0, -1.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\n",
    );
    let n = 72;
    for i in 0..n {
        for j in 0..n {
            let (x, z) = (i as f64 - n as f64 / 2.0, j as f64 - n as f64 / 2.0);
            // Uneven heights and radii, so that the SAH has real choices.
            let y = ((i * 7 + j * 13) % 11) as f64 * 0.1;
            let r = 0.2 + ((i * 3 + j * 5) % 7) as f64 * 0.04;
            toml.push_str(&format!(
                "[[objects]]\ntype = \"sphere\"\ncenter = {}\nradius = {r:?}\nmaterial = \"m\"\n",
                v([x, y, z])
            ));
        }
    }
    assert!(n * n > raycaster::accel::bvh::PARALLEL_BUILD);
    toml
}

/// Builds and renders `toml` inside a pool of `threads` threads, as the
/// command line does for `--threads`: the render asks for the current pool.
fn build_and_render_in_pool(toml: &str, threads: usize) -> (Scene, raycaster::render::RenderOutput) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let scene = build(toml);
        let out = render(&scene, RenderOptions { threads: 0, aov: true }, &|_, _| {}).unwrap();
        (scene, out)
    })
}

#[test]
fn big_scene_builds_the_same_tree_and_image_in_pools_of_one_and_two_threads() {
    let toml = many_spheres_scene();
    let (one, one_out) = build_and_render_in_pool(&toml, 1);
    let (two, two_out) = build_and_render_in_pool(&toml, 2);
    // Each build ran in its own pool, not in the global one.
    assert_eq!(one.build_threads(), 1);
    assert_eq!(two.build_threads(), 2);
    assert_eq!(one.surface_count(), 72 * 72 + 1);
    assert_eq!(one.bvh_node_count(), two.bvh_node_count());
    assert_eq!(one.bounds(), two.bounds());
    let reference = bits(&one_out.film);
    let distinct: std::collections::HashSet<_> = reference.iter().collect();
    assert!(distinct.len() > 500, "only {} distinct colours", distinct.len());
    assert!(reference == bits(&two_out.film), "1 and 2 threads differ");
    assert_eq!(one_out.aov, two_out.aov);
    assert_eq!(one_out.rays, two_out.rays);
    // And a render with its own pool, from the tree built on 2 threads.
    let own = render(&two, RenderOptions { threads: 1, aov: false }, &|_, _| {}).unwrap();
    assert!(
        reference == bits(&own.film),
        "a 1-thread render of the 2-thread tree differs"
    );
}

/// `threads: 0` renders in the installed pool (no second pool of all
/// cores); any other count in a pool of that many threads. Asked for 1 and
/// 3 threads, so that a render that ignored the pool (and used every core)
/// fails on any machine.
#[test]
fn render_with_zero_threads_uses_the_installed_pool() {
    let scene = showcase_small();
    let widest = |options: RenderOptions| {
        let seen = std::sync::atomic::AtomicUsize::new(0);
        render(&scene, options, &|_, _| {
            seen.fetch_max(rayon::current_num_threads(), std::sync::atomic::Ordering::Relaxed);
        })
        .unwrap();
        seen.into_inner()
    };
    for n in [1, 3] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
        let current = RenderOptions { threads: 0, aov: false };
        assert_eq!(pool.install(|| widest(current)), n, "installed pool of {n}");
        let own = RenderOptions { threads: n, aov: false };
        assert_eq!(widest(own), n, "own pool of {n}");
    }
}

// ---- degenerate light placement ------------------------------------------------

/// A point light lying exactly on a surface, at the very point a camera
/// ray hits: the light is in the surface's plane, so it adds nothing there
/// (as at every other point of the plane, where N·L = 0), and above all
/// the pixel must not become NaN.
#[test]

fn point_light_on_the_hit_point_gives_no_nan() {
    let scene = build(
        "[camera]\neye = [0.0, 5.0, 0.0]\nlook_at = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, -1.0]\n\
         [image]\nwidth = 3\nheight = 3\n\
         [render]\nambient = [0.5, 0.5, 0.5]\nshadows = true\n\
         [materials.m]\ncolor = [0.4, 0.6, 0.8]\nambient = 1.0\ndiffuse = 1.0\nspecular = 0.5\n\
         [[lights]]\ntype = \"point\"\nposition = [0.0, 0.0, 0.0]\n\
         [[objects]]\ntype = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\nmaterial = \"m\"\n",
    );
    // The centre pixel's ray is exactly (0, −1, 0): it hits the light's position.
    let (o, d) = camera_ray(&scene, 1, 1);
    assert_eq!((o + 5.0 * d), Vec3::ZERO);
    let (film, _) = render_with_aov(&scene, 1);
    let ambient = 0.5 * Color::new(0.4, 0.6, 0.8);
    for (i, c) in film.pixels.iter().enumerate() {
        assert!(c.is_finite(), "pixel {i} is {c}");
        assert!(close(*c, ambient, 1e-12), "pixel {i} is {c}, expected {ambient}");
    }
}
