//! Bad input to the `raycaster` binary: every scene that cannot be read,
//! every bad option, every output that cannot be written.
//!
//! The contract (shared/spec/scene-format.md, "Errors", and `main.rs`): a
//! scene that cannot be read is refused with exit status 2 and one message
//! `error: file:line[:col]: what was expected`; an output that cannot be
//! written exits 1. Either way no image (and no temporary file beside it)
//! is left behind, and the process never panics.
//!
//! Each test writes its tiny scenes into its own temporary folder, runs the
//! binary there (so messages name the relative file), and checks that the
//! folder holds exactly what it held before the run.

use assert_cmd::Command;
use std::collections::BTreeSet;
use std::path::Path;
use std::time::{Duration, Instant};
use tempfile::TempDir;

/// Generous limit for any single run; every scene here is 8 × 8 pixels.
const TIMEOUT: Duration = Duration::from_secs(20);

/// A camera and an 8 × 8 image: six lines, so that the first line
/// after it is line 7. Objects are appended by the tests.
const HEADER: &str = "\
[camera]
eye = [0, 0, 5]
look_at = [0, 0, 0]
[image]
width = 8
height = 8
";

/// The NFF `v` entry for an 8 × 8 image: seven lines, so that the first
/// line after it is line 8.
const NFF_VIEW: &str = "\
v
from 0 0 5
at 0 0 0
up 0 1 0
angle 45
hither 1
resolution 8 8
";

/// A fresh temporary folder.
fn tempdir() -> TempDir {
    tempfile::tempdir().expect("create a temporary folder")
}

/// Writes `contents` to `dir/name`.
fn write(dir: &TempDir, name: &str, contents: impl AsRef<[u8]>) {
    std::fs::write(dir.path().join(name), contents).expect("write a scene file");
}

/// The names in `dir`, hidden ones (temporary files) included.
fn listing(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .expect("list the temporary folder")
        .map(|e| e.expect("folder entry").file_name().to_string_lossy().into_owned())
        .collect()
}

/// The binary, run in `dir` with a timeout.
fn raycaster(dir: &TempDir) -> Command {
    let mut cmd = Command::cargo_bin("raycaster").expect("the raycaster binary is built");
    cmd.current_dir(dir.path()).timeout(TIMEOUT);
    cmd
}

/// Runs `raycaster args…` in `dir`, expecting exit status `code`, an
/// `error:` message on stderr, no panic, nothing on stdout, no file at
/// `output` (relative to `dir`) and no other change to the folder.
/// Returns stderr.
fn refused_with(dir: &TempDir, code: i32, output: &str, args: &[&str]) -> String {
    let before = listing(dir.path());
    let result = raycaster(dir).args(args).output().expect("run raycaster");
    let stderr = String::from_utf8_lossy(&result.stderr).into_owned();
    let stdout = String::from_utf8_lossy(&result.stdout).into_owned();
    assert_eq!(
        result.status.code(),
        Some(code),
        "raycaster {args:?}: wrong exit status\nstderr: {stderr}\nstdout: {stdout}"
    );
    assert!(!stderr.contains("panicked"), "raycaster {args:?} panicked:\n{stderr}");
    assert!(
        stderr.starts_with("error: "),
        "raycaster {args:?}: stderr should start with `error: `, got:\n{stderr}"
    );
    assert!(
        stdout.is_empty(),
        "raycaster {args:?}: nothing expected on stdout, got:\n{stdout}"
    );
    assert!(
        !dir.path().join(output).exists(),
        "raycaster {args:?}: the output {output} must not be created"
    );
    let after = listing(dir.path());
    assert_eq!(
        before, after,
        "raycaster {args:?}: the folder changed (leftover image or temporary file?)\nstderr: {stderr}"
    );
    stderr
}

/// Renders `scene` (a file in `dir`) to `out.png`, expecting exit status 2.
fn render_refused(dir: &TempDir, scene: &str) -> String {
    refused_with(dir, 2, "out.png", &["render", scene, "-o", "out.png"])
}

/// The position that `error: FILE:LINE[:COL]:` gives, if stderr starts so.
fn position(stderr: &str, file: &str) -> Option<(usize, Option<usize>)> {
    let rest = stderr.strip_prefix("error: ")?.strip_prefix(file)?.strip_prefix(':')?;
    let (line, rest) = rest.split_once(':')?;
    let line = line.parse().ok()?;
    let col = rest.split_once(':').and_then(|(c, _)| c.parse().ok());
    Some((line, col))
}

/// Asserts that stderr starts `error: FILE:LINE:` (any column or none).
fn assert_line(stderr: &str, file: &str, line: usize) {
    match position(stderr, file) {
        Some((l, _)) if l == line => {}
        other => panic!("expected `error: {file}:{line}:` at the start of stderr, got {other:?}:\n{stderr}"),
    }
}

/// Asserts that stderr starts `error: FILE:LINE:COL:`.
fn assert_line_col(stderr: &str, file: &str, line: usize, col: usize) {
    assert!(
        stderr.starts_with(&format!("error: {file}:{line}:{col}: ")),
        "expected `error: {file}:{line}:{col}: ` at the start of stderr, got:\n{stderr}"
    );
}

/// Asserts that `stderr` contains every one of `needles`.
fn assert_mentions(stderr: &str, needles: &[&str]) {
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "stderr should mention {needle:?}, got:\n{stderr}"
        );
    }
}

/// 1-based line of the first line of `text` containing `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .map(|i| i + 1)
        .unwrap_or_else(|| panic!("{needle:?} not in the scene text"))
}

/// `n` pseudo-random bytes (xorshift64*, fixed seed: reproducible).
fn pseudo_random_bytes(seed: u64, n: usize) -> Vec<u8> {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|_| {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 56) as u8
        })
        .collect()
}

/// `n` pseudo-random printable ASCII characters, spaces and newlines: text
/// that is valid UTF-8, so that it reaches the parsers proper.
fn pseudo_random_text(seed: u64, n: usize) -> Vec<u8> {
    const ALPHABET: &[u8] = b" \n\n\t[]{}=,.:\"'#-+0123456789eEabcdfinpsvxyz_\\";
    pseudo_random_bytes(seed, n)
        .into_iter()
        .map(|b| ALPHABET[b as usize % ALPHABET.len()])
        .collect()
}

// ---------------------------------------------------------------------------
// 1–2. Syntax errors
// ---------------------------------------------------------------------------

#[test]
fn toml_syntax_error_names_the_line() {
    let dir = tempdir();
    // The array opened on line 2 is never closed; the parser notices on
    // line 3 at the latest.
    let scene = "[camera]\neye = [0, 1\nlook_at = [0, 0, 0]\n[image]\nwidth = 8\nheight = 8\n";
    write(&dir, "x.toml", scene);
    let stderr = render_refused(&dir, "x.toml");
    match position(&stderr, "x.toml") {
        Some((2 | 3, Some(_))) => {}
        other => panic!("expected `x.toml:2:col:` or `x.toml:3:col:`, got {other:?}:\n{stderr}"),
    }
}

#[test]
fn json_syntax_error_names_line_and_column() {
    let dir = tempdir();
    // Line 4 lacks the colon after "look_at".
    let scene = "{\n  \"camera\": {\n    \"eye\": [0, 0, 5],\n    \"look_at\" [0, 0, 0]\n  }\n}\n";
    write(&dir, "x.json", scene);
    let stderr = render_refused(&dir, "x.json");
    match position(&stderr, "x.json") {
        Some((4, Some(col))) => assert!(col >= 14, "column {col} is before the error:\n{stderr}"),
        other => panic!("expected `x.json:4:col:`, got {other:?}:\n{stderr}"),
    }
    assert_mentions(&stderr, &["expected"]);
}

// ---------------------------------------------------------------------------
// 3–4. Object types
// ---------------------------------------------------------------------------

#[test]
fn unknown_object_type_is_named_with_the_expected_types() {
    let dir = tempdir();
    let scene = format!("{HEADER}\n[[objects]]\ntype = \"blob\"\ncenter = [0, 0, 0]\n");
    write(&dir, "x.toml", &scene);
    let stderr = render_refused(&dir, "x.toml");
    let line = line_of(&scene, "\"blob\"");
    // The column of the value "blob" (after `type = `).
    assert_line_col(&stderr, "x.toml", line, 8);
    assert_mentions(
        &stderr,
        &["blob", "sphere", "plane", "triangle", "cylinder", "ellipsoid"],
    );
}

/// Bad parameters of the surfaces of the catalogue: each refused at the
/// offending value's line, naming what was expected.
#[test]
fn bad_surface_parameters_are_refused_at_their_line() {
    let cases: [(&str, &str, &[&str]); 9] = [
        (
            "type = \"superquadric\"\nradii = [1, 1, 1]\nexponents = [1, 0]\n",
            "exponents",
            &["exponents must be positive"],
        ),
        (
            "type = \"superquadric\"\nradii = [1, 1, 1]\nexponents = [1]\n",
            "exponents",
            &["2 numbers"],
        ),
        (
            "type = \"torus\"\nmajor_radius = 1\nminor_radius = -0.25\n",
            "minor_radius",
            &["positive"],
        ),
        (
            "type = \"quadric\"\ncoefficients = [1, 1, 1, 0, 0, 0, 0, 0, 0, -1]\nbounds = { min = [1, -1, -1], max = [-1, 1, 1] }\n",
            "bounds",
            &["min < max"],
        ),
        (
            "type = \"quadric\"\ncoefficients = [1, 1, 1, 0, 0, 0, 0, 0, -1]\nbounds = { min = [-1, -1, -1], max = [1, 1, 1] }\n",
            "coefficients",
            &["10 numbers"],
        ),
        (
            "type = \"implicit\"\nfunction = \"x^2 + y^2 + w\"\nbounds = { min = [-1, -1, -1], max = [1, 1, 1] }\n",
            "function",
            &["column 13", "unknown variable `w`"],
        ),
        (
            "type = \"implicit\"\nfunction = \"x^2 + (y\"\nbounds = { min = [-1, -1, -1], max = [1, 1, 1] }\n",
            "function",
            &["column"],
        ),
        (
            "type = \"bezier_patch\"\npoints = [[0, 0, 0], [1, 0, 0]]\n",
            "points",
            &["16 control points"],
        ),
        (
            "type = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\ntransform = [{ matrix = [1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1] }]\n",
            "transform",
            &["singular"],
        ),
    ];
    for (object, key, words) in cases {
        let dir = tempdir();
        let scene = format!("{HEADER}\n[[objects]]\n{object}");
        write(&dir, "x.toml", &scene);
        let stderr = render_refused(&dir, "x.toml");
        let line = line_of(&scene, &format!("{key} ="));
        let header = line_of(&scene, "[[objects]]");
        match position(&stderr, "x.toml") {
            Some((l, _)) if l == line || l == header => {}
            other => panic!("expected line {line} (or the table's {header}), got {other:?}:\n{stderr}"),
        }
        assert_mentions(&stderr, words);
    }
}

/// A patch file with a bad index is refused at its own line.
#[test]
fn bad_patch_file_names_its_line() {
    let dir = tempdir();
    write(
        &dir,
        "p.bpt",
        "1\n1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 99\n16\n".to_string() + &"0 0 0\n".repeat(16),
    );
    let scene = format!("{HEADER}\n[[objects]]\ntype = \"bezier_patch\"\nfile = \"p.bpt\"\n");
    write(&dir, "x.toml", &scene);
    let stderr = render_refused(&dir, "x.toml");
    assert_line(&stderr, "p.bpt", 2);
    assert_mentions(&stderr, &["99"]);
}

#[test]
fn missing_image_texture_names_the_file_and_the_material_line() {
    let dir = tempdir();
    let scene = format!(
        "{HEADER}[materials.wood]\nambient = 1.0\ntexture = {{ image = \"maps/wood.png\" }}\n\n\
         [[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"wood\"\n"
    );
    write(&dir, "x.toml", &scene);
    let line = line_of(&scene, "wood.png");
    for args in [&["render", "x.toml", "-o", "out.png"][..], &["info", "x.toml"][..]] {
        let stderr = refused_with(&dir, 2, "out.png", args);
        assert_line(&stderr, "x.toml", line);
        assert_mentions(&stderr, &["maps/wood.png", "materials.wood.texture"]);
        assert!(!stderr.contains("not supported"), "{stderr}");
    }
    // A file that is there but is no image: refused the same way.
    std::fs::create_dir(dir.path().join("maps")).unwrap();
    write(&dir, "maps/wood.png", "not a PNG");
    let stderr = render_refused(&dir, "x.toml");
    assert_line(&stderr, "x.toml", line);
    assert_mentions(&stderr, &["maps/wood.png"]);
}

// ---------------------------------------------------------------------------
// 5. Unknown material
// ---------------------------------------------------------------------------

#[test]
fn unknown_material_is_named_at_its_line() {
    let dir = tempdir();
    let scene = format!(
        "{HEADER}[materials.red]\ncolor = [1, 0, 0]\n\n\
         [[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"red\"\n\n\
         [[objects]]\ntype = \"sphere\"\ncenter = [1, 0, 0]\nradius = 0.5\nmaterial = \"bluee\"\n"
    );
    write(&dir, "x.toml", &scene);
    let line = line_of(&scene, "\"bluee\"");
    assert_eq!(line, 20, "the scene text changed; fix the expected line");
    for args in [&["render", "x.toml", "-o", "out.png"][..], &["info", "x.toml"][..]] {
        let stderr = refused_with(&dir, 2, "out.png", args);
        // `objects[1].material` is located at the value's opening quote.
        assert_line_col(&stderr, "x.toml", 20, 12);
        assert_mentions(&stderr, &["bluee", "red", "material"]);
    }
}

#[test]
fn unknown_material_in_json_is_located_too() {
    let dir = tempdir();
    let scene = r#"{
  "camera": { "eye": [0, 0, 5], "look_at": [0, 0, 0] },
  "image": { "width": 8, "height": 8 },
  "objects": [
    { "type": "sphere", "center": [0, 0, 0], "radius": 1 },
    { "type": "sphere", "center": [1, 0, 0], "radius": 0.5,
      "material": "nowhere" }
  ]
}
"#;
    write(&dir, "x.json", scene);
    let stderr = render_refused(&dir, "x.json");
    assert_line_col(&stderr, "x.json", 7, 19);
    assert_mentions(&stderr, &["nowhere", "defined: none"]);
}

// ---------------------------------------------------------------------------
// 6–7. Field values
// ---------------------------------------------------------------------------

/// The line an object's field error may honestly point at: the field's own
/// line, or (at the least) the object's `[[objects]]` header.
fn assert_object_field_line(stderr: &str, file: &str, scene: &str, field: &str) {
    let header = line_of(scene, "[[objects]]");
    let own = line_of(scene, field);
    match position(stderr, file) {
        Some((l, _)) if l == own || l == header => {}
        other => panic!("expected line {own} (or the header, {header}), got {other:?}:\n{stderr}"),
    }
}

#[test]
fn vector_with_two_components_says_three_numbers() {
    let dir = tempdir();
    let scene = format!("{HEADER}[[objects]]\ntype = \"sphere\"\ncenter = [0, 1]\nradius = 1\n");
    write(&dir, "x.toml", &scene);
    let stderr = render_refused(&dir, "x.toml");
    assert_object_field_line(&stderr, "x.toml", &scene, "center =");
    assert_mentions(&stderr, &["3 numbers", "got 2"]);
}

#[test]
fn negative_and_zero_radius_must_be_positive() {
    for radius in ["-1", "0", "0.0"] {
        let dir = tempdir();
        let scene = format!("{HEADER}[[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = {radius}\n");
        write(&dir, "x.toml", &scene);
        let stderr = render_refused(&dir, "x.toml");
        assert_object_field_line(&stderr, "x.toml", &scene, "radius =");
        assert_mentions(&stderr, &["positive"]);
    }
    // The same for a cylinder.
    let dir = tempdir();
    let scene = format!("{HEADER}[[objects]]\ntype = \"cylinder\"\nbase = [0, 0, 0]\napex = [0, 1, 0]\nradius = -2\n");
    write(&dir, "x.toml", &scene);
    let stderr = render_refused(&dir, "x.toml");
    assert_object_field_line(&stderr, "x.toml", &scene, "radius =");
    assert_mentions(&stderr, &["positive"]);
}

/// Better than the header: the line of the offending field, and its name.
#[test]
fn object_field_errors_point_at_the_field_and_name_it() {
    let dir = tempdir();
    let scene = format!("{HEADER}[[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = -1\n");
    write(&dir, "x.toml", &scene);
    let stderr = render_refused(&dir, "x.toml");
    assert_line(&stderr, "x.toml", line_of(&scene, "radius ="));
    assert_mentions(&stderr, &["radius", "positive"]);

    let json = "{\n  \"camera\": { \"eye\": [0, 0, 5], \"look_at\": [0, 0, 0] },\n  \"image\": { \"width\": 8, \"height\": 8 },\n  \"objects\": [\n    {\n      \"type\": \"sphere\",\n      \"center\": [0, 0],\n      \"radius\": 1\n    }\n  ]\n}\n";
    write(&dir, "x.json", json);
    let stderr = render_refused(&dir, "x.json");
    assert_line(&stderr, "x.json", 7);
    assert_mentions(&stderr, &["center", "3 numbers"]);
}

// ---------------------------------------------------------------------------
// 8–9. Image size
// ---------------------------------------------------------------------------

#[test]
fn zero_width_or_height_in_the_file() {
    for (w, h) in [(0, 8), (8, 0)] {
        let dir = tempdir();
        let scene = format!("[camera]\neye = [0, 0, 5]\nlook_at = [0, 0, 0]\n[image]\nwidth = {w}\nheight = {h}\n");
        write(&dir, "x.toml", &scene);
        let stderr = render_refused(&dir, "x.toml");
        // `image` is located at its header (or, better, at the field).
        match position(&stderr, "x.toml") {
            Some((4..=6, _)) => {}
            other => panic!("expected a line of the [image] table, got {other:?}:\n{stderr}"),
        }
        assert_mentions(&stderr, &["width and height must be at least 1", &format!("{w} × {h}")]);
    }
}

#[test]
fn zero_width_on_the_command_line_is_refused() {
    let dir = tempdir();
    write(&dir, "x.toml", HEADER);
    let stderr = refused_with(
        &dir,
        2,
        "out.png",
        &["render", "x.toml", "-o", "out.png", "--width", "0"],
    );
    assert_mentions(&stderr, &["at least 1"]);
}

/// The file says `width = 8`; a message blaming `x.toml:4` for a width of 0
/// sends the user to the wrong place.
#[test]
fn zero_size_options_name_the_option_not_the_file() {
    let dir = tempdir();
    write(&dir, "x.toml", HEADER);
    for option in ["--width", "--height", "--samples"] {
        let stderr = refused_with(&dir, 2, "out.png", &["render", "x.toml", "-o", "out.png", option, "0"]);
        assert_mentions(&stderr, &[option]);
        assert!(
            !stderr.starts_with("error: x.toml:"),
            "{option} 0 is not an error in x.toml:\n{stderr}"
        );
    }
}

#[test]
fn huge_image_is_refused_quickly_with_the_limit() {
    let dir = tempdir();
    let scene = "[camera]\neye = [0, 0, 5]\nlook_at = [0, 0, 0]\n[image]\nwidth = 100000\nheight = 100000\n";
    write(&dir, "x.toml", scene);
    let start = Instant::now();
    let stderr = render_refused(&dir, "x.toml");
    let took = start.elapsed();
    assert!(took < Duration::from_secs(10), "refusing took {took:?}");
    assert_mentions(&stderr, &["limit", "67108864", "8192 × 8192", "100000 × 100000"]);
    assert_line(&stderr, "x.toml", 4);

    // The same size from the command line.
    write(&dir, "small.toml", HEADER);
    let start = Instant::now();
    let stderr = refused_with(
        &dir,
        2,
        "out.png",
        &[
            "render",
            "small.toml",
            "-o",
            "out.png",
            "--width",
            "100000",
            "--height",
            "100000",
        ],
    );
    assert!(
        start.elapsed() < Duration::from_secs(10),
        "refusing took {:?}",
        start.elapsed()
    );
    assert_mentions(&stderr, &["limit", "8192 × 8192"]);
}

// ---------------------------------------------------------------------------
// 10. Camera
// ---------------------------------------------------------------------------

#[test]
fn eye_at_look_at_and_up_along_the_view_are_refused() {
    // The camera table starts on line 4, after the image table.
    let image = "[image]\nwidth = 8\nheight = 8\n";
    let cases = [
        (
            "eye = [1, 2, 3]\nlook_at = [1, 2, 3]\n",
            &["eye", "look_at", "same point"][..],
        ),
        (
            "eye = [0, 0, 5]\nlook_at = [0, 0, 0]\nup = [0, 0, 1]\n",
            &["up", "parallel"][..],
        ),
        ("eye = [0, 5, 0]\nlook_at = [0, 0, 0]\n", &["up", "parallel"][..]),
        ("eye = [0, 0, 5]\nlook_at = [0, 0, 0]\nup = [0, 0, 0]\n", &["up"][..]),
    ];
    for (camera, needles) in cases {
        let dir = tempdir();
        let scene = format!("{image}[camera]\n{camera}");
        write(&dir, "x.toml", &scene);
        let stderr = render_refused(&dir, "x.toml");
        // The camera is located at its header (or, better, at the field).
        match position(&stderr, "x.toml") {
            Some((l, _)) if (4..=7).contains(&l) => {}
            other => panic!("expected a line of the [camera] table, got {other:?}:\n{stderr}"),
        }
        assert_mentions(&stderr, needles);
    }
}

// ---------------------------------------------------------------------------
// 11–12. Unreadable files
// ---------------------------------------------------------------------------

#[test]
fn missing_file_is_named() {
    let dir = tempdir();
    let missing = dir.path().join("no-such-scene.toml");
    let missing = missing.to_str().expect("a UTF-8 temporary path");
    let stderr = refused_with(&dir, 2, "out.png", &["render", missing, "-o", "out.png"]);
    assert!(stderr.starts_with(&format!("error: {missing}: ")), "{stderr}");
    assert_mentions(&stderr, &["cannot read"]);
    // `info` too, and a relative path.
    let stderr = refused_with(&dir, 2, "out.png", &["info", "nope.json"]);
    assert!(stderr.starts_with("error: nope.json: "), "{stderr}");
}

#[test]
fn random_bytes_are_refused_without_panicking() {
    for ext in ["toml", "nff", "json"] {
        let name = format!("x.{ext}");
        for seed in 1..=4u64 {
            let dir = tempdir();
            write(&dir, &name, pseudo_random_bytes(seed, 4096));
            let stderr = render_refused(&dir, &name);
            assert!(stderr.starts_with(&format!("error: {name}")), "{stderr}");

            // Valid UTF-8 garbage reaches the parser itself.
            let dir = tempdir();
            write(&dir, &name, pseudo_random_text(seed, 4096));
            let stderr = render_refused(&dir, &name);
            assert!(stderr.starts_with(&format!("error: {name}")), "{stderr}");
            assert!(position(&stderr, &name).is_some(), "expected a line:\n{stderr}");
        }
    }
}

#[test]
fn unknown_scene_extension_is_refused() {
    let dir = tempdir();
    write(&dir, "x.yaml", HEADER);
    let stderr = render_refused(&dir, "x.yaml");
    assert_mentions(&stderr, &["x.yaml", ".toml", ".json", ".nff"]);
}

// ---------------------------------------------------------------------------
// 13. Non-finite numbers
// ---------------------------------------------------------------------------

#[test]
fn nan_and_infinity_are_refused_as_not_finite() {
    let objects = [
        "[[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = nan\n",
        "[[objects]]\ntype = \"sphere\"\ncenter = [inf, 0, 0]\nradius = 1\n",
        "[[objects]]\ntype = \"sphere\"\ncenter = [0, -inf, 0]\nradius = 1\n",
        "[[objects]]\ntype = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, nan, 0]\n",
    ];
    for object in objects {
        let dir = tempdir();
        let scene = format!("{HEADER}{object}");
        write(&dir, "x.toml", &scene);
        let stderr = render_refused(&dir, "x.toml");
        assert_mentions(&stderr, &["finite"]);
        let header = line_of(&scene, "[[objects]]");
        match position(&stderr, "x.toml") {
            Some((l, _)) if l >= header => {}
            other => panic!("expected a line of the object, got {other:?}:\n{stderr}"),
        }
    }
    // Camera fields too.
    let dir = tempdir();
    write(&dir, "x.toml", "[camera]\neye = [0, 0, inf]\nlook_at = [0, 0, 0]\n");
    let stderr = render_refused(&dir, "x.toml");
    assert_line(&stderr, "x.toml", 2);
    assert_mentions(&stderr, &["finite"]);
}

// ---------------------------------------------------------------------------
// 14. NFF
// ---------------------------------------------------------------------------

#[test]
fn malformed_nff_names_the_line() {
    let cases = [
        // A sphere with only two numbers, at the end of the file.
        ("s 0 0\n", 8, &["`s`", "4 numbers"][..]),
        // An unknown keyword after a valid light.
        ("l 1 1 1\nq 1 2 3\n", 9, &["`q`", "keyword"][..]),
        // A polygon of two vertices.
        ("p 2\n0 0 0\n1 0 0\n", 8, &["p 2", "at least 3 vertices"][..]),
        // A sphere whose radius is not a number.
        ("s 0 0 0 one\ns 0 0 0 1\n", 8, &["one", "number"][..]),
        // A sphere of radius 0 on line 9.
        ("s 0 0 0 1\ns 0 0 0 0\n", 9, &["radius"][..]),
    ];
    for (body, line, needles) in cases {
        let dir = tempdir();
        write(&dir, "x.nff", format!("{NFF_VIEW}{body}"));
        let stderr = render_refused(&dir, "x.nff");
        assert_line(&stderr, "x.nff", line);
        assert_mentions(&stderr, needles);
    }
    // No view at all.
    let dir = tempdir();
    write(&dir, "x.nff", "s 0 0 0 1\n");
    let stderr = render_refused(&dir, "x.nff");
    assert_mentions(&stderr, &["x.nff", "`v`"]);
}

// ---------------------------------------------------------------------------
// 15–16. Outputs
// ---------------------------------------------------------------------------

#[test]
fn unsupported_output_extensions_are_refused_before_rendering() {
    let dir = tempdir();
    write(&dir, "x.toml", HEADER);
    let stderr = refused_with(&dir, 2, "out.jpg", &["render", "x.toml", "-o", "out.jpg"]);
    assert_mentions(&stderr, &["out.jpg", ".png", ".exr"]);
    let stderr = refused_with(
        &dir,
        2,
        "out.png",
        &["render", "x.toml", "-o", "out.png", "--aov", "aov.png"],
    );
    assert_mentions(&stderr, &["aov.png", ".exr"]);
    assert!(!dir.path().join("aov.png").exists());
    // Checked before the scene is even read: a missing scene is not reached.
    let stderr = refused_with(&dir, 2, "out.jpg", &["render", "missing.toml", "-o", "out.jpg"]);
    assert_mentions(&stderr, &["out.jpg"]);
}

#[test]
fn output_into_a_missing_folder_fails_with_status_1() {
    let dir = tempdir();
    write(&dir, "x.toml", HEADER);
    let out = "no-such-folder/deeper/out.png";
    let stderr = refused_with(&dir, 1, out, &["render", "x.toml", "-o", out, "--quiet"]);
    assert_mentions(&stderr, &["cannot write", out]);
    assert!(!dir.path().join("no-such-folder").exists());
    // An EXR there fails the same way.
    let out = "no-such-folder/out.exr";
    let stderr = refused_with(&dir, 1, out, &["render", "x.toml", "-o", out, "--quiet"]);
    assert_mentions(&stderr, &["cannot write", out]);
}

// ---------------------------------------------------------------------------
// Positive cases and the command line itself
// ---------------------------------------------------------------------------

/// Two spheres, a plane and a light, 8 × 8 pixels.
fn small_scene() -> String {
    format!(
        "{HEADER}\
         [[objects]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\n\
         [[objects]]\ntype = \"plane\"\npoint = [0, -1, 0]\nnormal = [0, 1, 0]\n\
         [[objects]]\ntype = \"sphere\"\ncenter = [1, 0, 0]\nradius = 0.5\n\
         [[lights]]\ntype = \"point\"\nposition = [0, 5, 5]\n"
    )
}

#[test]
fn quiet_render_writes_a_png_and_says_nothing() {
    let dir = tempdir();
    write(&dir, "x.toml", small_scene());
    let result = raycaster(&dir)
        .args(["render", "x.toml", "-o", "out.png", "--quiet"])
        .output()
        .expect("run raycaster");
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(0), "stderr: {stderr}");
    assert!(stderr.is_empty(), "--quiet should print nothing, got:\n{stderr}");
    assert!(result.stdout.is_empty());
    let png = std::fs::read(dir.path().join("out.png")).expect("out.png written");
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG signature");
    assert_eq!(&png[12..16], b"IHDR");
    assert_eq!(&png[16..24], &[0, 0, 0, 8, 0, 0, 0, 8], "an 8 × 8 image");
    let names = listing(dir.path());
    assert_eq!(names, BTreeSet::from(["out.png".to_string(), "x.toml".to_string()]));
}

#[test]
fn render_without_quiet_reports_on_stderr() {
    let dir = tempdir();
    write(&dir, "x.nff", format!("{NFF_VIEW}l 0 5 5\ns 0 0 0 1\n"));
    raycaster(&dir)
        .args(["render", "x.nff", "-o", "out.png"])
        .assert()
        .success()
        .stderr(predicates::str::contains("out.png: 8×8"));
    assert!(dir.path().join("out.png").exists());
}

#[test]
fn info_counts_objects_by_type() {
    let dir = tempdir();
    write(&dir, "x.toml", small_scene());
    let result = raycaster(&dir)
        .args(["info", "x.toml"])
        .output()
        .expect("run raycaster");
    let stdout = String::from_utf8_lossy(&result.stdout);
    assert_eq!(
        result.status.code(),
        Some(0),
        "stderr: {}",
        String::from_utf8_lossy(&result.stderr)
    );
    for line in ["objects: 3", "  sphere: 2", "  plane: 1", "lights: 1", "image: 8×8"] {
        assert!(
            stdout.lines().any(|l| l.starts_with(line)),
            "missing {line:?} in:\n{stdout}"
        );
    }
    assert_eq!(listing(dir.path()), BTreeSet::from(["x.toml".to_string()]));
}

#[test]
fn render_help_mentions_samples() {
    let dir = tempdir();
    raycaster(&dir)
        .args(["render", "--help"])
        .assert()
        .success()
        .stdout(predicates::str::contains("--samples"));
    raycaster(&dir)
        .arg("--help")
        .assert()
        .success()
        .stdout(predicates::str::contains("render"));
    assert!(listing(dir.path()).is_empty(), "--help must not render anything");
}

#[test]
fn top_level_help_mentions_samples() {
    let dir = tempdir();
    raycaster(&dir)
        .arg("--help")
        .assert()
        .success()
        .stdout(predicates::str::contains("--samples"));
}

#[test]
fn unknown_flags_and_commands_exit_2() {
    let dir = tempdir();
    write(&dir, "x.toml", HEADER);
    for args in [
        &["render", "x.toml", "--bogus"][..],
        &["--bogus"][..],
        &["frobnicate"][..],
        &["render", "x.toml", "--samples", "many"][..],
        &["render", "x.toml", "--width", "-3"][..],
    ] {
        let result = raycaster(&dir).args(args).output().expect("run raycaster");
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert_eq!(result.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains("error:"), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert_eq!(listing(dir.path()), BTreeSet::from(["x.toml".to_string()]), "{args:?}");
    }
}

// ---------------------------------------------------------------------------
// Geometry refused when the scene is built still names its NFF line
// ---------------------------------------------------------------------------

#[test]
fn collinear_nff_polygon_is_refused_at_its_line() {
    let dir = tempdir();
    write(
        &dir,
        "x.nff",
        format!("{NFF_VIEW}s 0 0 0 1\np 4\n0 0 0\n1 0 0\n2 0 0\n3 0 0\n"),
    );
    let stderr = render_refused(&dir, "x.nff");
    assert_line(&stderr, "x.nff", 9);
    assert_mentions(&stderr, &["collinear"]);
}

#[test]
fn non_planar_polygon_is_refused_at_its_line() {
    let dir = tempdir();
    write(
        &dir,
        "x.nff",
        format!("{NFF_VIEW}s 0 0 0 1\np 4\n0 0 0\n1 0 0\n1 1 0.5\n0 1 0\n"),
    );
    let stderr = render_refused(&dir, "x.nff");
    assert_line(&stderr, "x.nff", 9);
    assert_mentions(&stderr, &["not planar"]);
    let scene = format!(
        "{HEADER}\n[[objects]]\ntype = \"polygon\"\nvertices = [[0, 0, 0], [1, 0, 0], [1, 1, 0.5], [0, 1, 0]]\n"
    );
    write(&dir, "y.toml", &scene);
    let stderr = render_refused(&dir, "y.toml");
    assert_line(&stderr, "y.toml", line_of(&scene, "[[objects]]"));
    assert_mentions(&stderr, &["not planar"]);
}

#[test]
fn light_field_errors_point_at_the_value() {
    let dir = tempdir();
    let scene = format!("{HEADER}\n[[lights]]\ntype = \"point\"\nposition = [1, 2]\n");
    write(&dir, "x.toml", &scene);
    let stderr = render_refused(&dir, "x.toml");
    assert_line(&stderr, "x.toml", line_of(&scene, "position"));
    assert_mentions(&stderr, &["position", "3 numbers"]);
    let scene = format!("{HEADER}\n[[lights]]\ntype = \"spot\"\nposition = [1, 2, 3]\n");
    write(&dir, "y.toml", &scene);
    let stderr = render_refused(&dir, "y.toml");
    assert_line(&stderr, "y.toml", line_of(&scene, "spot"));
    assert_mentions(&stderr, &["spot", "point or directional"]);
}
