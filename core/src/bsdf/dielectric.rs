//! A smooth dielectric interface (glass, water): specular reflection and refraction,
//! chosen in proportion to the Fresnel reflectance.
//!
//! ```xml
//! <bsdf type="dielectric">
//!     <float name="int_ior" value="1.5"/>       <!-- or a name: "bk7" (default), "water", ... -->
//!     <string name="ext_ior" value="air"/>      <!-- default "air" -->
//!     <rgb name="specular_reflectance" value="1"/>
//!     <rgb name="specular_transmittance" value="1"/>
//! </bsdf>
//! ```
//! Transmitted radiance is scaled by 1 / eta^2 (solid angle compression).

use super::fresnel::fresnel_dielectric;
use super::{BsdfSample, ShadingCtx};
use crate::math::{reflect, Spectrum, Vec2, Vec3};
use crate::texture::Texture;

#[derive(Debug, Clone)]
pub struct Dielectric {
    /// int_ior / ext_ior.
    pub eta: f32,
    pub specular_reflectance: Texture,
    pub specular_transmittance: Texture,
}

impl Dielectric {
    pub fn eval(&self, _: &ShadingCtx, _: Vec3, _: Vec3) -> Spectrum {
        Spectrum::ZERO
    }
    pub fn pdf(&self, _: &ShadingCtx, _: Vec3, _: Vec3) -> f32 {
        0.0
    }
    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, u1: f32, _u2: Vec2) -> Option<BsdfSample> {
        let (r, cos_t, eta_it, eta_ti) = fresnel_dielectric(wi.z, self.eta);
        if u1 <= r {
            let (wo, weight) = self.reflected(ctx, wi);
            Some(BsdfSample { wo, weight, pdf: r, eta: 1.0, delta: true, null: false })
        } else {
            let (wo, weight) = self.refracted(ctx, wi, cos_t, eta_ti);
            Some(BsdfSample { wo, weight, pdf: 1.0 - r, eta: eta_it, delta: true, null: false })
        }
    }

    /// The refraction of `wi`: its direction, its weight (as [`Self::sample`] gives it)
    /// and its probability there (1 - Fresnel reflectance), or None where all is
    /// reflected.
    pub fn transmit(&self, ctx: &ShadingCtx, wi: Vec3) -> Option<(Vec3, Spectrum, f32)> {
        let (r, cos_t, _, eta_ti) = fresnel_dielectric(wi.z, self.eta);
        if !(r < 1.0) {
            return None;
        }
        let (wo, weight) = self.refracted(ctx, wi, cos_t, eta_ti);
        Some((wo, weight, 1.0 - r))
    }

    /// Its reflectance and transmittance where neither is textured.
    pub fn constant_colours(&self) -> Option<(Spectrum, Spectrum)> {
        match (&self.specular_reflectance, &self.specular_transmittance) {
            (Texture::Constant(r), Texture::Constant(t)) => Some((*r, *t)),
            _ => None,
        }
    }

    /// The reflection of `wi`: its direction, weight and probability (the Fresnel
    /// reflectance), or None where nothing is reflected.
    pub fn reflect(&self, ctx: &ShadingCtx, wi: Vec3) -> Option<(Vec3, Spectrum, f32)> {
        let (r, ..) = fresnel_dielectric(wi.z, self.eta);
        let (wo, weight) = self.reflected(ctx, wi);
        (r > 0.0).then_some((wo, weight, r))
    }

    #[inline]
    fn reflected(&self, ctx: &ShadingCtx, wi: Vec3) -> (Vec3, Spectrum) {
        (reflect(wi), self.specular_reflectance.eval(ctx))
    }

    #[inline]
    fn refracted(&self, ctx: &ShadingCtx, wi: Vec3, cos_t: f32, eta_ti: f32) -> (Vec3, Spectrum) {
        let wo = Vec3::new(-eta_ti * wi.x, -eta_ti * wi.y, cos_t);
        (wo, self.specular_transmittance.eval(ctx) * (eta_ti * eta_ti))
    }
    pub fn has_smooth(&self) -> bool {
        false
    }
}

/// `type="dielectric"`.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<super::Bsdf> {
    let eta = crate::loader::common::relative_ior(p, "bk7")?;
    let specular_reflectance = b.texture_param(p, "specular_reflectance", 1.0, true)?;
    let specular_transmittance = b.texture_param(p, "specular_transmittance", 1.0, true)?;
    Ok(super::Bsdf::Dielectric(Dielectric { eta, specular_reflectance, specular_transmittance }))
}
