//! `raycaster info`.

use crate::{load_scene, Failure};
use clap::Args;
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// Scene file (.toml, .json, .nff, or a mesh .obj or .ply).
    pub scene: PathBuf,
    /// Threads for building the BVH (default: all cores).
    #[arg(long, value_name = "N", value_parser = crate::render::at_least_one::<usize>)]
    pub threads: Option<usize>,
}

pub fn run(args: InfoArgs) -> Result<(), Failure> {
    let scene = crate::thread_pool(args.threads)?.install(|| load_scene(Some(&args.scene), |_| {}))?;
    let s = &scene.settings;
    let mut by_type: BTreeMap<&str, usize> = BTreeMap::new();
    for (t, n) in &scene.object_types {
        *by_type.entry(t).or_default() += n;
    }
    crate::outln!("scene: {}", args.scene.display());
    crate::outln!("objects: {}", by_type.values().sum::<usize>());
    for (t, n) in &by_type {
        crate::outln!("  {t}: {n}");
    }
    crate::outln!(
        "surfaces: {} ({} unbounded)",
        scene.surface_count(),
        scene.unbounded_count()
    );
    crate::outln!("lights: {}", scene.lights.len());
    crate::outln!("materials: {} (including the default)", scene.materials.len());
    let b = scene.bounds();
    if b.is_empty() {
        crate::outln!("bounds: none (only unbounded surfaces)");
    } else {
        crate::outln!(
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
    crate::outln!("image: {}×{}, {} sample(s)/pixel", s.width, s.height, s.samples);
    crate::outln!(
        "render: max_depth {}, shadows {}, ambient [{}, {}, {}]",
        s.max_depth,
        if s.shadows { "on" } else { "off" },
        s.ambient.x,
        s.ambient.y,
        s.ambient.z
    );
    let (triangles, bytes) = scene.mesh_memory();
    if triangles > 0 {
        crate::outln!(
            "meshes: {triangles} triangles, {:.1} MB with their BVHs ({:.1} bytes a triangle)",
            bytes as f64 / 1e6,
            bytes as f64 / triangles as f64
        );
    }
    let (buffered, bytes) = scene.light_buffer_memory();
    if buffered > 0 {
        crate::outln!(
            "light buffers: {buffered} of {} lights, {:.2} MB",
            scene.lights.len(),
            bytes as f64 / 1e6
        );
    }
    let threads = scene.build_threads();
    crate::outln!(
        "bvh: {} nodes, built on {threads} thread{}",
        scene.bvh_node_count(),
        if threads == 1 { "" } else { "s" }
    );
    Ok(())
}
