//! Lambertian reflection, one-sided (front side only, like Mitsuba's `diffuse`).
//!
//! ```xml
//! <bsdf type="diffuse">
//!     <rgb name="reflectance" value="0.5"/>   <!-- or a texture; default 0.5 -->
//! </bsdf>
//! ```
//! f = reflectance / pi; sampled cosine-weighted, so the weight is the reflectance.

use super::{BsdfSample, ShadingCtx};
use crate::math::{warp, Spectrum, Vec2, Vec3, INV_PI};
use crate::texture::Texture;

#[derive(Debug, Clone)]
pub struct Diffuse {
    pub reflectance: Texture,
}

impl Diffuse {
    pub fn eval(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> Spectrum {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Spectrum::ZERO;
        }
        self.reflectance.eval(ctx) * (INV_PI * wo.z)
    }
    pub fn pdf(&self, _ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 {
            return 0.0;
        }
        warp::cosine_hemisphere_pdf(wo)
    }
    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, _u1: f32, u2: Vec2) -> Option<BsdfSample> {
        if wi.z <= 0.0 {
            return None;
        }
        let wo = warp::square_to_cosine_hemisphere(u2);
        let pdf = warp::cosine_hemisphere_pdf(wo);
        if pdf <= 0.0 {
            return None;
        }
        Some(BsdfSample { wo, weight: self.reflectance.eval(ctx), pdf, eta: 1.0, delta: false, null: false })
    }
    pub fn has_smooth(&self) -> bool {
        true
    }
}

/// `type="diffuse"`.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<super::Bsdf> {
    Ok(super::Bsdf::Diffuse(Diffuse { reflectance: b.texture_param(p, "reflectance", 0.5, true)? }))
}
