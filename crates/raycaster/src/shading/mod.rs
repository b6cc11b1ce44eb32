//! What a hit looks like: materials, textures, lights and the Phong model.

pub mod light;
pub mod material;
pub mod phong;
pub mod texture;

pub use light::Light;
pub use material::Material;
pub use texture::Texture;
