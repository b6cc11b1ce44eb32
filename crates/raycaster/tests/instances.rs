//! Instancing: an instance renders as its definition transformed by hand,
//! nests, takes the instance's material where a member has none, shadows
//! and refracts like the object itself, and bad definitions are refused.

mod common;

use common::build;
use raycaster::render::{render, RenderOptions, RenderOutput};

const HEADER: &str = r#"
[camera]
eye = [1.0, 3.0, 9.0]
look_at = [0.0, 0.5, 0.0]
fov = 40
[image]
width = 96
height = 72
[render]
max_depth = 4
[[lights]]
type = "point"
position = [4.0, 8.0, 5.0]
[materials.red]
color = [0.9, 0.2, 0.2]
[materials.glass]
color = [1.0, 1.0, 1.0]
transmit = 0.8
ior = 1.5
[materials.green]
color = [0.2, 0.8, 0.3]
[[objects]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
"#;

/// A definition's members, in TOML inline-table form, with `{T}` where
/// each object's transform goes.
const MEMBERS: [&str; 3] = [
    r#"{ type = "cylinder", base = [0.0, 0.0, 0.0], apex = [0.0, 1.0, 0.0], radius = 0.15, material = "red"{T} }"#,
    r#"{ type = "sphere", center = [0.0, 1.4, 0.0], radius = 0.5, material = "glass"{T} }"#,
    r#"{ type = "cone", base = [0.8, 0.0, 0.0], base_radius = 0.3, apex = [0.8, 0.8, 0.0], apex_radius = 0.0{T} }"#,
];

const PLACE: &str = "{ rotate = { axis = [0.0, 1.0, 0.0], degrees = 30.0 } }, { scale = [1.5, 0.7, 1.2] }, { translate = [-1.0, 0.0, 0.5] }";

fn run(scene: &str) -> RenderOutput {
    let s = build(scene);
    render(&s, RenderOptions { threads: 2, aov: true }, &|_, _| {}).unwrap()
}

fn members(with: &str) -> Vec<String> {
    MEMBERS.iter().map(|m| m.replace("{T}", with)).collect()
}

/// The same objects written out by hand, each under the instance's transform.
fn by_hand(material: &str) -> String {
    let mut s = HEADER.to_string();
    for m in members(&format!(", transform = [{PLACE}]")) {
        let mut table = inline_to_table(&m);
        if !m.contains("material") {
            table += &format!("\nmaterial = \"{material}\"");
        }
        s += &format!("[[objects]]\n{table}\n");
    }
    s
}

/// `{ a = 1, b = 2 }` as the body of an `[[objects]]` table.
fn inline_to_table(inline: &str) -> String {
    let body = inline.trim().trim_start_matches('{').trim_end_matches('}');
    // Split at top-level commas only.
    let (mut depth, mut start, mut out) = (0, 0, String::new());
    for (i, c) in body.char_indices() {
        match c {
            '[' | '{' => depth += 1,
            ']' | '}' => depth -= 1,
            ',' if depth == 0 => {
                out += body[start..i].trim();
                out.push('\n');
                start = i + 1;
            }
            _ => {}
        }
    }
    out += body[start..].trim();
    out
}

fn instanced(material: &str) -> String {
    format!(
        "{HEADER}\n[define.thing]\nobjects = [\n{}\n]\n[[objects]]\ntype = \"instance\"\nof = \"thing\"\nmaterial = \"{material}\"\ntransform = [{PLACE}]\n",
        members("").join(",\n")
    )
}

#[test]
fn an_instance_renders_as_its_definition_transformed_by_hand() {
    let a = run(&instanced("green"));
    let b = run(&by_hand("green"));
    let (aa, ab) = (a.aov.unwrap(), b.aov.unwrap());
    let mut hits = 0;
    let mut worst = 0.0f64;
    for (p, q) in aa.samples.iter().zip(&ab.samples) {
        assert_eq!(p.depth.is_finite(), q.depth.is_finite(), "hit vs miss");
        if p.depth.is_finite() {
            hits += 1;
            let rel = ((p.depth - q.depth) / q.depth).abs() as f64;
            worst = worst.max(rel);
        }
    }
    assert!(hits > 1000, "the scene is seen: {hits} hits");
    assert!(worst < 1e-6, "depths agree: worst relative difference {worst}");
    let mut max_diff = 0.0f64;
    for (p, q) in a.film.pixels.iter().zip(&b.film.pixels) {
        max_diff = max_diff.max((*p - *q).abs().max_element());
    }
    assert!(
        max_diff < 1e-6,
        "colours agree (shadows, glass, fallback material): {max_diff}"
    );
    // The fallback material is used: some pixel is green-dominant.
    assert!(a.film.pixels.iter().any(|c| c.y > 2.0 * c.x && c.y > 0.2));
}

#[test]
fn nested_instances_and_ids() {
    // `pair` holds two instances of `one`; ids: object = the top-level
    // object, prim = the primitive's number within the outer definition.
    let scene = format!(
        "{HEADER}
[define.one]
objects = [{{ type = \"sphere\", center = [0.0, 0.5, 0.0], radius = 0.5 }}, {{ type = \"box\", min = [-0.2, 1.0, -0.2], max = [0.2, 1.4, 0.2] }}]
[define.pair]
objects = [
  {{ type = \"instance\", of = \"one\", transform = [{{ translate = [-1.0, 0.0, 0.0] }}] }},
  {{ type = \"instance\", of = \"one\", transform = [{{ translate = [1.0, 0.0, 0.0] }}] }},
]
[[objects]]
type = \"instance\"
of = \"pair\"
"
    );
    let out = run(&scene);
    let aov = out.aov.unwrap();
    let mut prims = std::collections::BTreeSet::new();
    for s in &aov.samples {
        if s.object == 1 {
            prims.insert(s.primitive);
        }
    }
    // Two instances of two primitives: numbers 0, 1 (left) and 2, 3 (right).
    assert_eq!(prims.into_iter().collect::<Vec<_>>(), vec![0, 1, 2, 3]);
}

#[test]
fn an_instance_of_an_included_scene() {
    let dir = std::env::temp_dir().join(format!("raycaster-inst-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("inner.toml"),
        r#"
[camera]
eye = [0.0, 0.0, 5.0]
look_at = [0.0, 0.0, 0.0]
[materials.blue]
color = [0.1, 0.2, 0.9]
[[objects]]
type = "sphere"
center = [0.0, 0.5, 0.0]
radius = 0.5
material = "blue"
"#,
    )
    .unwrap();
    let scene = format!(
        "{HEADER}\n[define.inc]\nobjects = [{{ type = \"scene\", file = \"inner.toml\" }}]\n\
         [[objects]]\ntype = \"instance\"\nof = \"inc\"\n\
         [[objects]]\ntype = \"instance\"\nof = \"inc\"\ntransform = [{{ translate = [1.5, 0.0, 0.0] }}]\n\
         [[objects]]\ntype = \"scene\"\nfile = \"inner.toml\"\ntransform = [{{ translate = [-1.5, 0.0, 0.0] }}]\n"
    );
    let path = dir.join("outer.toml");
    std::fs::write(&path, &scene).unwrap();
    let s = raycaster::formats::read(&path).unwrap().build().unwrap();
    let out = render(&s, RenderOptions { threads: 1, aov: true }, &|_, _| {}).unwrap();
    // Built by handing the description over, the scene is the same.
    let owned = raycaster::formats::read(&path).unwrap().into_scene().unwrap();
    let again = render(&owned, RenderOptions { threads: 1, aov: true }, &|_, _| {}).unwrap();
    assert_eq!(out.film.pixels, again.film.pixels);
    let aov = out.aov.unwrap();
    let ids = |a: &raycaster::render::AovBuffer| a.samples.iter().map(|s| (s.object, s.primitive)).collect::<Vec<_>>();
    assert_eq!(ids(&aov), ids(again.aov.as_ref().unwrap()));
    for object in [1, 2, 3] {
        assert!(
            aov.samples.iter().any(|a| a.object == object),
            "instance {object} is seen"
        );
    }
    // The included scene's material came along.
    assert!(out.film.pixels.iter().any(|c| c.z > 3.0 * c.x && c.z > 0.2));
}

fn error_of(scene: &str) -> String {
    match raycaster::formats::parse(scene.to_string(), std::path::Path::new("t.toml")).and_then(|s| s.build()) {
        Ok(_) => panic!("accepted:\n{scene}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_definitions_are_refused_with_their_place() {
    let inst = |of: &str| format!("[[objects]]\ntype = \"instance\"\nof = \"{of}\"\n");
    let cases = [
        (format!("{HEADER}{}", inst("nothing")), "no definition `nothing`", "of = \"nothing\""),
        (
            format!("{HEADER}[define.a]\nobjects = [{{ type = \"instance\", of = \"b\" }}]\n[define.b]\nobjects = [{{ type = \"instance\", of = \"a\" }}]\n{}", inst("a")),
            "recursive: a → b → a",
            "of = \"a\" }]",
        ),
        (format!("{HEADER}[define.a]\nobjects = []\n{}", inst("a")), "at least one object", "[define.a]"),
        (
            format!("{HEADER}[define.a]\nobjects = [{{ type = \"sphere\", center = [0.0, 0.0, 0.0], radius = 1.0, material = \"nope\" }}]\n{}", inst("a")),
            "unknown material `nope`",
            "material = \"nope\"",
        ),
        (
            format!("{HEADER}[define.a]\nobjects = [{{ type = \"sphere\", center = [0.0, 0.0, 0.0], radius = 1.0 }}]\n{}transform = [{{ scale = [1.0, 0.0, 1.0] }}]\n", inst("a")),
            "flattens",
            "transform = [{ scale",
        ),
        (format!("{HEADER}[define.a]\nthings = 3\n"), "unknown field `things`", "things = 3"),
    ];
    for (scene, expected, marker) in cases {
        let e = error_of(&scene);
        // The line of the first line of the scene that contains `marker`.
        let line = 1 + scene.lines().position(|l| l.contains(marker)).expect("marker in scene");
        let place = format!("t.toml:{line}:");
        assert!(
            e.contains(expected) && e.contains(&place),
            "expected `{expected}` at {place}, got: {e}"
        );
    }
}
