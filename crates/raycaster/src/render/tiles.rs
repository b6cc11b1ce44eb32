//! The image loop: 16 × 16 pixel tiles handed to the threads of a rayon
//! pool (see [`RenderOptions::threads`]).
//!
//! Each pixel's samples and jitter depend only on the pixel, so an image is
//! the same bit for bit for any number of threads. Tiles write into their
//! own buffers (no locks per pixel) and report progress once each.

use super::aov::{AovBuffer, AovSample};
use super::film::Film;
use super::integrator::{trace_primary, RayCounts, TraceContext};
use super::sampling::{PixelRng, PixelSamples};
use crate::math::Color;
use crate::scene::Scene;
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Tile edge in pixels.
pub const TILE: u32 = 16;

/// How to render.
#[derive(Clone, Copy, Debug, Default)]
pub struct RenderOptions {
    /// Worker threads. 0 = the current rayon pool: the one installed with
    /// `ThreadPool::install` around the call (so that a caller can build
    /// the scene and render it in one pool), else rayon's global pool (all
    /// cores unless configured otherwise). Any other count gets a pool of
    /// its own for this render.
    pub threads: usize,
    /// Whether to record AOVs for the pixel-centre rays.
    pub aov: bool,
}

/// What a render produces.
#[derive(Clone, Debug)]
pub struct RenderOutput {
    /// The image.
    pub film: Film,
    /// AOVs, when asked for.
    pub aov: Option<AovBuffer>,
    /// Rays cast.
    pub rays: RayCounts,
}

struct TileResult {
    x0: u32,
    y0: u32,
    w: u32,
    h: u32,
    colors: Vec<Color>,
    aov: Vec<AovSample>,
    rays: RayCounts,
}

/// Renders `scene`. `progress(done, total)` is called after each tile, from
/// worker threads.
pub fn render(
    scene: &Scene,
    options: RenderOptions,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<RenderOutput, rayon::ThreadPoolBuildError> {
    let (width, height) = (scene.settings.width, scene.settings.height);
    let tiles_x = width.div_ceil(TILE);
    let tiles_y = height.div_ceil(TILE);
    let total = (tiles_x * tiles_y) as usize;
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<TileResult>> = Mutex::new(Vec::with_capacity(total));
    let work = || {
        (0..total).into_par_iter().for_each(|t| {
            let x0 = (t as u32 % tiles_x) * TILE;
            let y0 = (t as u32 / tiles_x) * TILE;
            let r = render_tile(scene, x0, y0, TILE.min(width - x0), TILE.min(height - y0), options.aov);
            // One lock per tile, not per pixel.
            results.lock().expect("no panics while holding the lock").push(r);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
        })
    };
    if options.threads == 0 {
        work();
    } else {
        rayon::ThreadPoolBuilder::new()
            .num_threads(options.threads)
            .build()?
            .install(work);
    }
    let mut film = Film::new(width, height);
    let mut aov = options.aov.then(|| AovBuffer {
        width,
        height,
        samples: vec![AovSample::MISS; width as usize * height as usize],
    });
    let mut rays = RayCounts::default();
    for r in results.into_inner().expect("workers finished") {
        rays.add(&r.rays);
        for dy in 0..r.h {
            let row = (r.y0 + dy) as usize * width as usize + r.x0 as usize;
            let src = (dy * r.w) as usize..((dy + 1) * r.w) as usize;
            film.pixels[row..row + r.w as usize].copy_from_slice(&r.colors[src.clone()]);
            if let Some(a) = &mut aov {
                a.samples[row..row + r.w as usize].copy_from_slice(&r.aov[src]);
            }
        }
    }
    Ok(RenderOutput { film, aov, rays })
}

fn render_tile(scene: &Scene, x0: u32, y0: u32, w: u32, h: u32, want_aov: bool) -> TileResult {
    let n = scene.settings.samples;
    let mut colors = Vec::with_capacity((w * h) as usize);
    let mut aov = Vec::with_capacity(if want_aov { (w * h) as usize } else { 0 });
    let mut ctx = TraceContext::new(scene);
    for y in y0..y0 + h {
        for x in x0..x0 + w {
            let samples = PixelSamples::new(&mut PixelRng::for_pixel(x, y));
            let mut sum = Color::ZERO;
            for i in 0..n {
                let (dx, dy) = samples.offset(i, n);
                let ray = scene.camera.ray(x as f64 + dx, y as f64 + dy);
                let (c, hit) = trace_primary(scene, &ray, &mut ctx);
                sum += c;
                if want_aov && n == 1 {
                    aov.push(hit.map_or(AovSample::MISS, |h| AovSample::from_hit(&h, ray.dir)));
                }
            }
            colors.push(sum / n as f64);
            if want_aov && n > 1 {
                // The AOVs describe the pixel-centre ray, cast once more.
                let ray = scene.camera.ray(x as f64 + 0.5, y as f64 + 0.5);
                let hit = scene.intersect(&ray);
                aov.push(hit.map_or(AovSample::MISS, |h| AovSample::from_hit(&h, ray.dir)));
            }
        }
    }
    TileResult {
        x0,
        y0,
        w,
        h,
        colors,
        aov,
        rays: ctx.counts,
    }
}
