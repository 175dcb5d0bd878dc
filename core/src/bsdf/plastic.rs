//! A smooth plastic: a diffuse base under a smooth dielectric coating, with the
//! coating's internal reflections (Mitsuba's model).
//!
//! ```xml
//! <bsdf type="plastic">
//!     <rgb name="diffuse_reflectance" value="0.5"/>
//!     <rgb name="specular_reflectance" value="1"/>
//!     <string name="int_ior" value="polypropylene"/>   <!-- default 1.49 -->
//!     <string name="ext_ior" value="air"/>
//!     <boolean name="nonlinear" value="false"/>
//! </bsdf>
//! ```
//! Diffuse part: R_d / (1 - F_dr) * (1 - F(cos_i)) (1 - F(cos_o)) / (pi eta^2) cos_o,
//! with F_dr the coating's diffuse Fresnel reflectance (nonlinear: R_d / (1 - R_d F_dr)).

use super::fresnel::{fresnel_dielectric, fresnel_diffuse_reflectance};
use super::{BsdfSample, ShadingCtx};
use crate::math::{reflect, warp, Spectrum, Vec2, Vec3, INV_PI};
use crate::texture::Texture;

/// Probabilities of sampling the specular and the diffuse lobe of a coated material,
/// given the coating's transmittance `t_i` towards the base (Mitsuba's split, shared by
/// `plastic` and `roughplastic`).
pub fn lobe_probabilities(t_i: f32, specular_sampling_weight: f32) -> (f32, f32) {
    let ps = (1.0 - t_i) * specular_sampling_weight;
    let pd = t_i * (1.0 - specular_sampling_weight);
    let ps = ps / (ps + pd);
    (ps, 1.0 - ps)
}

#[derive(Debug, Clone)]
pub struct Plastic {
    pub eta: f32,
    pub diffuse_reflectance: Texture,
    pub specular_reflectance: Texture,
    pub nonlinear: bool,
    pub fdr_int: f32,
    pub specular_sampling_weight: f32,
}

impl Plastic {
    pub fn new(eta: f32, diffuse: Texture, specular: Texture, nonlinear: bool) -> Self {
        let d_mean = diffuse.mean();
        let s_mean = specular.mean();
        Plastic {
            eta,
            fdr_int: fresnel_diffuse_reflectance(1.0 / eta),
            specular_sampling_weight: s_mean / (d_mean + s_mean),
            diffuse_reflectance: diffuse,
            specular_reflectance: specular,
            nonlinear,
        }
    }
    fn diffuse(&self, ctx: &ShadingCtx) -> Spectrum {
        let d = self.diffuse_reflectance.eval(ctx);
        if self.nonlinear {
            d / (Spectrum::ONE - d * self.fdr_int)
        } else {
            d / (1.0 - self.fdr_int)
        }
    }
    fn probs(&self, t_i: f32) -> (f32, f32) {
        lobe_probabilities(t_i, self.specular_sampling_weight)
    }
    pub fn eval(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> Spectrum {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Spectrum::ZERO;
        }
        let t_i = 1.0 - fresnel_dielectric(wi.z, self.eta).0;
        let t_o = 1.0 - fresnel_dielectric(wo.z, self.eta).0;
        self.diffuse(ctx) * (INV_PI / (self.eta * self.eta) * wo.z * t_i * t_o)
    }
    pub fn pdf(&self, _ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        let t_i = 1.0 - fresnel_dielectric(wi.z, self.eta).0;
        self.probs(t_i).1 * warp::cosine_hemisphere_pdf(wo)
    }
    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        if wi.z <= 0.0 {
            return None;
        }
        let t_i = 1.0 - fresnel_dielectric(wi.z, self.eta).0;
        let (ps, pd) = self.probs(t_i);
        if u1 < ps {
            let weight = self.specular_reflectance.eval(ctx) * ((1.0 - t_i) / ps);
            Some(BsdfSample { wo: reflect(wi), weight, pdf: ps, eta: 1.0, delta: true, null: false })
        } else {
            let wo = warp::square_to_cosine_hemisphere(u2);
            if wo.z <= 0.0 {
                return None;
            }
            let t_o = 1.0 - fresnel_dielectric(wo.z, self.eta).0;
            let weight = self.diffuse(ctx) * (t_i * t_o / (self.eta * self.eta) / pd);
            Some(BsdfSample {
                wo,
                weight,
                pdf: pd * warp::cosine_hemisphere_pdf(wo),
                eta: 1.0,
                delta: false,
                null: false,
            })
        }
    }
    pub fn has_smooth(&self) -> bool {
        true
    }
}

/// The diffuse and specular reflectance every plastic reads (defaults 0.5 and 1), each
/// with a mean, which the plastics' lobe sampling weights need.
pub fn reflectances<'a>(
    b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
) -> crate::Result<(Texture, Texture)> {
    let diffuse = b.texture_param(p, "diffuse_reflectance", 0.5, true)?;
    let specular = b.texture_param(p, "specular_reflectance", 1.0, true)?;
    diffuse.require_mean(p, "diffuse_reflectance")?;
    specular.require_mean(p, "specular_reflectance")?;
    Ok((diffuse, specular))
}

/// `type="plastic"` (and the shared part of `roughplastic`): eta, diffuse and specular
/// reflectance, nonlinear.
pub fn load_common<'a>(
    b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
) -> crate::Result<(f32, Texture, Texture, bool)> {
    let eta = crate::loader::common::relative_ior(p, "polypropylene")?;
    let (diffuse, specular) = reflectances(b, p)?;
    Ok((eta, diffuse, specular, p.bool_or("nonlinear", false)?))
}

/// `type="plastic"`.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<super::Bsdf> {
    let (eta, diffuse, specular, nonlinear) = load_common(b, p)?;
    Ok(super::Bsdf::Plastic(Plastic::new(eta, diffuse, specular, nonlinear)))
}
