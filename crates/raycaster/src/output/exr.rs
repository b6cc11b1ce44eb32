//! OpenEXR output: the image as linear float RGB, and the AOV channels.

use super::write_atomically;
use crate::render::{AovBuffer, Film};
use exr::prelude::*;
use std::io;
use std::path::Path;

fn exr_err(e: exr::error::Error) -> io::Error {
    io::Error::other(e.to_string())
}

/// Scan lines in increasing order, so that the same image gives the same
/// file bytes on every run (the default lets parallel compression write
/// blocks in whatever order they finish).
const ENCODING: Encoding = Encoding {
    compression: Compression::RLE,
    blocks: Blocks::Tiles(Vec2(64, 64)),
    line_order: LineOrder::Increasing,
};

/// Writes `film` as 32-bit float channels R, G, B, linear, atomically.
pub fn write_exr(film: &Film, path: &Path) -> io::Result<()> {
    let w = film.width as usize;
    let channels = SpecificChannels::rgb(|Vec2(x, y): Vec2<usize>| {
        let c = film.pixels[y * w + x].as_vec3();
        (c.x, c.y, c.z)
    });
    let layer = Layer::new(
        (w, film.height as usize),
        LayerAttributes::default(),
        ENCODING,
        channels,
    );
    let image = Image::from_layer(layer);
    write_atomically(path, |tmp| image.write().to_file(tmp).map_err(exr_err))
}

/// Writes the AOVs as float channels `Z`, `N.X`, `N.Y`, `N.Z`, `id`,
/// `prim`, `u`, `v`, atomically.
pub fn write_aov_exr(aov: &AovBuffer, path: &Path) -> io::Result<()> {
    let s = &aov.samples;
    let channel = |name: &str, f: &dyn Fn(&crate::render::aov::AovSample) -> f32| {
        AnyChannel::new(name, FlatSamples::F32(s.iter().map(f).collect()))
    };
    let channels = AnyChannels::sort(SmallVec::from_vec(vec![
        channel("Z", &|a| a.depth),
        channel("N.X", &|a| a.normal[0]),
        channel("N.Y", &|a| a.normal[1]),
        channel("N.Z", &|a| a.normal[2]),
        channel("id", &|a| a.object as f32),
        channel("prim", &|a| a.primitive as f32),
        channel("u", &|a| a.uv[0]),
        channel("v", &|a| a.uv[1]),
    ]));
    let layer = Layer::new(
        (aov.width as usize, aov.height as usize),
        LayerAttributes::named("aov"),
        ENCODING,
        channels,
    );
    let image = Image::from_layer(layer);
    write_atomically(path, |tmp| image.write().to_file(tmp).map_err(exr_err))
}
