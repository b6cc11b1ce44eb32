//! What a hit looks like: materials, textures, lights and the Phong model.

pub mod image_texture;
pub mod light;
pub mod material;
pub mod phong;
pub mod texture;

pub use image_texture::{ImageTexture, TextureCache};
pub use light::Light;
pub use material::Material;
pub use texture::Texture;
