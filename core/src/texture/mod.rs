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
    /// A scalar parameter (roughness, opacity, ...) from this texture, as Mitsuba 3's
    /// `eval_1`: a constant colour gives its channel mean, a bitmap its luminance (Rec.
    /// 709 weights; a grey image its value), a checkerboard see there.
    #[inline]
    pub fn eval_1(&self, uv: Vec2) -> f32 {
        match self {
            Texture::Constant(c) => (c.x + c.y + c.z) / 3.0,
            Texture::Bitmap(b) => crate::math::luminance(b.eval(uv)),
            Texture::Checkerboard(c) => c.eval_1(uv),
        }
    }
    /// Average over the texture and the channels (Mitsuba's `mean()`), for sampling weights.
    pub fn mean(&self) -> f32 {
        match self {
            Texture::Constant(c) => (c.x + c.y + c.z) / 3.0,
            Texture::Bitmap(b) => {
                let s: f64 = b.image.data.iter().map(|c| (c.x + c.y + c.z) as f64 / 3.0).sum();
                (s / b.image.data.len().max(1) as f64) as f32
            }
            Texture::Checkerboard(c) => 0.5 * (c.color0.mean() + c.color1.mean()),
        }
    }
    pub fn max_value(&self) -> f32 {
        match self {
            Texture::Constant(c) => c.max_element(),
            Texture::Bitmap(b) => b.max_value(),
            Texture::Checkerboard(c) => c.color0.max_value().max(c.color1.max_value()),
        }
    }
}
