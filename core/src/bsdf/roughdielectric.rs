//! A rough dielectric interface (frosted glass): microfacet reflection and refraction
//! (Walter et al. 2007), lobes chosen by the Fresnel term of the sampled microfacet.
//!
//! ```xml
//! <bsdf type="roughdielectric">
//!     <string name="distribution" value="beckmann"/>  <!-- or "ggx" -->
//!     <float name="alpha" value="0.1"/>               <!-- or alpha_u and alpha_v -->
//!     <boolean name="sample_visible" value="true"/>
//!     <string name="int_ior" value="bk7"/>
//!     <string name="ext_ior" value="air"/>
//!     <rgb name="specular_reflectance" value="1"/>
//!     <rgb name="specular_transmittance" value="1"/>
//! </bsdf>
//! ```

use super::fresnel::{fresnel_dielectric, reflect_about, refract_about};
use super::microfacet::{Microfacet, MicrofacetParams};
use super::{BsdfSample, ShadingCtx};
use crate::math::{mulsign, Spectrum, Vec2, Vec3};
use crate::texture::Texture;

#[derive(Debug, Clone)]
pub struct RoughDielectric {
    pub microfacet: MicrofacetParams,
    pub eta: f32,
    pub specular_reflectance: Texture,
    pub specular_transmittance: Texture,
}

impl RoughDielectric {
    /// Walter et al.'s widening of the lobe for sampling, only without visible normals.
    fn sample_distr(&self, d: &Microfacet, cos_i: f32) -> Microfacet {
        let mut s = *d;
        if !s.sample_visible {
            let k = 1.2 - 0.2 * cos_i.abs().sqrt();
            s.alpha_u *= k;
            s.alpha_v *= k;
        }
        s
    }
    /// The generalised half vector of (wi, wo), on the side of the macro normal.
    fn half(&self, wi: Vec3, wo: Vec3) -> Option<(Vec3, bool, f32)> {
        let (ci, co) = (wi.z, wo.z);
        if ci == 0.0 || co == 0.0 {
            return None;
        }
        let reflect = ci * co > 0.0;
        let eta = if ci > 0.0 { self.eta } else { 1.0 / self.eta };
        let m = (wi + wo * if reflect { 1.0 } else { eta }).normalize_or_zero();
        if m.z == 0.0 {
            return None;
        }
        let m = mulsign(m, m.z);
        if !(wi.dot(m) * ci > 0.0 && wo.dot(m) * co > 0.0) {
            return None;
        }
        Some((m, reflect, eta))
    }
    pub fn eval(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> Spectrum {
        let Some((m, reflect, eta)) = self.half(wi, wo) else { return Spectrum::ZERO };
        let d = self.microfacet.at(ctx);
        let dv = d.eval(m);
        if dv == 0.0 {
            return Spectrum::ZERO;
        }
        let f = fresnel_dielectric(wi.dot(m), self.eta).0;
        let g = d.g(wi, wo, m);
        if reflect {
            self.specular_reflectance.eval(ctx) * (f * dv * g / (4.0 * wi.z.abs()))
        } else {
            let scale = 1.0 / (eta * eta);
            let (dim, dom) = (wi.dot(m), wo.dot(m));
            let denom = dim + eta * dom;
            let v = (scale * (1.0 - f) * dv * g * eta * eta * dim * dom / (wi.z * denom * denom)).abs();
            self.specular_transmittance.eval(ctx) * v
        }
    }
    pub fn pdf(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> f32 {
        let Some((m, reflect, eta)) = self.half(wi, wo) else { return 0.0 };
        let d = self.microfacet.at(ctx);
        let dwh_dwo = if reflect {
            1.0 / (4.0 * wo.dot(m))
        } else {
            let denom = wi.dot(m) + eta * wo.dot(m);
            eta * eta * wo.dot(m) / (denom * denom)
        };
        let sd = self.sample_distr(&d, wi.z);
        let f = fresnel_dielectric(wi.dot(m), self.eta).0;
        let prob = sd.pdf(mulsign(wi, wi.z), m) * if reflect { f } else { 1.0 - f };
        let p = (prob * dwh_dwo).abs();
        if p.is_finite() {
            p
        } else {
            0.0
        }
    }
    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        let ci = wi.z;
        if ci == 0.0 {
            return None;
        }
        let d = self.microfacet.at(ctx);
        let sd = self.sample_distr(&d, ci);
        let (m, pdf_m) = sd.sample(mulsign(wi, ci), u2);
        // Without visible-normal sampling a microfacet may face away from wi: no path.
        if !(pdf_m > 0.0) || wi.dot(m) * ci <= 0.0 {
            return None;
        }
        let (f, cos_t, eta_it, eta_ti) = fresnel_dielectric(wi.dot(m), self.eta);
        let reflect = u1 <= f;
        let (wo, eta, dwh_dwo, mut weight) = if reflect {
            let wo = reflect_about(wi, m);
            if ci * wo.z <= 0.0 {
                return None;
            }
            (wo, 1.0, 1.0 / (4.0 * wo.dot(m)), self.specular_reflectance.eval(ctx))
        } else {
            let wo = refract_about(wi, m, cos_t, eta_ti);
            if ci * wo.z >= 0.0 {
                return None;
            }
            let denom = wi.dot(m) + eta_it * wo.dot(m);
            (
                wo,
                eta_it,
                eta_it * eta_it * wo.dot(m) / (denom * denom),
                self.specular_transmittance.eval(ctx) * (eta_ti * eta_ti),
            )
        };
        if wo.dot(m) * wo.z <= 0.0 {
            return None;
        }
        let pdf = (pdf_m * if reflect { f } else { 1.0 - f } * dwh_dwo).abs();
        if d.sample_visible {
            weight *= d.smith_g1(wo, m).abs();
        } else {
            // Sampled from the widened lobe: the ratio to the true lobe is not 1.
            weight = self.eval(ctx, wi, wo) / pdf;
        }
        if !(pdf > 0.0) || !pdf.is_finite() || !weight.is_finite() {
            return None;
        }
        Some(BsdfSample { wo, weight, pdf, eta, delta: false, null: false })
    }
    pub fn has_smooth(&self) -> bool {
        true
    }
}

/// `type="roughdielectric"`.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<super::Bsdf> {
    let eta = crate::loader::common::relative_ior(p, "bk7")?;
    let specular_reflectance = b.texture_param(p, "specular_reflectance", 1.0, true)?;
    let specular_transmittance = b.texture_param(p, "specular_transmittance", 1.0, true)?;
    let m = crate::loader::common::microfacet_params(b, p)?;
    Ok(super::Bsdf::RoughDielectric(RoughDielectric {
        microfacet: m,
        eta,
        specular_reflectance,
        specular_transmittance,
    }))
}
