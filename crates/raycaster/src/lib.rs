//! raycaster: a classic, exact ray caster and recursive ray tracer.
//!
//! Data flows one way: a format reader ([`formats`]) turns a file into a
//! [`scene::SceneDescription`]; [`scene::Scene::build`] turns that into
//! render-ready arrays with a BVH ([`accel`]); the integrator
//! ([`render`]) casts rays through the [`camera::Camera`] and shades the
//! hits ([`shading`]); [`output`] writes the pictures.

pub mod accel;
pub mod camera;
pub mod error;
pub mod formats;
pub mod geometry;
pub mod math;
pub mod output;
pub mod render;
pub mod scene;
pub mod shading;
pub mod shapes;

pub use error::SceneError;
