//! The thin principled BSDF (Burley 2015), as Mitsuba 3.9.1's `principledthin`: a
//! two-sided sheet (leaves, paper, cloth) with a principled diffuse base, a GGX
//! specular reflection and an unbent GGX transmission (roughness scaled by eta) and a
//! Lambertian transmission.
//!
//! ```xml
//! <bsdf type="principledthin">
//!     <rgb name="base_color" value="0.5"/>      <!-- every parameter but the rates -->
//!     <float name="roughness" value="0.5"/>     <!-- may be a texture              -->
//!     <float name="anisotropic" value="0"/>
//!     <float name="spec_trans" value="0"/>
//!     <float name="eta" value="1.5"/>
//!     <float name="spec_tint" value="0"/>
//!     <float name="sheen" value="0"/>
//!     <float name="sheen_tint" value="0"/>
//!     <float name="flatness" value="0"/>
//!     <float name="diff_trans" value="0"/>      <!-- 0 to 2 -->
//!     <float name="specular_reflectance_sampling_rate" value="1"/>
//!     <float name="specular_transmittance_sampling_rate" value="1"/>
//!     <float name="diffuse_reflectance_sampling_rate" value="1"/>
//!     <float name="diffuse_transmittance_sampling_rate" value="1"/>
//! </bsdf>
//! ```
//! The sheet is symmetric: a `wi` below the surface is handled as its mirror above.

use super::fresnel::{fresnel_dielectric, reflect_about};
use super::microfacet::Microfacet;
use super::principled_common::*;
use super::{BsdfSample, ShadingCtx};
use crate::math::{mulsign, warp, Spectrum, Vec2, Vec3};
use crate::texture::Texture;

#[derive(Debug, Clone)]
pub struct PrincipledThin {
    pub base_color: Texture,
    pub roughness: Texture,
    pub anisotropic: Texture,
    pub spec_trans: Texture,
    pub eta: Texture,
    pub spec_tint: Texture,
    pub sheen: Texture,
    pub sheen_tint: Texture,
    pub flatness: Texture,
    pub diff_trans: Texture,
    pub spec_reflect_rate: f32,
    pub spec_trans_rate: f32,
    pub diff_reflect_rate: f32,
    pub diff_trans_rate: f32,
    pub has: Lobes,
}

/// Which optional parameters were given as non-zero (Mitsuba skips the others).
#[derive(Debug, Clone, Copy, Default)]
pub struct Lobes {
    pub anisotropic: bool,
    pub spec_trans: bool,
    pub spec_tint: bool,
    pub sheen: bool,
    pub sheen_tint: bool,
    pub flatness: bool,
    pub diff_trans: bool,
}

struct Point {
    anisotropic: f32,
    roughness: f32,
    spec_trans: f32,
    /// `diff_trans` / 2, in [0, 1].
    diff_trans: f32,
}

/// Lobe probabilities: specular reflection and transmission, diffuse reflection and
/// transmission.
struct Probs([f32; 4]);

impl PrincipledThin {
    fn point(&self, ctx: &ShadingCtx) -> Point {
        Point {
            anisotropic: optional(self.has.anisotropic, &self.anisotropic, ctx),
            roughness: self.roughness.eval_1(ctx),
            spec_trans: optional(self.has.spec_trans, &self.spec_trans, ctx),
            diff_trans: optional(self.has.diff_trans, &self.diff_trans, ctx) / 2.0,
        }
    }
    fn reflect_distr(&self, p: &Point) -> Microfacet {
        ggx(p.anisotropic, p.roughness, self.has.anisotropic)
    }
    /// Transmission's roughness scaled by the sheet's IOR (Burley 2015, figure 15).
    fn trans_distr(&self, p: &Point, eta: f32) -> Microfacet {
        ggx(p.anisotropic, (0.65 * eta - 0.35) * p.roughness, self.has.anisotropic)
    }
    fn probs(&self, p: &Point) -> Probs {
        let st = if self.has.spec_trans { p.spec_trans } else { 0.0 };
        let mut w = [
            st * self.spec_reflect_rate / 2.0,
            st * self.spec_trans_rate / 2.0,
            self.diff_reflect_rate * (1.0 - p.spec_trans) * (1.0 - p.diff_trans),
            if self.has.diff_trans { self.diff_trans_rate * (1.0 - p.spec_trans) * p.diff_trans } else { 0.0 },
        ];
        let total: f32 = w.iter().sum();
        let inv = if total > 0.0 { 1.0 / total } else { 0.0 };
        w.iter_mut().for_each(|x| *x *= inv);
        Probs(w)
    }

    /// wi and wo mirrored so that wi is above, and the half vector of wi and wo's
    /// mirror above the sheet.
    fn frame(wi: Vec3, wo: Vec3) -> Option<(Vec3, Vec3, Vec3)> {
        let (wi, wo) = (mulsign(wi, wi.z), mulsign(wo, wi.z));
        let wh = (wi + Vec3::new(wo.x, wo.y, wo.z.abs())).normalize();
        wh.is_finite().then_some((wi, wo, wh))
    }

    pub fn eval(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> Spectrum {
        if wi.z == 0.0 {
            return Spectrum::ZERO;
        }
        let Some((wi, wo, wh)) = Self::frame(wi, wo) else { return Spectrum::ZERO };
        let p = self.point(ctx);
        let eta = self.eta.eval_1(ctx);
        let base = self.base_color.eval(ctx);
        let (ci, co) = (wi.z, wo.z);
        let (reflect, refract) = (co > 0.0, co < 0.0);
        let mut value = Spectrum::ZERO;
        if self.has.spec_trans {
            let f = fresnel_dielectric(wi.dot(wh), eta).0;
            if p.spec_trans > 0.0 && reflect && mac_mic_compatible(wh, wi, wo, ci, true) {
                let spec_tint = optional(self.has.spec_tint, &self.spec_tint, ctx);
                let schlick = if self.has.spec_tint {
                    let f0 = tint(base, crate::math::luminance(base)) * schlick_r0(eta);
                    calc_schlick(f0, wi.dot(wh), eta)
                } else {
                    Spectrum::ZERO
                };
                let f_thin = Spectrum::splat(f) + (schlick - Spectrum::splat(f)) * spec_tint;
                let d = self.reflect_distr(&p);
                value += f_thin * (p.spec_trans * d.eval(wh) * d.g(wi, wo, wh) / (4.0 * ci));
            }
            if p.spec_trans > 0.0 && refract && mac_mic_compatible(wh, wi, wo, ci, false) {
                let d = self.trans_distr(&p, eta);
                value += base * (p.spec_trans * (1.0 - f) * d.eval(wh) * d.g(wi, wo, wh) / (4.0 * ci));
            }
        }
        if reflect && p.spec_trans < 1.0 && p.diff_trans < 1.0 {
            let flatness = self.has.flatness.then(|| self.flatness.eval_1(ctx));
            let cos_d = wh.dot(wo);
            let lobe = (1.0 - p.spec_trans) * (1.0 - p.diff_trans) * co;
            value += base * (lobe * diffuse_response(ci, co, cos_d, p.roughness, flatness));
            let sheen = optional(self.has.sheen, &self.sheen, ctx);
            if self.has.sheen && sheen > 0.0 {
                let tint = self.has.sheen_tint.then(|| self.sheen_tint.eval_1(ctx));
                value += sheen_color(base, tint) * (sheen * lobe * schlick_weight(cos_d.abs()));
            }
        }
        if self.has.diff_trans && refract && p.spec_trans < 1.0 && p.diff_trans > 0.0 {
            value += base * ((1.0 - p.spec_trans) * p.diff_trans * crate::math::INV_PI * co.abs());
        }
        value.max(Spectrum::ZERO)
    }

    pub fn pdf(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z == 0.0 {
            return 0.0;
        }
        let Some((wi, wo, wh)) = Self::frame(wi, wo) else { return 0.0 };
        let p = self.point(ctx);
        let [p_sr, p_st, p_dr, p_dt] = self.probs(&p).0;
        let (reflect, refract) = (wo.z > 0.0, wo.z < 0.0);
        let mut pdf = 0.0;
        if self.has.spec_trans {
            let wo_r = Vec3::new(wo.x, wo.y, wo.z.abs());
            let dwh_dwo = (1.0 / (4.0 * wo_r.dot(wh))).abs();
            if reflect && mac_mic_compatible(wh, wi, wo, wi.z, true) {
                pdf += p_sr * self.reflect_distr(&p).pdf(wi, wh) * dwh_dwo;
            }
            if refract && mac_mic_compatible(wh, wi, wo, wi.z, false) {
                let eta = self.eta.eval_1(ctx);
                pdf += p_st * self.trans_distr(&p, eta).pdf(wi, wh) * dwh_dwo;
            }
        }
        if reflect {
            pdf += p_dr * warp::cosine_hemisphere_pdf(wo);
        }
        if self.has.diff_trans && refract {
            pdf += p_dt * warp::cosine_hemisphere_pdf(-wo);
        }
        if pdf.is_finite() {
            pdf.max(0.0)
        } else {
            0.0
        }
    }

    pub fn sample(&self, ctx: &ShadingCtx, wi_in: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        let ci = wi_in.z;
        if ci == 0.0 {
            return None;
        }
        let wi = mulsign(wi_in, ci);
        let p = self.point(ctx);
        let [p_sr, p_st, p_dr, _] = self.probs(&p).0;
        let wo = if u1 < p_sr {
            let (m, _) = self.reflect_distr(&p).sample(wi, u2);
            let wo = reflect_about(wi, m);
            if wo.z <= 0.0 || !mac_mic_compatible(m, wi, wo, wi.z, true) {
                return None;
            }
            wo
        } else if u1 < p_sr + p_st {
            let (m, _) = self.trans_distr(&p, self.eta.eval_1(ctx)).sample(wi, u2);
            // No bending through a thin sheet: reflect, then cross to the other side.
            let r = reflect_about(wi, m);
            let wo = Vec3::new(r.x, r.y, -r.z);
            if wo.z >= 0.0 || !mac_mic_compatible(m, wi, wo, wi.z, false) {
                return None;
            }
            wo
        } else if u1 < p_sr + p_st + p_dr {
            warp::square_to_cosine_hemisphere(u2)
        } else if self.has.diff_trans {
            -warp::square_to_cosine_hemisphere(u2)
        } else {
            return None;
        };
        let wo = mulsign(wo, ci);
        let pdf = self.pdf(ctx, wi_in, wo);
        if !(pdf > 0.0) {
            return None;
        }
        let weight = self.eval(ctx, wi_in, wo) / pdf;
        Some(BsdfSample { wo, weight, pdf, eta: 1.0, delta: false, null: false })
    }

    pub fn has_smooth(&self) -> bool {
        true
    }

    pub fn textures(&self) -> [&Texture; 10] {
        [
            &self.base_color,
            &self.roughness,
            &self.anisotropic,
            &self.spec_trans,
            &self.eta,
            &self.spec_tint,
            &self.sheen,
            &self.sheen_tint,
            &self.flatness,
            &self.diff_trans,
        ]
    }
}

/// `type="principledthin"`.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<super::Bsdf> {
    let mut t = |name: &str, default: f32, bounded: bool| b.texture_param(p, name, default, bounded);
    let base_color = t("base_color", 0.5, true)?;
    let roughness = t("roughness", 0.5, false)?;
    let anisotropic = t("anisotropic", 0.0, false)?;
    let spec_trans = t("spec_trans", 0.0, false)?;
    let eta = t("eta", 1.5, false)?;
    let spec_tint = t("spec_tint", 0.0, false)?;
    let sheen = t("sheen", 0.0, false)?;
    let sheen_tint = t("sheen_tint", 0.0, false)?;
    let flatness = t("flatness", 0.0, false)?;
    let diff_trans = t("diff_trans", 0.0, false)?;
    if let Texture::Constant(c) = &eta {
        if !(c.x > 0.0) || !c.x.is_finite() {
            return Err(p.err(format!("eta must be positive and finite, got {}", c.x)));
        }
    }
    let has = Lobes {
        anisotropic: given(&anisotropic),
        spec_trans: given(&spec_trans),
        spec_tint: given(&spec_tint),
        sheen: given(&sheen),
        sheen_tint: given(&sheen_tint),
        flatness: given(&flatness),
        diff_trans: given(&diff_trans),
    };
    Ok(super::Bsdf::PrincipledThin(Box::new(PrincipledThin {
        base_color,
        roughness,
        anisotropic,
        spec_trans,
        eta,
        spec_tint,
        sheen,
        sheen_tint,
        flatness,
        diff_trans,
        spec_reflect_rate: sampling_rate(p, "specular_reflectance_sampling_rate")?,
        spec_trans_rate: sampling_rate(p, "specular_transmittance_sampling_rate")?,
        diff_reflect_rate: sampling_rate(p, "diffuse_reflectance_sampling_rate")?,
        diff_trans_rate: sampling_rate(p, "diffuse_transmittance_sampling_rate")?,
        has,
    })))
}
