//! `raycaster bench`: BVH build time and Mrays/s for primary, shadow and
//! secondary rays, with 1 thread and with all threads.
//!
//! Each mode casts the same ray set `--reps` times and reports the best
//! pass. The BVH is built (three times, the fastest reported) in the pool
//! of the multi-threaded runs, whose size the header's `build_threads`
//! gives. Primary rays are the pixel-centre camera rays (closest hit).
//! Shadow rays go from every primary hit to every light (any hit, stop at
//! the first). Secondary rays are the mirror reflections at every primary
//! hit (closest hit). The shadow and secondary ray sets are made before
//! their timers start.

use crate::Failure;
use clap::Args;
use raycaster::geometry::Ray;
use rayon::prelude::*;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Scene file (.toml, .json, .nff, .obj, .ply).
    pub scene: PathBuf,
    /// Image width (overrides the scene).
    #[arg(long, value_parser = crate::render::at_least_one::<u32>)]
    pub width: Option<u32>,
    /// Image height (overrides the scene).
    #[arg(long, value_parser = crate::render::at_least_one::<u32>)]
    pub height: Option<u32>,
    /// Passes per mode; the fastest is reported.
    #[arg(long, default_value_t = 5)]
    pub reps: usize,
    /// Thread count of the multi-threaded runs (default: all cores).
    #[arg(long, value_parser = crate::render::at_least_one::<usize>)]
    pub threads: Option<usize>,
    /// Measure what embree-bench measures, on its rays, and print its line
    /// format: `primary-1ray` (camera rays made and their hits stored inside
    /// the timed pass) and `incoherent-1ray` (its seeded generator), with
    /// the BVH built in each thread count's pool.
    #[arg(long)]
    pub embree: bool,
    /// With --embree: seed of the incoherent rays (embree-bench's --seed).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// With --embree: write the 1-thread primary hits in embree-bench's
    /// dump format (EMBDUMP1) to this file.
    #[arg(long, value_name = "FILE")]
    pub dump: Option<PathBuf>,
    /// With --embree: the modes to run, as a comma list (embree-bench's
    /// --modes).
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "primary-1ray,incoherent-1ray"
    )]
    pub modes: Vec<EmbreeMode>,
}

/// A ray set of `bench --embree`, named as embree-bench names it.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EmbreeMode {
    /// Camera rays through the pixel centres, made and recorded in the pass.
    #[value(name = "primary-1ray")]
    Primary,
    /// embree-bench's seeded random rays in the scene's box.
    #[value(name = "incoherent-1ray")]
    Incoherent,
}

pub fn run(args: BenchArgs) -> Result<(), Failure> {
    let t0 = Instant::now();
    let mut loaded = raycaster::formats::read(&args.scene).map_err(|e| Failure::Usage(e.to_string()))?;
    let parse_ms = t0.elapsed().as_secs_f64() * 1e3;
    if let Some(w) = args.width {
        loaded.description.image.width = w;
    }
    if let Some(h) = args.height {
        loaded.description.image.height = h;
    }
    // A pool per thread count, the largest last; the scene is built in it.
    let all = args.threads.unwrap_or_else(rayon::current_num_threads).max(1);
    let mut pools = vec![(1, crate::thread_pool(Some(1))?)];
    if all > 1 {
        pools.push((all, crate::thread_pool(Some(all))?));
    }
    if args.embree {
        return crate::bench_embree::run(&args, &loaded, &pools, parse_ms);
    }
    let (_, build_pool) = pools.last().expect("at least one pool");
    let mut build_ms = f64::INFINITY;
    let mut scene = None;
    for _ in 0..3 {
        let t = Instant::now();
        let s = build_pool
            .install(|| loaded.build())
            .map_err(|e| Failure::Usage(e.to_string()))?;
        build_ms = build_ms.min(t.elapsed().as_secs_f64() * 1e3);
        scene = Some(s);
    }
    let scene = scene.expect("built at least once");
    let (w, h) = (scene.settings.width, scene.settings.height);
    crate::outln!(
        "# raycaster bench: scene={} surfaces={} bvh_nodes={} lights={} parse_ms={parse_ms:.1} build_ms={build_ms:.1} build_threads={}",
        args.scene.display(),
        scene.surface_count(),
        scene.bvh_node_count(),
        scene.lights.len(),
        scene.build_threads()
    );
    crate::outln!("# image {w}x{h} reps={}", args.reps);

    let primary: Vec<Ray> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| scene.camera.ray(x as f64 + 0.5, y as f64 + 0.5))
        .collect();
    let hits: Vec<_> = primary
        .iter()
        .filter_map(|r| scene.intersect(r).map(|hit| (hit, r.dir)))
        .collect();
    let shadow: Vec<Ray> = hits
        .iter()
        .flat_map(|(hit, _)| {
            scene.lights.iter().map(move |l| {
                let (dir, dist) = l.direction_from(hit.point);
                let o = hit.spawn_origin(dir);
                Ray::segment(o, dir, dist - (o - hit.point).length())
            })
        })
        .collect();
    let secondary: Vec<Ray> = hits
        .iter()
        .map(|(hit, d)| {
            let n = hit.geometric_normal;
            let r = *d - 2.0 * d.dot(n) * n;
            Ray::new(hit.spawn_origin(r), r)
        })
        .collect();

    for (threads, pool) in &pools {
        let threads = *threads;
        pool.install(|| {
            report("primary", threads, &primary, args.reps, |r| {
                scene.intersect(r).is_some()
            });
            report("shadow", threads, &shadow, args.reps, |r| scene.occluded(r));
            report("secondary", threads, &secondary, args.reps, |r| {
                scene.intersect(r).is_some()
            });
        });
    }
    Ok(())
}

fn report(mode: &str, threads: usize, rays: &[Ray], reps: usize, cast: impl Fn(&Ray) -> bool + Sync) {
    let mut best = f64::INFINITY;
    let mut hits = 0;
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        hits = rays
            .par_chunks(256)
            .map(|c| c.iter().filter(|r| cast(r)).count())
            .sum::<usize>();
        best = best.min(t.elapsed().as_secs_f64());
    }
    crate::outln!(
        "mode={mode} threads={threads} rays={} trace_ms={:.2} mrays_per_s={:.2} hits={hits}",
        rays.len(),
        best * 1e3,
        rays.len() as f64 / best / 1e6
    );
}
