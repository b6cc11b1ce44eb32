//! Peak resident memory after each phase of loading a scene: reading the
//! file, then building the scene as the command line does, handing the
//! description over (`LoadedScene::into_scene`, which drops each object's
//! description once its surface is made) (Linux: `VmHWM` and `VmRSS` of
//! /proc/self/status; elsewhere nothing is printed).
//!
//! `cargo run --release --example memory_phases -- FILE [--threads N]`

use std::time::Instant;

fn status(what: &str, t: Instant) {
    let Ok(s) = std::fs::read_to_string("/proc/self/status") else {
        return;
    };
    let field = |name: &str| {
        s.lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map_or(f64::NAN, |kb| kb / 1024.0)
    };
    println!(
        "{what:<22} peak {:7.1} MB  now {:7.1} MB  {:8.1} ms",
        field("VmHWM:"),
        field("VmRSS:"),
        t.elapsed().as_secs_f64() * 1e3
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let file = args.get(1).expect("usage: memory_phases FILE [--threads N]");
    let threads = match args.get(2).map(String::as_str) {
        Some("--threads") => args.get(3).and_then(|n| n.parse().ok()).unwrap_or(0),
        _ => 0,
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    status("start", Instant::now());
    let t = Instant::now();
    let loaded = raycaster::formats::read(std::path::Path::new(file)).unwrap_or_else(|e| panic!("{e}"));
    status("read", t);
    let t = Instant::now();
    let scene = pool.install(|| loaded.into_scene()).unwrap_or_else(|e| panic!("{e}"));
    status("built", t);
    println!("surfaces {} threads {}", scene.surface_count(), scene.build_threads());
}
