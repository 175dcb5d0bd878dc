//! Mitsuba's polarized plastic, as its RGB variants render it (no polarization): a
//! rough dielectric reflection added to a Lambertian base attenuated by the two
//! smooth refractions into and out of the coating.
//!
//! ```xml
//! <bsdf type="pplastic">
//!     <rgb name="diffuse_reflectance" value="0.5"/>
//!     <rgb name="specular_reflectance" value="1"/>
//!     <string name="distribution" value="beckmann"/>   <!-- or "ggx" -->
//!     <float name="alpha" value="0.1"/>                <!-- or alpha_u, alpha_v; may be textures -->
//!     <boolean name="sample_visible" value="true"/>
//!     <string name="int_ior" value="polypropylene"/>
//!     <string name="ext_ior" value="air"/>
//! </bsdf>
//! ```
//! f cos = s F(wi.h) D G / (4 cos_i) + (1 - F(cos_i)) (1 - F(cos_o)) R_d cos_o / pi.
//! Unlike `plastic`, light is not reflected back and forth under the coating, so the
//! model neither conserves nor creates energy exactly.

use super::fresnel::{fresnel_dielectric, reflect_about};
use super::microfacet::MicrofacetParams;
use super::{BsdfSample, ShadingCtx};
use crate::math::{warp, Spectrum, Vec2, Vec3, INV_PI};
use crate::texture::Texture;

#[derive(Debug, Clone)]
pub struct PPlastic {
    pub microfacet: MicrofacetParams,
    pub eta: f32,
    pub diffuse_reflectance: Texture,
    pub specular_reflectance: Texture,
    /// Mean specular over (mean diffuse + mean specular), as Mitsuba.
    pub specular_sampling_weight: f32,
}

impl PPlastic {
    pub fn eval(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> Spectrum {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Spectrum::ZERO;
        }
        let d = self.microfacet.at(ctx);
        let h = (wi + wo).normalize();
        let f = fresnel_dielectric(wi.dot(h), self.eta).0;
        let specular = self.specular_reflectance.eval(ctx) * (f * d.eval(h) * d.g(wi, wo, h) / (4.0 * wi.z));
        let (ri, ro) = (fresnel_dielectric(wi.z, self.eta).0, fresnel_dielectric(wo.z, self.eta).0);
        let diffuse = self.diffuse_reflectance.eval(ctx) * ((1.0 - ro) * (1.0 - ri) * INV_PI * wo.z);
        specular + diffuse
    }

    pub fn pdf(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        let d = self.microfacet.at(ctx);
        let h = (wi + wo).normalize();
        let p_spec = if wi.dot(h) <= 0.0 || wo.dot(h) <= 0.0 {
            0.0
        } else if d.sample_visible {
            d.eval(h) * d.smith_g1(wi, h) / (4.0 * wi.z)
        } else {
            d.pdf(wi, h) / (4.0 * wo.dot(h))
        };
        let w = self.specular_sampling_weight;
        w * p_spec + (1.0 - w) * warp::cosine_hemisphere_pdf(wo)
    }

    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        if wi.z <= 0.0 {
            return None;
        }
        let wo = if u1 < self.specular_sampling_weight {
            reflect_about(wi, self.microfacet.at(ctx).sample(wi, u2).0)
        } else {
            warp::square_to_cosine_hemisphere(u2)
        };
        let pdf = self.pdf(ctx, wi, wo);
        if !(pdf > 0.0) || !pdf.is_finite() {
            return None;
        }
        Some(BsdfSample { wo, weight: self.eval(ctx, wi, wo) / pdf, pdf, eta: 1.0, delta: false, null: false })
    }

    pub fn has_smooth(&self) -> bool {
        true
    }
}

/// `type="pplastic"`.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<super::Bsdf> {
    let m = crate::loader::common::microfacet_params(b, p)?;
    let int_ior = crate::loader::common::ior(p, "int_ior", "polypropylene")?;
    let ext_ior = crate::loader::common::ior(p, "ext_ior", "air")?;
    if int_ior == ext_ior {
        return Err(p.err("the interior and exterior indices of refraction must differ, as Mitsuba requires"));
    }
    let (diffuse, specular) = super::plastic::reflectances(b, p)?;
    let (d_mean, s_mean) = (diffuse.mean(), specular.mean());
    Ok(super::Bsdf::PPlastic(Box::new(PPlastic {
        microfacet: m,
        eta: int_ior / ext_ior,
        diffuse_reflectance: diffuse,
        specular_reflectance: specular,
        specular_sampling_weight: if d_mean + s_mean > 0.0 { s_mean / (d_mean + s_mean) } else { 0.5 },
    })))
}
