//! Helpers shared by the integration tests.
#![allow(dead_code)] // each test file uses its own subset

use raycaster::math::Color;
use raycaster::render::Film;
use raycaster::scene::Scene;
use std::path::Path;

/// Builds a scene from TOML text, panicking with the text on any error.
pub fn build(toml: &str) -> Scene {
    raycaster::formats::parse(toml.to_string(), Path::new("t.toml"))
        .and_then(|s| s.build())
        .unwrap_or_else(|e| panic!("{e:?}\n--- scene ---\n{toml}"))
}

/// A TOML array `[x, y, z]` that round-trips every f64 exactly.
pub fn v(p: [f64; 3]) -> String {
    format!("[{:?}, {:?}, {:?}]", p[0], p[1], p[2])
}

/// The colour of pixel (x, y).
pub fn pixel(f: &Film, x: u32, y: u32) -> Color {
    f.pixels[(y * f.width + x) as usize]
}
