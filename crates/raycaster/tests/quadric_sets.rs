//! Plain quadrics of one material are gathered into a set tested four at a
//! time (`shapes/quadric_set.rs`); the image, the depths and every
//! object and primitive number must be those of the same quadrics kept
//! apart (each with its own, identical, material, so that none gathers).

mod common;

use common::build;
use raycaster::render::{render, RenderOptions, RenderOutput};

const KINDS: [&str; 6] = [
    "[1, -1, 1, 0, 0, 0, 0, 0, 0, -0.2]",
    "[1, -1, 1, 0, 0, 0, 0, 0, 0, 0]",
    "[1, -1, -1, 0, 0, 0, 0, 0, 0, -0.1]",
    "[1, 0, 1, 0, 0, 0, 0, -1, 0, 0]",
    "[1, 2, 1, 0.5, 0, 0, 0, 0, 0, -0.8]",
    "[0.7, -0.3, 0.5, 0.4, -0.6, 0.35, 0.1, -0.2, 0.3, -0.15]",
];

/// A 6 × 6 field of quadrics (with a sphere and a turned quadric among
/// them, which stay single surfaces), each of material `material(i)`; with
/// `glass` a clear sphere in front, so that shadow rays take the
/// transmittance walk.
fn scene(material: impl Fn(usize) -> String, glass: bool) -> String {
    let mut s = String::from(
        r#"
[camera]
eye = [0, 5, 7]
look_at = [0, 0, 0]
fov = 45
[image]
width = 80
height = 64
[render]
max_depth = 3
[[lights]]
type = "point"
position = [4, 8, 5]
[[lights]]
type = "point"
position = [-5, 6, -2]
[materials.glass]
color = [1, 1, 1]
transmit = 0.7
ior = 1.4
[[objects]]
type = "plane"
point = [0, -0.5, 0]
normal = [0, 1, 0]
"#,
    );
    for i in 0..36 {
        s += &format!("[materials.m{i}]\ncolor = [0.8, 0.5, 0.3]\nspecular = 0.4\nshininess = 30\nreflect = 0.3\n");
    }
    for i in 0..36 {
        let (x, z) = ((i % 6) as f64 * 0.5 - 1.25, (i / 6) as f64 * 0.5 - 1.25);
        let place = format!("{{ scale = 0.5 }}, {{ translate = [{x}, 0, {z}] }}");
        let m = material(i);
        s += &match i {
            7 => format!("[[objects]]\ntype = \"sphere\"\ncenter = [{x}, 0, {z}]\nradius = 0.3\nmaterial = \"{m}\"\n"),
            20 => format!(
                "[[objects]]\ntype = \"quadric\"\ncoefficients = {}\nbounds = {{ min = [-0.9, -0.9, -0.9], max = [0.9, 0.9, 0.9] }}\nmaterial = \"{m}\"\ntransform = [{{ rotate = {{ axis = [1, 0, 0], degrees = 30 }} }}, {place}]\n",
                KINDS[i % 6]
            ),
            _ => format!(
                "[[objects]]\ntype = \"quadric\"\ncoefficients = {}\nbounds = {{ min = [-0.9, -0.9, -0.9], max = [0.9, 0.9, 0.9] }}\nmaterial = \"{m}\"\ntransform = [{place}]\n",
                KINDS[i % 6]
            ),
        };
    }
    if glass {
        s += "[[objects]]\ntype = \"sphere\"\ncenter = [0.3, 0.9, 1.2]\nradius = 0.4\nmaterial = \"glass\"\n";
    }
    s
}

fn run(text: &str) -> RenderOutput {
    render(&build(text), RenderOptions { threads: 2, aov: true }, &|_, _| {}).unwrap()
}

#[test]
fn gathered_quadrics_render_as_the_same_quadrics_apart() {
    // One set of 34 quadrics (the sphere and the turned quadric apart),
    // the floor, and the glass sphere when there is one.
    assert_eq!(build(&scene(|_| "m0".into(), false)).surface_count(), 4);
    assert_eq!(build(&scene(|i| format!("m{i}"), false)).surface_count(), 37);
    for glass in [false, true] {
        let gathered = run(&scene(|_| "m0".into(), glass));
        let apart = run(&scene(|i| format!("m{i}"), glass));
        assert_eq!(gathered.film.pixels, apart.film.pixels, "glass: {glass}");
        let (a, b) = (gathered.aov.unwrap(), apart.aov.unwrap());
        let mut objects = std::collections::BTreeSet::new();
        for (p, q) in a.samples.iter().zip(&b.samples) {
            assert_eq!(p.depth.to_bits(), q.depth.to_bits());
            assert_eq!((p.object, p.primitive), (q.object, q.primitive));
            objects.insert(p.object);
        }
        // The floor and most of the field are seen.
        assert!(objects.len() > 25, "{} objects seen", objects.len());
        assert_eq!(gathered.rays.total(), apart.rays.total());
    }
}
