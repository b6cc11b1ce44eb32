//! `raycaster info`.

use crate::{load_scene, Failure};
use clap::Args;
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// Scene file (.toml, .json, .nff).
    pub scene: PathBuf,
}

pub fn run(args: InfoArgs) -> Result<(), Failure> {
    let scene = load_scene(Some(&args.scene), |_| {})?;
    let s = &scene.settings;
    let mut by_type: BTreeMap<&str, usize> = BTreeMap::new();
    for t in &scene.object_types {
        *by_type.entry(t).or_default() += 1;
    }
    println!("scene: {}", args.scene.display());
    println!("objects: {}", scene.object_types.len());
    for (t, n) in &by_type {
        println!("  {t}: {n}");
    }
    println!(
        "surfaces: {} ({} unbounded)",
        scene.surface_count(),
        scene.unbounded_count()
    );
    println!("lights: {}", scene.lights.len());
    println!("materials: {} (including the default)", scene.materials.len());
    let b = scene.bounds();
    if b.is_empty() {
        println!("bounds: none (only unbounded surfaces)");
    } else {
        println!(
            "bounds: min [{:.6}, {:.6}, {:.6}] max [{:.6}, {:.6}, {:.6}]{}",
            b.min.x,
            b.min.y,
            b.min.z,
            b.max.x,
            b.max.y,
            b.max.z,
            if scene.unbounded_count() > 0 {
                " (planes excluded)"
            } else {
                ""
            }
        );
    }
    println!("image: {}×{}, {} sample(s)/pixel", s.width, s.height, s.samples);
    println!(
        "render: max_depth {}, shadows {}, ambient [{}, {}, {}]",
        s.max_depth,
        if s.shadows { "on" } else { "off" },
        s.ambient.x,
        s.ambient.y,
        s.ambient.z
    );
    println!("bvh: {} nodes", scene.bvh_node_count());
    Ok(())
}
