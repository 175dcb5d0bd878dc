//! Textures: spatially varying parameters, looked up by surface uv.
//! A constant parameter never pays for a lookup: it is `Texture::Constant`.

pub mod bitmap;
pub mod checkerboard;

use crate::math::{Spectrum, Vec2};
pub use bitmap::Bitmap;
pub use checkerboard::Checkerboard;

#[derive(Debug, Clone)]
pub enum Texture {
    Constant(Spectrum),
    Bitmap(Bitmap),
    Checkerboard(Box<Checkerboard>),
}

impl Texture {
    #[inline]
    pub fn eval(&self, uv: Vec2) -> Spectrum {
        match self {
            Texture::Constant(c) => *c,
            Texture::Bitmap(b) => b.eval(uv),
            Texture::Checkerboard(c) => c.eval(uv),
        }
    }
    /// Scalar parameters (roughness, ...) read the first channel, as Mitsuba's `eval_1` does
    /// for monochrome data; for colour data it takes the channel mean.
    #[inline]
    pub fn eval_1(&self, uv: Vec2) -> f32 {
        let c = self.eval(uv);
        (c.x + c.y + c.z) / 3.0
    }
    pub fn max_value(&self) -> f32 {
        match self {
            Texture::Constant(c) => c.max_element(),
            Texture::Bitmap(b) => b.max_value(),
            Texture::Checkerboard(c) => c.color0.max_value().max(c.color1.max_value()),
        }
    }
}
