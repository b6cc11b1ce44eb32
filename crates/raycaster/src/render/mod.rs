//! Turning a scene into pixels: the integrator (what one ray sees), the
//! tiled parallel loop over the image, and the buffers it fills.

pub mod aov;
pub mod film;
pub mod integrator;
pub mod sampling;
pub mod tiles;

pub use aov::AovBuffer;
pub use film::Film;
pub use integrator::{RayCounts, TraceContext};
pub use tiles::{render, RenderOptions, RenderOutput};
