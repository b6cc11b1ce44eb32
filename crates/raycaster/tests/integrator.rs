//! The integrator's guarantees under any scene: a bounded ray tree, shading
//! normals on the geometric normal's side, nested media, and pixel averages
//! that are unbiased for every sample count. Expected values are derived
//! from geometry, never read back from a previous render.

use raycaster::geometry::Ray;
use raycaster::math::{Color, Vec3};
use raycaster::render::integrator::{trace_primary, MAX_SECONDARY_RAYS, MIN_PATH_WEIGHT};
use raycaster::render::{render, Film, RenderOptions, RenderOutput, TraceContext};
use raycaster::scene::Scene;

mod common;

use common::{build, pixel, v};

fn render_all(scene: &Scene) -> RenderOutput {
    render(scene, RenderOptions { threads: 0, aov: false }, &|_, _| {}).expect("thread pool")
}

fn render_film(scene: &Scene) -> Film {
    render_all(scene).film
}

/// What the ray sees, and the rays it took.
fn see(scene: &Scene, origin: Vec3, dir: Vec3) -> (Color, TraceContext) {
    let ray = Ray::new(origin, dir.normalize());
    let mut ctx = TraceContext::new(scene);
    let c = trace_primary(scene, &ray, &mut ctx).0;
    (c, ctx)
}

// ---- 1. the ray tree is bounded ---------------------------------------------

/// The reviewer's scene: two touching spheres inside a box, everything
/// half mirror and half glass, max_depth 64. Every hit spawns two rays, so
/// the full tree has 2^63 leaves; it used to run for minutes. Now each
/// camera ray stays within its budget and the whole image is quick.
#[test]
fn ray_tree_of_half_mirror_half_glass_is_bounded() {
    let scene = build(
        "[camera]\neye = [0.0, 0.5, 2.5]\nlook_at = [0.0, 0.0, 0.0]\nfov = 60.0\n\
         [image]\nwidth = 64\nheight = 64\n\
         [render]\nmax_depth = 64\n\
         [materials.glassy]\ncolor = [0.8, 0.7, 0.6]\nambient = 0.1\ndiffuse = 0.3\nreflect = 0.5\ntransmit = 0.5\nior = 1.5\n\
         [[lights]]\ntype = \"point\"\nposition = [1.0, 2.0, 2.0]\n\
         [[objects]]\ntype = \"box\"\nmin = [-3.0, -3.0, -3.0]\nmax = [3.0, 3.0, 3.0]\nmaterial = \"glassy\"\n\
         [[objects]]\ntype = \"sphere\"\ncenter = [-0.5, 0.0, 0.0]\nradius = 0.5\nmaterial = \"glassy\"\n\
         [[objects]]\ntype = \"sphere\"\ncenter = [0.5, 0.0, 0.0]\nradius = 0.5\nmaterial = \"glassy\"\n",
    );
    let out = render_all(&scene);
    let per_camera_ray = out.rays.secondary as f64 / out.rays.primary as f64;
    assert_eq!(out.rays.primary, 64 * 64);
    assert!(
        out.rays.secondary <= out.rays.primary * MAX_SECONDARY_RAYS as u64,
        "{per_camera_ray} secondary rays per camera ray, budget {MAX_SECONDARY_RAYS}"
    );
    // The tree really is wide: the budget, not the scene, stopped it.
    assert!(
        per_camera_ray > 100.0,
        "only {per_camera_ray} secondary rays per camera ray"
    );
    assert!(out.film.pixels.iter().all(|c| c.is_finite() && c.min_element() >= 0.0));
}

/// Two facing half mirrors: the ray bounces until its weight 0.5^k falls
/// below MIN_PATH_WEIGHT, not 63 times, and what the cut drops is less than
/// the cut-off weight times the colour.
#[test]
fn branches_below_the_weight_cut_off_are_not_traced() {
    let scene = build(
        "[camera]\neye = [0.0, 0.0, 0.0]\nlook_at = [0.0, 0.0, -1.0]\n\
         [image]\nbackground = [0.0, 0.0, 0.0]\n\
         [render]\nambient = [1.0, 1.0, 1.0]\nmax_depth = 64\n\
         [materials.half]\ncolor = [0.5, 0.25, 1.0]\nambient = 1.0\ndiffuse = 0.0\nreflect = 0.5\n\
         [[objects]]\ntype = \"plane\"\npoint = [0.0, 0.0, -1.0]\nnormal = [0.0, 0.0, 1.0]\nmaterial = \"half\"\n\
         [[objects]]\ntype = \"plane\"\npoint = [0.0, 0.0, 1.0]\nnormal = [0.0, 0.0, -1.0]\nmaterial = \"half\"\n",
    );
    let (seen, ctx) = see(&scene, Vec3::ZERO, -Vec3::Z);
    // Bounce k carries weight 0.5^k: traced while 0.5^k ≥ MIN_PATH_WEIGHT.
    let bounces = (1.0 / MIN_PATH_WEIGHT).log2().floor() as u64;
    assert_eq!(ctx.counts.secondary, bounces);
    let color = Color::new(0.5, 0.25, 1.0);
    let traced = (2.0 - 0.5f64.powi(bounces as i32)) * color;
    let infinite = 2.0 * color;
    assert!((seen - traced).abs().max_element() < 1e-12, "{seen} vs {traced}");
    assert!((infinite - seen).max_element() <= 2.0 * MIN_PATH_WEIGHT);
}

// ---- 2. shading normals join the geometric normal's side --------------------

/// A smooth triangle in z = 0 (front +z) seen from its front at a grazing
/// angle; its vertex normals lean away from the viewer but towards the
/// light. It is lit with the Lambert term of the interpolated normal, not
/// shaded ambient-only.
#[test]
fn grazing_smooth_triangle_is_lit_by_its_shading_normal() {
    let n = Vec3::new(0.5, 0.0, 1.0);
    let light = Vec3::new(10.0, 0.0, 3.0);
    let scene = build(&format!(
        "[camera]\neye = [-5.0, 0.0, 0.3]\nlook_at = [0.0, 0.0, 0.0]\n\
         [render]\nambient = [0.1, 0.1, 0.1]\n\
         [materials.m]\ncolor = [1.0, 1.0, 1.0]\nambient = 1.0\ndiffuse = 1.0\n\
         [[lights]]\ntype = \"point\"\nposition = {}\n\
         [[objects]]\ntype = \"triangle\"\nvertices = [[-2.0, -2.0, 0.0], [2.0, -2.0, 0.0], [0.0, 2.0, 0.0]]\n\
         normals = [{n}, {n}, {n}]\nmaterial = \"m\"\n",
        v(light.to_array()),
        n = v(n.to_array()),
    ));
    let eye = Vec3::new(-5.0, 0.0, 0.3);
    let target = Vec3::new(0.1, 0.2, 0.0);
    let d = (target - eye).normalize();
    assert!(n.dot(d) > 0.0, "the shading normal leans away from the viewer");
    let (seen, _) = see(&scene, eye, d);
    let l = (light - target).normalize();
    let expect = 0.1 + n.normalize().dot(l);
    for c in 0..3 {
        assert!((seen[c] - expect).abs() < 1e-9, "{seen}, expected {expect}");
    }
}

// ---- 3. nested media ----------------------------------------------------------

/// A glass sphere over a checkered floor, with or without a concentric
/// sphere inside it (material `inner`).
fn glass_in_glass(inner: Option<f64>) -> Scene {
    let inner = inner.map_or(String::new(), |ior| {
        format!(
            "[materials.inner]\nambient = 0.0\ndiffuse = 0.0\nspecular = 0.0\ntransmit = 1.0\nior = {ior:?}\n\
             [[objects]]\ntype = \"sphere\"\ncenter = [0.1, 1.0, 0.2]\nradius = 0.55\nmaterial = \"{}\"\n",
            if ior == 1.5 { "glass" } else { "inner" }
        )
    });
    build(&format!(
        "[camera]\neye = [0.3, 2.2, 4.5]\nlook_at = [0.1, 0.9, 0.0]\nfov = 40.0\n\
         [image]\nwidth = 40\nheight = 32\nbackground = [0.3, 0.4, 0.6]\n\
         [render]\nambient = [0.2, 0.2, 0.2]\nshadows = true\nmax_depth = 10\n\
         [materials.floor]\nambient = 1.0\ndiffuse = 0.7\n\
         texture = {{ checker = {{ even = [0.9, 0.9, 0.85], odd = [0.1, 0.2, 0.5], scale = 3.0 }} }}\n\
         [materials.glass]\nambient = 0.0\ndiffuse = 0.0\nspecular = 0.0\ntransmit = 1.0\nior = 1.5\n\
         [[lights]]\ntype = \"point\"\nposition = [2.0, 5.0, 3.0]\n\
         [[objects]]\ntype = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\nmaterial = \"floor\"\n\
         [[objects]]\ntype = \"sphere\"\ncenter = [0.1, 1.0, 0.2]\nradius = 0.9\nmaterial = \"glass\"\n\
         {inner}"
    ))
}

#[test]
fn glass_inside_the_same_glass_is_invisible() {
    let alone = render_film(&glass_in_glass(None));
    let nested = render_film(&glass_in_glass(Some(1.5)));
    for (i, (a, b)) in nested.pixels.iter().zip(&alone.pixels).enumerate() {
        assert!(
            (*a - *b).abs().max_element() <= 1e-12,
            "pixel {i}: {a} nested, {b} alone"
        );
    }
    // A core of another index is visible: the comparison above can fail.
    let other = render_film(&glass_in_glass(Some(1.2)));
    let differ = other
        .pixels
        .iter()
        .zip(&alone.pixels)
        .filter(|(a, b)| (**a - **b).abs().max_element() > 1e-3)
        .count();
    assert!(differ > 30, "a core of index 1.2 changes only {differ} pixels");
}

/// Water (1.33) in a glass (1.5): wide slabs, glass for −2 ≤ z ≤ 0 with
/// water for −1.5 ≤ z ≤ −0.5 inside it. A ray at 40° bends by 1/1.5 into
/// the glass, by 1.5/1.33 into the water, back by 1.33/1.5 and 1.5; a tiny
/// target exactly where that path leads is hit, the same target three radii
/// aside is missed.
#[test]
fn water_in_glass_bends_by_the_ratio_of_their_indices() {
    let r = 1e-6;
    let theta0 = 40f64.to_radians();
    let sin_in = |n: f64| theta0.sin() / n;
    let tan = |s: f64| s / (1.0 - s * s).sqrt();
    let (tan_glass, tan_water) = (tan(sin_in(1.5)), tan(sin_in(1.33)));
    let dir = Vec3::new(theta0.sin(), 0.0, -theta0.cos());
    let exit_x = theta0.tan() + 0.5 * tan_glass + 1.0 * tan_water + 0.5 * tan_glass;
    let target = Vec3::new(exit_x, 0.0, -2.0) + 1.5 * dir;
    // Where it would land if the water were bent against air (1/1.33).
    let tan_wrong = tan(sin_in(1.5) / 1.33);
    let wrong_x = theta0.tan() + tan_glass + tan_wrong;
    let wrong = Vec3::new(wrong_x, 0.0, -2.0) + 1.5 * dir;
    let scene = |c: Vec3| {
        build(&format!(
            "[camera]\neye = [0.0, 0.0, 5.0]\nlook_at = [0.0, 0.0, 0.0]\n\
             [image]\nbackground = [0.0, 0.0, 0.0]\n\
             [render]\nambient = [1.0, 1.0, 1.0]\nmax_depth = 8\n\
             [materials.glass]\nambient = 0.0\ndiffuse = 0.0\ntransmit = 1.0\nior = 1.5\n\
             [materials.water]\nambient = 0.0\ndiffuse = 0.0\ntransmit = 1.0\nior = 1.33\n\
             [materials.target]\ncolor = [1.0, 0.0, 0.0]\nambient = 1.0\ndiffuse = 0.0\n\
             [[objects]]\ntype = \"box\"\nmin = [-50.0, -50.0, -2.0]\nmax = [50.0, 50.0, 0.0]\nmaterial = \"glass\"\n\
             [[objects]]\ntype = \"box\"\nmin = [-40.0, -40.0, -1.5]\nmax = [40.0, 40.0, -0.5]\nmaterial = \"water\"\n\
             [[objects]]\ntype = \"sphere\"\ncenter = {}\nradius = {r:?}\nmaterial = \"target\"\n",
            v(c.to_array())
        ))
    };
    let origin = Vec3::new(0.0, 0.0, 1.0);
    let red = Color::new(1.0, 0.0, 0.0);
    assert_eq!(
        see(&scene(target), origin, dir).0,
        red,
        "target on the nested Snell path"
    );
    let side = Vec3::new(theta0.cos(), 0.0, theta0.sin());
    for off in [3.0 * r * side, -3.0 * r * side, 3.0 * r * Vec3::Y] {
        assert_eq!(see(&scene(target + off), origin, dir).0, Color::ZERO, "offset {off}");
    }
    assert!((wrong - target).length() > 1e-3);
    assert_eq!(
        see(&scene(wrong), origin, dir).0,
        Color::ZERO,
        "water bent as if in air"
    );
}

// ---- 5. unbiased pixel averages ---------------------------------------------

/// A white half-plane whose edge runs through the middle of pixel column 4
/// covers half of every pixel of that column, so the column's mean is 1/2
/// for every sample count. (One sample is the pixel-centre ray, which sits
/// on the edge itself, so counts from 2 are checked.)
#[test]
fn an_edge_through_the_pixel_middle_averages_one_half_for_every_sample_count() {
    let (width, height, column) = (8u32, 1024u32, 4u32);
    let camera = |n: u32| {
        format!(
            "[camera]\neye = [0.0, 0.0, 10.0]\nlook_at = [0.0, 0.0, 0.0]\nfov = 60.0\n\
             [image]\nwidth = {width}\nheight = {height}\nsamples = {n}\nbackground = [0.0, 0.0, 0.0]\n\
             [render]\nambient = [1.0, 1.0, 1.0]\n"
        )
    };
    // Where the middle of the column meets the plane z = 0.
    let probe = build(&camera(1));
    let ray = probe.camera.ray(column as f64 + 0.5, height as f64 / 2.0);
    let edge_x = ray.origin.x - ray.origin.z / ray.dir.z * ray.dir.x;
    for n in 2..=16u32 {
        let scene = build(&format!(
            "{}\
             [materials.white]\ncolor = [1.0, 1.0, 1.0]\nambient = 1.0\ndiffuse = 0.0\n\
             [[objects]]\ntype = \"polygon\"\nmaterial = \"white\"\n\
             vertices = [[-1000.0, -1000.0, 0.0], [{e:?}, -1000.0, 0.0], [{e:?}, 1000.0, 0.0], [-1000.0, 1000.0, 0.0]]\n",
            camera(n),
            e = edge_x
        ));
        let film = render_film(&scene);
        let mean = (0..height).map(|y| pixel(&film, column, y).x).sum::<f64>() / height as f64;
        // Samples come in pairs split between the halves; an odd count adds
        // one uniform sample, so the mean has standard deviation
        // 0.5 / (n √height): allow four of them.
        let tolerance = 4.0 * 0.5 / (n as f64 * (height as f64).sqrt()) + 1e-12;
        assert!((mean - 0.5).abs() <= tolerance, "n {n}: column mean {mean}");
        // Columns left and right of it are fully covered and empty.
        assert_eq!(pixel(&film, column - 1, height / 2), Color::ONE);
        assert_eq!(pixel(&film, column + 1, height / 2), Color::ZERO);
    }
}

// ---- review fixes -----------------------------------------------------------

/// A half-mirror, half-clear pane: its refracted branch runs into a box of
/// half-mirror, half-glass spheres whose ray tree alone would spend the
/// whole budget; its mirror branch sees a red wall. The budget is shared by
/// weight, so the mirror branch is still traced: red is at least the 0.5
/// it brings (light from the box that reaches the wall adds more), at any
/// max_depth.
#[test]
fn a_deep_branch_does_not_starve_its_sibling() {
    for depth in [4, 20, 64] {
        let scene = build(&format!(
            "[camera]\neye = [0.0, 0.0, 5.0]\nlook_at = [0.0, 0.0, 0.0]\n\
             [image]\nbackground = [0.0, 0.0, 0.0]\n[render]\nambient = [1.0, 1.0, 1.0]\nmax_depth = {depth}\n\
             [materials.pane]\nambient = 0.0\ndiffuse = 0.0\nreflect = 0.5\ntransmit = 0.5\nior = 1.0\n\
             [materials.red]\ncolor = [1.0, 0.0, 0.0]\nambient = 1.0\ndiffuse = 0.0\n\
             [materials.glassy]\ncolor = [0.0, 0.3, 0.8]\nambient = 0.1\ndiffuse = 0.0\nreflect = 0.5\ntransmit = 0.5\nior = 1.5\n\
             [[objects]]\ntype = \"triangle\"\nvertices = [[-5.0, -5.0, 0.0], [5.0, -5.0, 0.0], [0.0, 5.0, 0.0]]\nmaterial = \"pane\"\n\
             [[objects]]\ntype = \"plane\"\npoint = [0.0, 0.0, 10.0]\nnormal = [0.0, 0.0, -1.0]\nmaterial = \"red\"\n\
             [[objects]]\ntype = \"box\"\nmin = [-3.0, -3.0, -7.0]\nmax = [3.0, 3.0, -1.0]\nmaterial = \"glassy\"\n\
             [[objects]]\ntype = \"sphere\"\ncenter = [-0.5, 0.1, -4.0]\nradius = 0.5\nmaterial = \"glassy\"\n\
             [[objects]]\ntype = \"sphere\"\ncenter = [0.5, 0.1, -4.0]\nradius = 0.5\nmaterial = \"glassy\"\n"
        ));
        let (c, ctx) = see(&scene, Vec3::new(0.01, 0.02, 5.0), -Vec3::Z);
        assert!(
            c.x >= 0.5 - 1e-12,
            "max_depth {depth}: red {} ({} secondary rays)",
            c.x,
            ctx.counts.secondary
        );
    }
}

/// A clear sheet (one triangle, index 1.5) in front of a glass sphere of the
/// same index, crossed at normal incidence: the sheet bends nothing and
/// must not leave the ray "inside glass" (which made the sphere vanish).
#[test]
fn a_clear_sheet_in_front_of_glass_changes_nothing_at_normal_incidence() {
    let scene = |pane: bool| {
        let pane = if pane {
            "[[objects]]\ntype = \"triangle\"\nvertices = [[-5.0, -5.0, 2.0], [5.0, -5.0, 2.0], [0.0, 5.0, 2.0]]\nmaterial = \"glass\"\n"
        } else {
            ""
        };
        build(&format!(
            "[camera]\neye = [0.0, 0.0, 5.0]\nlook_at = [0.0, 0.0, 0.0]\n\
             [image]\nbackground = [0.0, 0.0, 0.0]\n[render]\nambient = [1.0, 1.0, 1.0]\nmax_depth = 8\n\
             [materials.glass]\nambient = 0.0\ndiffuse = 0.0\ntransmit = 1.0\nior = 1.5\n\
             [materials.target]\ncolor = [1.0, 0.0, 0.0]\nambient = 1.0\ndiffuse = 0.0\n\
             [[objects]]\ntype = \"sphere\"\ncenter = [0.0, 0.0, 0.0]\nradius = 1.0\nmaterial = \"glass\"\n\
             [[objects]]\ntype = \"sphere\"\ncenter = [0.0, 0.0, -1.6]\nradius = 0.3\nmaterial = \"target\"\n{pane}"
        ))
    };
    let (with, without) = (scene(true), scene(false));
    let mut seen_red = 0;
    for k in 0..20 {
        let o = Vec3::new(-0.9 + 0.09 * k as f64, 0.05, 4.0);
        let (a, b) = (see(&with, o, -Vec3::Z).0, see(&without, o, -Vec3::Z).0);
        assert!(
            (a - b).abs().max_element() < 1e-12,
            "ray {k}: {a} with the sheet, {b} without"
        );
        seen_red += usize::from(b.x > 0.5);
    }
    // The sphere lens does focus some rays onto the target: the check bites.
    assert!(seen_red > 0 && seen_red < 20, "{seen_red}");
}

fn cube_obj() -> String {
    format!("{}/tests/data/meshes/cube.obj", env!("CARGO_MANIFEST_DIR"))
}

/// cube.obj: red opaque sides, glass caps (`Tr 0.75`, so transmit 0.75) at
/// z = 0 and z = 1. A shadow segment through both caps keeps 0.75² of the
/// light; one through a side is blocked — each triangle's own material.
#[test]
fn shadows_through_a_mesh_use_each_triangles_material() {
    let scene = build(&format!(
        "[camera]\neye = [0.5, 0.5, 5.0]\nlook_at = [0.5, 0.5, 0.0]\n\
         [[objects]]\ntype = \"mesh\"\nfile = \"{}\"\n",
        cube_obj()
    ));
    let mut cache = raycaster::scene::Blocker::NONE;
    let through_caps = Ray::segment(Vec3::new(0.4, 0.6, 3.0), -Vec3::Z, 6.0);
    assert!((scene.transmittance(&through_caps, &mut cache) - 0.5625).abs() < 1e-12);
    let through_sides = Ray::segment(Vec3::new(-2.0, 0.6, 0.4), Vec3::X, 6.0);
    assert_eq!(scene.transmittance(&through_sides, &mut cache), 0.0);
    // The caps again: no cached "opaque" mesh blocks them now.
    assert!((scene.transmittance(&through_caps, &mut cache) - 0.5625).abs() < 1e-12);
}

/// A glass cube under a mirroring scale is the same solid as under the
/// plain scale: baking the transform must keep the normals outward.
#[test]
fn a_mirrored_mesh_is_the_same_solid() {
    let scene = |sx: f64| {
        build(&format!(
            "[camera]\neye = [0.0, 0.0, 5.0]\nlook_at = [0.0, 0.0, 0.0]\n\
             [image]\nbackground = [0.2, 0.5, 0.9]\n[render]\nambient = [1.0, 1.0, 1.0]\nmax_depth = 8\n\
             [materials.glass]\nambient = 0.0\ndiffuse = 0.0\ntransmit = 1.0\nior = 1.5\n\
             [materials.floor]\nambient = 1.0\ndiffuse = 0.0\n\
             texture = {{ checker = {{ even = [1.0, 1.0, 1.0], odd = [0.0, 0.0, 0.0], scale = 2.0 }} }}\n\
             [[objects]]\ntype = \"plane\"\npoint = [0.0, 0.0, -3.0]\nnormal = [0.0, 0.0, 1.0]\nmaterial = \"floor\"\n\
             [[objects]]\ntype = \"mesh\"\nfile = \"{}\"\nmaterial = \"glass\"\n\
             transform = [{{ translate = [-0.5, -0.5, -0.5] }}, {{ scale = [{sx:?}, 2.0, 2.0] }}]\n",
            cube_obj()
        ))
    };
    let (plain, mirrored) = (scene(2.0), scene(-2.0));
    let mut differ_from_background = 0;
    for k in 0..20 {
        let d = Vec3::new(-0.15 + 0.015 * k as f64, 0.07, -1.0);
        let (a, b) = (
            see(&plain, Vec3::new(0.0, 0.0, 5.0), d).0,
            see(&mirrored, Vec3::new(0.0, 0.0, 5.0), d).0,
        );
        assert!((a - b).abs().max_element() < 1e-9, "ray {k}: {a} plain, {b} mirrored");
        differ_from_background += usize::from(a != Color::new(0.2, 0.5, 0.9));
    }
    assert!(differ_from_background > 10);
}

/// cube.obj splits its corners (per-face normals and uvs), yet it is one
/// closed solid: a glass sphere inside the glass cube, of the same index, is
/// invisible only if the mesh counts as a medium the ray is inside.
#[test]
fn a_mesh_with_split_corners_is_a_closed_medium() {
    let scene = |inner: bool| {
        let inner = if inner {
            "[[objects]]\ntype = \"sphere\"\ncenter = [0.0, 0.0, 0.0]\nradius = 1.0\nmaterial = \"glass\"\n"
        } else {
            ""
        };
        build(&format!(
            "[camera]\neye = [0.0, 0.0, 5.0]\nlook_at = [0.0, 0.0, 0.0]\n\
             [image]\nbackground = [0.2, 0.5, 0.9]\n[render]\nambient = [1.0, 1.0, 1.0]\nmax_depth = 10\n\
             [materials.glass]\nambient = 0.0\ndiffuse = 0.0\ntransmit = 1.0\nior = 1.5\n\
             [materials.floor]\nambient = 1.0\ndiffuse = 0.0\n\
             texture = {{ checker = {{ even = [1.0, 1.0, 1.0], odd = [0.0, 0.0, 0.0], scale = 2.0 }} }}\n\
             [[objects]]\ntype = \"plane\"\npoint = [0.0, 0.0, -3.0]\nnormal = [0.0, 0.0, 1.0]\nmaterial = \"floor\"\n\
             [[objects]]\ntype = \"mesh\"\nfile = \"{}\"\nmaterial = \"glass\"\n\
             transform = [{{ translate = [-0.5, -0.5, -0.5] }}, {{ scale = 3.0 }}]\n{inner}",
            cube_obj()
        ))
    };
    let (alone, nested) = (scene(false), scene(true));
    for k in 0..20 {
        let d = Vec3::new(-0.12 + 0.012 * k as f64, 0.05, -1.0);
        let o = Vec3::new(0.0, 0.0, 5.0);
        let (a, b) = (see(&alone, o, d).0, see(&nested, o, d).0);
        assert!(
            (a - b).abs().max_element() < 1e-9,
            "ray {k}: {a} cube alone, {b} with the sphere inside"
        );
    }
}
