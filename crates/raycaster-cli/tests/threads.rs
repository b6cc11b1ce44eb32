//! `--threads N` bounds the whole command: the scene's BVH build as well as
//! the render (the build used to run in rayon's global pool, on every core,
//! whatever `--threads` said).
//!
//! Each check asks for 1 and for 3 threads: were the build still in the
//! global pool, it would report the machine's core count both times, which
//! cannot equal both, so the tests can fail on any machine.

use assert_cmd::Command;
use std::time::Duration;
use tempfile::TempDir;

/// Generous limit for any single run; every scene here is tiny.
const TIMEOUT: Duration = Duration::from_secs(20);

/// Two spheres, a plane and a light, 24 × 16 pixels.
const SCENE: &str = "\
[camera]
eye = [0, 0, 5]
look_at = [0, 0, 0]
[image]
width = 24
height = 16
[[objects]]
type = \"sphere\"
center = [0, 0, 0]
radius = 1
[[objects]]
type = \"plane\"
point = [0, -1, 0]
normal = [0, 1, 0]
[[objects]]
type = \"sphere\"
center = [1, 0, 0]
radius = 0.5
[[lights]]
type = \"point\"
position = [0, 5, 5]
";

/// A folder holding `x.toml`.
fn scene_dir() -> TempDir {
    let dir = tempfile::tempdir().expect("create a temporary folder");
    std::fs::write(dir.path().join("x.toml"), SCENE).expect("write the scene");
    dir
}

/// Runs `raycaster args…` in `dir`, expecting success; returns (stdout, stderr).
fn run_ok(dir: &TempDir, args: &[&str]) -> (String, String) {
    let result = Command::cargo_bin("raycaster")
        .expect("the raycaster binary is built")
        .current_dir(dir.path())
        .timeout(TIMEOUT)
        .args(args)
        .output()
        .expect("run raycaster");
    let stdout = String::from_utf8_lossy(&result.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&result.stderr).into_owned();
    assert_eq!(
        result.status.code(),
        Some(0),
        "raycaster {args:?}\nstdout: {stdout}\nstderr: {stderr}"
    );
    (stdout, stderr)
}

#[test]
fn info_reports_the_bvh_built_on_the_requested_threads() {
    let dir = scene_dir();
    for (threads, said) in [("1", "built on 1 thread"), ("3", "built on 3 threads")] {
        let (stdout, _) = run_ok(&dir, &["info", "x.toml", "--threads", threads]);
        let bvh = stdout
            .lines()
            .find(|l| l.starts_with("bvh: "))
            .unwrap_or_else(|| panic!("no bvh line in:\n{stdout}"));
        assert!(bvh.ends_with(said), "--threads {threads}: {bvh:?}");
    }
}

#[test]
fn bench_header_reports_the_build_threads() {
    let dir = scene_dir();
    for threads in ["1", "3"] {
        let (stdout, _) = run_ok(
            &dir,
            &[
                "bench",
                "x.toml",
                "--threads",
                threads,
                "--reps",
                "1",
                "--width",
                "8",
                "--height",
                "8",
            ],
        );
        let header = stdout.lines().next().unwrap_or_default();
        assert!(
            header
                .split_whitespace()
                .any(|w| w == format!("build_threads={threads}")),
            "--threads {threads}: {header:?}"
        );
    }
}

#[test]
fn render_with_one_thread_gives_the_image_of_two_threads() {
    let dir = scene_dir();
    let mut images = Vec::new();
    for threads in ["1", "2"] {
        let out = format!("out{threads}.png");
        let (_, stderr) = run_ok(&dir, &["render", "x.toml", "-o", &out, "--threads", threads]);
        let said = if threads == "1" { ", 1 thread," } else { ", 2 threads," };
        assert!(stderr.contains(said), "--threads {threads}: {stderr}");
        images.push(std::fs::read(dir.path().join(&out)).expect("the image is written"));
    }
    assert!(images[0].starts_with(b"\x89PNG\r\n\x1a\n"));
    assert!(images[0] == images[1], "1 and 2 threads give different images");
}
