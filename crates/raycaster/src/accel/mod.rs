//! Acceleration structures.

pub mod bvh;
pub mod huge_pages;
mod lanes;
pub mod light_buffer;
mod sah_build;

pub use bvh::{Bvh, LeafTest};
