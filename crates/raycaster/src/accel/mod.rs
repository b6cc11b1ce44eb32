//! Acceleration structures.

pub mod bvh;
pub mod huge_pages;
mod lanes;

pub use bvh::{Bvh, LeafTest};
