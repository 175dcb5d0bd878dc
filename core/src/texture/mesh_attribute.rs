//! A mesh's own per-vertex or per-face data as a texture (PLY colours and properties,
//! serialized colours).
//!
//! ```xml
//! <texture type="mesh_attribute" name="reflectance">
//!     <string name="name" value="vertex_color"/>   <!-- vertex_NAME or face_NAME -->
//!     <float name="scale" value="1"/>
//! </texture>
//! ```
//! As Mitsuba 3.9.1: vertex data is interpolated by the hit's barycentrics, face data
//! is the triangle's; a colour gives its three channels, a 1-channel attribute the
//! same value in each, times `scale`. Read as a scalar (a roughness, a weight) a
//! 1-channel attribute gives its value; a 3-channel one gives its luminance, where
//! Mitsuba stops with an error. Every shape whose BSDF reads the attribute must have
//! it: the loader checks (Mitsuba finds out while rendering).

use crate::bsdf::ShadingCtx;
use crate::math::Spectrum;

#[derive(Debug, Clone)]
pub struct MeshAttributeTexture {
    pub name: String,
    pub scale: f32,
}

impl MeshAttributeTexture {
    pub fn eval(&self, ctx: &ShadingCtx) -> Spectrum {
        let Some(mesh) = ctx.mesh else { return Spectrum::ZERO };
        let Some(a) = mesh.attributes.iter().find(|a| a.name == self.name) else { return Spectrum::ZERO };
        let tri = ctx.prim as usize;
        let Some(&v) = mesh.indices.get(tri) else { return Spectrum::ZERO };
        a.at(tri, v, ctx.bary) * self.scale
    }
    pub fn eval_1(&self, ctx: &ShadingCtx) -> f32 {
        crate::math::luminance(self.eval(ctx))
    }
}

/// `type="mesh_attribute"`: `name` (required) and `scale`.
pub fn load<'a>(
    _b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
    _bounded: bool,
) -> crate::Result<super::Texture> {
    let (name, loc) =
        p.string("name")?.ok_or_else(|| p.err("needs <string name=\"name\"> (vertex_NAME or face_NAME)"))?;
    if !(name.starts_with("vertex_") || name.starts_with("face_")) {
        return Err(crate::Error::at(loc, format!("mesh attribute '{name}' must start with vertex_ or face_")));
    }
    let scale = p.float_or("scale", 1.0)?;
    if !scale.is_finite() {
        return Err(p.err("'scale' must be finite"));
    }
    Ok(super::Texture::MeshAttribute(Box::new(MeshAttributeTexture { name: name.to_string(), scale })))
}
