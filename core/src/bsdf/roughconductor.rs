//! A rough conductor: Cook-Torrance microfacet reflection with conductor Fresnel.
//!
//! ```xml
//! <bsdf type="roughconductor">
//!     <string name="distribution" value="beckmann"/>  <!-- or "ggx" -->
//!     <float name="alpha" value="0.1"/>               <!-- or alpha_u and alpha_v -->
//!     <boolean name="sample_visible" value="true"/>
//!     <string name="material" value="Cu"/>            <!-- or eta and k (colours or textures); default "none" -->
//!     <rgb name="specular_reflectance" value="1"/>
//! </bsdf>
//! ```
//! f cos = F(wi.m) D(m) G(wi, wo) / (4 cos_i), m the half vector.

use super::fresnel::{fresnel_conductor, reflect_about};
use super::microfacet::MicrofacetParams;
use super::{BsdfSample, ShadingCtx};
use crate::math::{Spectrum, Vec2, Vec3};
use crate::texture::Texture;

#[derive(Debug, Clone)]
pub struct RoughConductor {
    pub microfacet: MicrofacetParams,
    /// Complex IOR (textures, as Mitsuba allows).
    pub eta: Texture,
    pub k: Texture,
    pub specular_reflectance: Texture,
}

impl RoughConductor {
    pub fn eval(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> Spectrum {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Spectrum::ZERO;
        }
        let d = self.microfacet.at(ctx);
        let h = (wi + wo).normalize();
        let dv = d.eval(h);
        if dv == 0.0 {
            return Spectrum::ZERO;
        }
        let value = dv * d.g(wi, wo, h) / (4.0 * wi.z);
        fresnel_conductor(wi.dot(h), self.eta.eval(ctx), self.k.eval(ctx)) * self.specular_reflectance.eval(ctx) * value
    }
    pub fn pdf(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        let d = self.microfacet.at(ctx);
        let h = (wi + wo).normalize();
        if d.sample_visible {
            d.eval(h) * d.smith_g1(wi, h) / (4.0 * wi.z)
        } else {
            d.pdf(wi, h) / (4.0 * wo.dot(h))
        }
    }
    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, _u1: f32, u2: Vec2) -> Option<BsdfSample> {
        if wi.z <= 0.0 {
            return None;
        }
        let d = self.microfacet.at(ctx);
        let (m, pdf_m) = d.sample(wi, u2);
        let wo = reflect_about(wi, m);
        if wo.z <= 0.0 || !(pdf_m > 0.0) {
            return None;
        }
        let pdf = pdf_m / (4.0 * wo.dot(m));
        let g = if d.sample_visible { d.smith_g1(wo, m) } else { d.g(wi, wo, m) * wi.dot(m) / (wi.z * m.z) };
        let weight = fresnel_conductor(wi.dot(m), self.eta.eval(ctx), self.k.eval(ctx))
            * self.specular_reflectance.eval(ctx)
            * g;
        if !(pdf > 0.0) || !pdf.is_finite() {
            return None;
        }
        Some(BsdfSample { wo, weight, pdf, eta: 1.0, delta: false, null: false })
    }
    pub fn has_smooth(&self) -> bool {
        true
    }
}

/// `type="roughconductor"`.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<super::Bsdf> {
    let m = crate::loader::common::microfacet_params(b, p)?;
    let (eta, k) = crate::loader::common::conductor_ior(b, p)?;
    let specular_reflectance = b.texture_param(p, "specular_reflectance", 1.0, true)?;
    Ok(super::Bsdf::RoughConductor(RoughConductor { microfacet: m, eta, k, specular_reflectance }))
}
