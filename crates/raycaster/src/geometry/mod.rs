//! Rays, bounding boxes and hit records: the vocabulary every surface speaks.

pub mod aabb;
pub mod cell_search;
pub mod hit;
pub mod ray;

pub use aabb::Aabb;
pub use hit::Hit;
pub use ray::Ray;
