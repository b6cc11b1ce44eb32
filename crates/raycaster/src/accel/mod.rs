//! Acceleration structures.

pub mod bvh;
pub mod huge_pages;
mod lanes;
mod sah_build;

pub use bvh::{Bvh, LeafTest};
