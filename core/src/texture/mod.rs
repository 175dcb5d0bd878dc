//! Textures: spatially varying parameters, looked up by surface uv.
//! A constant parameter never pays for a lookup: it is `Texture::Constant`.

pub mod bitmap;
pub mod checkerboard;
pub mod mesh_attribute;

use crate::bsdf::ShadingCtx;
use crate::math::{Spectrum, Vec2};
pub use bitmap::Bitmap;
pub use checkerboard::Checkerboard;
pub use mesh_attribute::MeshAttributeTexture;

#[derive(Debug, Clone)]
pub enum Texture {
    Constant(Spectrum),
    Bitmap(Bitmap),
    Checkerboard(Box<Checkerboard>),
    MeshAttribute(Box<MeshAttributeTexture>),
}

impl Texture {
    #[inline]
    pub fn eval(&self, ctx: &ShadingCtx) -> Spectrum {
        match self {
            Texture::Constant(c) => *c,
            Texture::Bitmap(b) => b.eval(ctx.uv),
            Texture::Checkerboard(c) => c.eval(ctx),
            Texture::MeshAttribute(m) => m.eval(ctx),
        }
    }
    /// A scalar parameter (roughness, opacity, ...) from this texture, as Mitsuba 3's
    /// `eval_1`: a constant colour gives its channel mean, a bitmap its luminance (Rec.
    /// 709 weights; a grey image its value), a checkerboard see there.
    #[inline]
    pub fn eval_1(&self, ctx: &ShadingCtx) -> f32 {
        match self {
            Texture::Constant(c) => (c.x + c.y + c.z) / 3.0,
            Texture::Bitmap(b) => crate::math::luminance(b.eval(ctx.uv)),
            Texture::Checkerboard(c) => c.eval_1(ctx),
            Texture::MeshAttribute(m) => m.eval_1(ctx),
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
            // Unknown before a hit; `require_mean` keeps it from where the mean matters.
            Texture::MeshAttribute(_) => 0.5,
        }
    }
    /// A probability-like scalar (a blend weight, an opacity): `eval_1` clamped to
    /// [0, 1], NaN as 0.
    #[inline]
    pub fn eval_fraction(&self, ctx: &ShadingCtx) -> f32 {
        let v = self.eval_1(ctx);
        if v.is_nan() {
            0.0
        } else {
            v.clamp(0.0, 1.0)
        }
    }
    /// The mesh attributes this texture reads (nested textures' included).
    pub fn mesh_attributes(&self) -> Vec<&str> {
        match self {
            Texture::MeshAttribute(m) => vec![m.name.as_str()],
            Texture::Checkerboard(c) => {
                let mut v = c.color0.mesh_attributes();
                v.extend(c.color1.mesh_attributes());
                v
            }
            Texture::Constant(_) | Texture::Bitmap(_) => Vec::new(),
        }
    }
    /// Mitsuba's plastics weigh their sampling by their textures' means, which a mesh
    /// attribute has none of (Mitsuba 3.9.1 refuses them there; so does kestrel).
    pub fn require_mean(&self, p: &crate::xml::props::Plugin, name: &str) -> crate::Result<()> {
        match self {
            Texture::MeshAttribute(_) => Err(p.err(format!(
                "'{name}' cannot be a mesh_attribute here: this BSDF needs the texture's mean (Mitsuba 3 refuses it too)"
            ))),
            _ => Ok(()),
        }
    }
    /// The largest luminance the texture returns anywhere (infinite if unknown).
    pub fn max_luminance(&self) -> f32 {
        match self {
            Texture::Constant(c) => crate::math::luminance(*c).max(0.0),
            Texture::Bitmap(b) => b.max_luminance(),
            Texture::Checkerboard(c) => c.color0.max_luminance().max(c.color1.max_luminance()),
            Texture::MeshAttribute(_) => f32::INFINITY,
        }
    }

    /// How many texels a uv triangle spans along its longest edge (1 for textures
    /// without texels), which sets how finely a textured light is cut for sampling.
    pub fn texel_span(&self, uv: &[Vec2; 3]) -> f32 {
        match self {
            Texture::Bitmap(b) => b.texel_span(uv),
            _ => 1.0,
        }
    }

    /// An upper bound of the (non-negative) luminance over triangle `tri` of `mesh`,
    /// for textures that depend on the triangle rather than the uv: a mesh attribute,
    /// linear over the triangle, is bounded by its corners' channel-wise maximum.
    pub fn luminance_bound_on(&self, mesh: &crate::shape::mesh::Mesh, tri: usize) -> Option<f32> {
        let Texture::MeshAttribute(m) = self else { return None };
        let a = mesh.attributes.iter().find(|a| a.name == m.name)?;
        let v = *mesh.indices.get(tri)?;
        let corners = [Vec2::ZERO, Vec2::X, Vec2::Y].map(|b| (a.at(tri, v, b) * m.scale).max(Spectrum::ZERO));
        Some(crate::math::luminance(corners[0].max(corners[1]).max(corners[2])))
    }

    /// An upper bound of the luminance over a uv triangle, if the texture can give a
    /// useful one cheaply (else the caller uses [`Self::max_luminance`]).
    pub fn luminance_bound(&self, uv: &[Vec2; 3]) -> Option<f32> {
        match self {
            Texture::Constant(c) => Some(crate::math::luminance(*c).max(0.0)),
            Texture::Bitmap(b) => b.luminance_bound(uv),
            Texture::Checkerboard(_) | Texture::MeshAttribute(_) => None,
        }
    }

    pub fn max_value(&self) -> f32 {
        match self {
            Texture::Constant(c) => c.max_element(),
            Texture::Bitmap(b) => b.max_value(),
            Texture::Checkerboard(c) => c.color0.max_value().max(c.color1.max_value()),
            Texture::MeshAttribute(_) => f32::INFINITY,
        }
    }
}
