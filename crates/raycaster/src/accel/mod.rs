//! Acceleration structures.

pub mod bvh;
mod lanes;

pub use bvh::{Bvh, LeafTest};
