//! `raycaster bench --embree`: the measurements of embree-bench
//! (../shared/tools/embree-bench), on its rays, in its line format, so the
//! two programs' lines can be set side by side.
//!
//! - `primary-1ray`: one camera ray per pixel centre; a pass makes the rays
//!   and stores t, the primitive and the barycentrics of every pixel, in
//!   16 × 16 tiles over the pool's threads.
//! - `incoherent-1ray`: embree-bench's generator (splitmix64, `f32`
//!   uniforms): origins uniform in the scene's box, directions uniform on
//!   the sphere; made before the timer starts, cast in chunks of 256.
//!
//! Each pass is timed; the best of `--reps` is reported. `build_ms` is the
//! best of three builds in that line's pool.

use crate::bench::{BenchArgs, EmbreeMode};
use crate::Failure;
use raycaster::formats::LoadedScene;
use raycaster::geometry::Ray;
use raycaster::math::Vec3;
use raycaster::render::sampling::PixelRng;
use raycaster::scene::PrimitiveQuery;
use rayon::prelude::*;
use std::time::Instant;

/// What one ray found, as embree-bench's dump stores it.
#[derive(Clone, Copy, Debug, Default)]
struct Record {
    t: f32,
    prim: u32,
    u: f32,
    v: f32,
    hit: bool,
}

/// Inlined, so that its result goes to the output slot field by field: a
/// `Record` returned through memory and copied on with 16-byte moves that
/// span its separately stored fields missed store-to-load forwarding.
#[inline(always)]
fn record(query: &PrimitiveQuery, ray: &Ray) -> Record {
    match query.intersect(ray) {
        Some((t, prim, [u, v])) => Record {
            t: t as f32,
            prim,
            u: u as f32,
            v: v as f32,
            hit: true,
        },
        None => Record {
            t: f32::INFINITY,
            prim: u32::MAX,
            ..Record::default()
        },
    }
}

/// embree-bench's incoherent rays for the box (lo, hi).
fn incoherent_rays(lo: Vec3, hi: Vec3, count: usize, seed: u64) -> Vec<Ray> {
    // embree-bench's U(): the top 24 bits of splitmix64, as an f32 in [0, 1).
    let mut rng = PixelRng::from_state(seed);
    let mut u = move || (rng.next_u64() >> 40) as f32 * (1.0 / 16_777_216.0);
    let (lo32, ext32) = (lo.as_vec3(), (hi - lo).as_vec3());
    (0..count)
        .map(|_| {
            let (a, b, c) = (u(), u(), u());
            let org = lo32 + glam::Vec3::new(a, b, c) * ext32;
            let zc = 1.0 - 2.0 * u();
            let phi = 2.0 * std::f32::consts::PI * u();
            let r = (1.0 - zc * zc).max(0.0).sqrt();
            let dir = glam::Vec3::new(r * phi.cos(), r * phi.sin(), zc);
            Ray::new(org.as_dvec3(), dir.as_dvec3().normalize())
        })
        .collect()
}

pub fn run(
    args: &BenchArgs,
    loaded: &LoadedScene,
    pools: &[(usize, rayon::ThreadPool)],
    parse_ms: f64,
) -> Result<(), Failure> {
    let mut header = false;
    for (threads, pool) in pools {
        let threads = *threads;
        let mut build_ms = f64::INFINITY;
        let mut built = None;
        for _ in 0..3 {
            let t = Instant::now();
            let s = pool
                .install(|| loaded.build())
                .map_err(|e| Failure::Usage(e.to_string()))?;
            build_ms = build_ms.min(t.elapsed().as_secs_f64() * 1e3);
            built = Some(s);
        }
        let scene = built.expect("built at least once");
        let (w, h) = (scene.settings.width, scene.settings.height);
        let bounds = scene.bounds();
        let incoherent = incoherent_rays(bounds.min, bounds.max, (w * h) as usize, args.seed);
        if !header {
            let c = &loaded.description.camera;
            crate::outln!(
                "# raycaster bench --embree: scene={} surfaces={} parse_ms={parse_ms:.1}",
                args.scene.display(),
                scene.surface_count()
            );
            crate::outln!(
                "# bbox min={},{},{} max={},{},{}",
                bounds.min.x,
                bounds.min.y,
                bounds.min.z,
                bounds.max.x,
                bounds.max.y,
                bounds.max.z
            );
            crate::outln!(
                "# camera eye={},{},{} look={},{},{} fov={} width={w} height={h} reps={} seed={}",
                c.eye[0],
                c.eye[1],
                c.eye[2],
                c.look_at[0],
                c.look_at[1],
                c.look_at[2],
                c.fov,
                args.reps,
                args.seed
            );
            header = true;
        }
        pool.install(|| -> Result<(), Failure> {
            if !args.modes.contains(&EmbreeMode::Primary) {
                return Ok(());
            }
            // Written in place tile by tile (tile-major, 256 records a
            // tile), as embree-bench writes each ray's record; put in pixel
            // order after the timing, for the dump.
            let tiles_x = w.div_ceil(16);
            let tiles = (tiles_x * h.div_ceil(16)) as usize;
            let mut by_tile = vec![Record::default(); tiles * 256];
            let (best, hits) = best_of(args.reps, || {
                by_tile
                    .par_chunks_mut(256)
                    .enumerate()
                    .map(|(t, out)| {
                        let (x0, y0) = ((t as u32 % tiles_x) * 16, (t as u32 / tiles_x) * 16);
                        let (x1, y1) = ((x0 + 16).min(w), (y0 + 16).min(h));
                        let pixels = (y0..y1).flat_map(|y| (x0..x1).map(move |x| (x, y)));
                        let query = scene.primitive_query();
                        let mut hits = 0;
                        // Each pixel's ray is made one pixel ahead: its
                        // square root and division then run while the
                        // previous ray is traced, not before this one.
                        for_each_ray_ahead(&scene.camera, pixels, |(x, y), ray| {
                            let r = record(&query, ray);
                            hits += usize::from(r.hit);
                            out[((y - y0) * 16 + x - x0) as usize] = r;
                        });
                        hits
                    })
                    .sum()
            });
            let mut records = vec![Record::default(); (w * h) as usize];
            for (t, tile) in by_tile.chunks(256).enumerate() {
                let (x0, y0) = ((t as u32 % tiles_x) * 16, (t as u32 / tiles_x) * 16);
                for y in y0..(y0 + 16).min(h) {
                    for x in x0..(x0 + 16).min(w) {
                        records[(y * w + x) as usize] = tile[((y - y0) * 16 + x - x0) as usize];
                    }
                }
            }
            line("primary-1ray", threads, records.len(), build_ms, best, hits);
            if threads == 1 {
                if let Some(path) = &args.dump {
                    write_dump(path, w, h, &records)?;
                }
            }
            Ok(())
        })?;
        pool.install(|| {
            if !args.modes.contains(&EmbreeMode::Incoherent) {
                return;
            }
            let mut found = vec![Record::default(); incoherent.len()];
            let (best, hits) = best_of(args.reps, || {
                found
                    .par_chunks_mut(256)
                    .zip(incoherent.par_chunks(256))
                    .map(|(out, rays)| {
                        let query = scene.primitive_query();
                        let mut hits = 0;
                        for (o, r) in out.iter_mut().zip(rays) {
                            *o = record(&query, r);
                            hits += usize::from(o.hit);
                        }
                        hits
                    })
                    .sum()
            });
            line("incoherent-1ray", threads, incoherent.len(), build_ms, best, hits);
        });
    }
    Ok(())
}

/// Calls `trace` on each pixel's camera ray (through the pixel centre),
/// making the next pixel's ray before tracing the current one: the making
/// (a square root and a division, a long chain of latency) is independent
/// of the trace, so the processor runs it during the trace instead of
/// waiting for it at the next ray's start (made in turn, camera rays on
/// bunny.obj ran 19 % below the same rays made beforehand).
fn for_each_ray_ahead(
    camera: &raycaster::camera::Camera,
    mut pixels: impl Iterator<Item = (u32, u32)>,
    mut trace: impl FnMut((u32, u32), &Ray),
) {
    let make = |(x, y): (u32, u32)| camera.ray(x as f64 + 0.5, y as f64 + 0.5);
    let Some(mut pixel) = pixels.next() else {
        return;
    };
    let mut ray = make(pixel);
    for next in pixels {
        let following = make(next);
        trace(pixel, &ray);
        (pixel, ray) = (next, following);
    }
    trace(pixel, &ray);
}

fn best_of(reps: usize, mut pass: impl FnMut() -> usize) -> (f64, usize) {
    let mut best = f64::INFINITY;
    let mut hits = 0;
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        hits = pass();
        best = best.min(t.elapsed().as_secs_f64());
    }
    (best, hits)
}

fn line(mode: &str, threads: usize, rays: usize, build_ms: f64, best: f64, hits: usize) {
    crate::outln!(
        "mode={mode} threads={threads} rays={rays} build_ms={build_ms:.1} trace_ms={:.2} mrays_per_s={:.2} hits={hits}",
        best * 1e3,
        rays as f64 / best / 1e6
    );
}

/// embree-bench's dump: `EMBDUMP1`, width, height, then per pixel (hit,
/// t, prim, u, v), little-endian.
fn write_dump(path: &std::path::Path, w: u32, h: u32, records: &[Record]) -> Result<(), Failure> {
    let mut b = Vec::with_capacity(16 + 20 * records.len());
    b.extend_from_slice(b"EMBDUMP1");
    b.extend_from_slice(&w.to_le_bytes());
    b.extend_from_slice(&h.to_le_bytes());
    for r in records {
        b.extend_from_slice(&u32::from(r.hit).to_le_bytes());
        b.extend_from_slice(&r.t.to_le_bytes());
        b.extend_from_slice(&r.prim.to_le_bytes());
        b.extend_from_slice(&r.u.to_le_bytes());
        b.extend_from_slice(&r.v.to_le_bytes());
    }
    raycaster::output::write_atomically(path, |tmp| std::fs::write(tmp, &b))
        .map_err(|e| Failure::Other(format!("cannot write {}: {e}", path.display())))
}
