//! A smooth conductor: a perfect mirror with the Fresnel reflectance of a metal.
//!
//! ```xml
//! <bsdf type="conductor">
//!     <string name="material" value="Au"/>      <!-- or eta and k (colours or textures); default "none" (F = 1) -->
//!     <rgb name="eta" value="0.2, 0.9, 1.1"/>
//!     <rgb name="k" value="3.9, 2.4, 2.1"/>
//!     <rgb name="specular_reflectance" value="1"/>
//! </bsdf>
//! ```

use super::fresnel::fresnel_conductor;
use super::{BsdfSample, ShadingCtx};
use crate::math::{reflect, Spectrum, Vec2, Vec3};
use crate::texture::Texture;

#[derive(Debug, Clone)]
pub struct Conductor {
    /// Complex IOR (textures, as Mitsuba allows).
    pub eta: Texture,
    pub k: Texture,
    pub specular_reflectance: Texture,
}

impl Conductor {
    pub fn eval(&self, _: &ShadingCtx, _: Vec3, _: Vec3) -> Spectrum {
        Spectrum::ZERO
    }
    pub fn pdf(&self, _: &ShadingCtx, _: Vec3, _: Vec3) -> f32 {
        0.0
    }
    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, _u1: f32, _u2: Vec2) -> Option<BsdfSample> {
        if wi.z <= 0.0 {
            return None;
        }
        let weight =
            self.specular_reflectance.eval(ctx) * fresnel_conductor(wi.z, self.eta.eval(ctx), self.k.eval(ctx));
        Some(BsdfSample { wo: reflect(wi), weight, pdf: 1.0, eta: 1.0, delta: true, null: false })
    }
    pub fn has_smooth(&self) -> bool {
        false
    }
}

/// `type="conductor"`.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<super::Bsdf> {
    let (eta, k) = crate::loader::common::conductor_ior(b, p)?;
    let specular_reflectance = b.texture_param(p, "specular_reflectance", 1.0, true)?;
    Ok(super::Bsdf::Conductor(Conductor { eta, k, specular_reflectance }))
}
