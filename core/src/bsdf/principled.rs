//! Disney's principled BSDF (Burley 2012, 2015), as Mitsuba 3.9.1's `principled`:
//! a diffuse base with retro-reflection, fake subsurface and sheen, a GGX specular
//! lobe whose Fresnel blends dielectric, metallic and tinted responses, a GGX
//! transmission lobe and a GTR1 clearcoat.
//!
//! ```xml
//! <bsdf type="principled">
//!     <rgb name="base_color" value="0.5"/>        <!-- every parameter but eta,   -->
//!     <float name="roughness" value="0.5"/>       <!-- specular and the rates may -->
//!     <float name="anisotropic" value="0"/>       <!-- be a texture               -->
//!     <float name="metallic" value="0"/>
//!     <float name="spec_trans" value="0"/>
//!     <float name="specular" value="0.5"/>        <!-- or eta (not both)          -->
//!     <float name="spec_tint" value="0"/>
//!     <float name="sheen" value="0"/>
//!     <float name="sheen_tint" value="0"/>
//!     <float name="flatness" value="0"/>
//!     <float name="clearcoat" value="0"/>
//!     <float name="clearcoat_gloss" value="0"/>
//!     <float name="diffuse_reflectance_sampling_rate" value="1"/>
//!     <float name="main_specular_sampling_rate" value="1"/>
//!     <float name="clearcoat_sampling_rate" value="1"/>
//! </bsdf>
//! ```
//! Lobes are picked by Mitsuba's weights: the specular share splits between reflection
//! and transmission by the Fresnel term of the sampled microfacet, which is the half
//! vector `pdf` finds again, and the shares of the diffuse and clearcoat lobes do not
//! depend on it, so `sample` and `pdf` agree.

use super::fresnel::{fresnel_dielectric, reflect_about, refract_about};
use super::microfacet::Microfacet;
use super::principled_common::*;
use super::{BsdfSample, ShadingCtx};
use crate::math::{mulsign, warp, Spectrum, Vec2, Vec3};
use crate::texture::Texture;

#[derive(Debug, Clone)]
pub struct Principled {
    pub base_color: Texture,
    pub roughness: Texture,
    pub anisotropic: Texture,
    pub metallic: Texture,
    pub spec_trans: Texture,
    pub spec_tint: Texture,
    pub sheen: Texture,
    pub sheen_tint: Texture,
    pub flatness: Texture,
    pub clearcoat: Texture,
    pub clearcoat_gloss: Texture,
    /// Interior over exterior IOR (from `eta` or `specular`).
    pub eta: f32,
    pub diffuse_rate: f32,
    pub specular_rate: f32,
    pub clearcoat_rate: f32,
    pub has: Lobes,
}

/// Which optional parameters were given as non-zero (Mitsuba skips the others).
#[derive(Debug, Clone, Copy, Default)]
pub struct Lobes {
    pub anisotropic: bool,
    pub metallic: bool,
    pub spec_trans: bool,
    pub spec_tint: bool,
    pub sheen: bool,
    pub sheen_tint: bool,
    pub flatness: bool,
    pub clearcoat: bool,
}

/// The parameters at one shading point that lobe selection needs.
struct Point {
    distr: Microfacet,
    metallic: f32,
    clearcoat: f32,
    /// (1 - metallic)(1 - spec_trans): the diffuse base's weight.
    brdf: f32,
    /// (1 - metallic) spec_trans: the transmission lobe's weight.
    bsdf: f32,
}

/// Lobe probabilities (specular reflection, specular transmission, clearcoat, diffuse).
struct Probs {
    spec_reflect: f32,
    spec_trans: f32,
    clearcoat: f32,
    diffuse: f32,
}

impl Principled {
    fn point(&self, ctx: &ShadingCtx) -> Point {
        let roughness = self.roughness.eval_1(ctx);
        let anisotropic = optional(self.has.anisotropic, &self.anisotropic, ctx);
        let spec_trans = optional(self.has.spec_trans, &self.spec_trans, ctx);
        let metallic = optional(self.has.metallic, &self.metallic, ctx);
        let clearcoat = optional(self.has.clearcoat, &self.clearcoat, ctx);
        Point {
            distr: ggx(anisotropic, roughness, self.has.anisotropic),
            metallic,
            clearcoat,
            brdf: (1.0 - metallic) * (1.0 - spec_trans),
            bsdf: (1.0 - metallic) * spec_trans,
        }
    }

    /// Mitsuba's lobe weights, normalised; `f` is the dielectric Fresnel term.
    fn probs(&self, p: &Point, front: bool, f: f32) -> Probs {
        let mut r = if front {
            Probs {
                spec_reflect: self.specular_rate * (1.0 - p.bsdf * (1.0 - f)),
                spec_trans: if self.has.spec_trans { self.specular_rate * p.bsdf * (1.0 - f) } else { 0.0 },
                clearcoat: if self.has.clearcoat { 0.25 * p.clearcoat * self.clearcoat_rate } else { 0.0 },
                diffuse: p.brdf * self.diffuse_rate,
            }
        } else {
            Probs {
                spec_reflect: f,
                spec_trans: if self.has.spec_trans { 1.0 - f } else { 0.0 },
                clearcoat: 0.0,
                diffuse: 0.0,
            }
        };
        let total = r.spec_reflect + r.spec_trans + r.clearcoat + r.diffuse;
        let inv = if total > 0.0 { 1.0 / total } else { 0.0 };
        r.spec_reflect *= inv;
        r.spec_trans *= inv;
        r.clearcoat *= inv;
        r.diffuse *= inv;
        r
    }

    /// The half vector of (wi, wo), turned to the outside, and whether wo is reflected.
    fn half(&self, wi: Vec3, wo: Vec3) -> Option<(Vec3, bool, f32)> {
        let reflect = wi.z * wo.z > 0.0;
        let eta_path = if wi.z > 0.0 { self.eta } else { 1.0 / self.eta };
        let wh = (wi + wo * if reflect { 1.0 } else { eta_path }).normalize();
        if !wh.is_finite() {
            return None;
        }
        Some((mulsign(wh, wh.z), reflect, eta_path))
    }

    pub fn eval(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> Spectrum {
        let (ci, co) = (wi.z, wo.z);
        if ci == 0.0 {
            return Spectrum::ZERO;
        }
        let Some((wh, reflect, eta_path)) = self.half(wi, wo) else { return Spectrum::ZERO };
        let refract = ci * co < 0.0;
        let front = ci > 0.0;
        let p = self.point(ctx);
        let base = self.base_color.eval(ctx);
        let (f, ..) = fresnel_dielectric(wi.dot(wh), self.eta);
        let refl_ok = mac_mic_compatible(wh, wi, wo, ci, true);
        let d = p.distr.eval(wh);
        let g = p.distr.g(wi, wo, wh);
        let mut value = Spectrum::ZERO;

        if reflect && refl_ok && f > 0.0 {
            let fp = if front {
                let cos = wi.dot(wh);
                let eta_it = if cos >= 0.0 { self.eta } else { 1.0 / self.eta };
                let spec_tint = optional(self.has.spec_tint, &self.spec_tint, ctx);
                let mut schlick = Spectrum::ZERO;
                if self.has.metallic {
                    schlick += calc_schlick(base, cos, self.eta) * p.metallic;
                }
                if self.has.spec_tint {
                    let f0 = tint(base, crate::math::luminance(base)) * schlick_r0(eta_it);
                    schlick += calc_schlick(f0, cos, self.eta) * ((1.0 - p.metallic) * spec_tint);
                }
                Spectrum::splat((1.0 - p.metallic) * (1.0 - spec_tint) * f) + schlick
            } else {
                Spectrum::splat(p.bsdf * f)
            };
            value += fp * (d * g / (4.0 * ci.abs()));
        }

        if self.has.spec_trans && p.bsdf > 0.0 && refract && mac_mic_compatible(wh, wi, wo, ci, false) && f < 1.0 {
            // Radiance transport: the 1/eta^2 of solid-angle compression cancels eta^2.
            let (dih, doh) = (wi.dot(wh), wo.dot(wh));
            let denom = dih + eta_path * doh;
            let t = ((1.0 - f) * d * g * dih * doh / (ci * denom * denom)).abs();
            value += base.map(f32::sqrt) * (p.bsdf * t);
        }

        if self.has.clearcoat && p.clearcoat > 0.0 && reflect && refl_ok && front {
            let gloss = self.clearcoat_gloss.eval_1(ctx);
            let fcc = calc_schlick(Spectrum::splat(0.04), wi.dot(wh), self.eta).x;
            let dcc = Gtr1::new(lerp(0.1, 0.001, gloss)).eval(wh);
            let gcc = clearcoat_g(wi, wo, wh, 0.25);
            value += Spectrum::splat(p.clearcoat * 0.25 * fcc * dcc * gcc * co.abs());
        }

        if p.brdf > 0.0 && reflect && front {
            let flatness = self.has.flatness.then(|| self.flatness.eval_1(ctx));
            let cos_d = wh.dot(wo);
            let roughness = self.roughness.eval_1(ctx);
            value += base * (p.brdf * co.abs() * diffuse_response(ci, co, cos_d, roughness, flatness));
            let sheen = optional(self.has.sheen, &self.sheen, ctx);
            if self.has.sheen && sheen > 0.0 && 1.0 - p.metallic > 0.0 {
                let tint = self.has.sheen_tint.then(|| self.sheen_tint.eval_1(ctx));
                let fd = schlick_weight(cos_d.abs());
                value += sheen_color(base, tint) * (sheen * (1.0 - p.metallic) * fd * co.abs());
            }
        }
        value.max(Spectrum::ZERO)
    }

    pub fn pdf(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> f32 {
        let ci = wi.z;
        if ci == 0.0 {
            return 0.0;
        }
        let Some((wh, reflect, eta_path)) = self.half(wi, wo) else { return 0.0 };
        let p = self.point(ctx);
        let pr = self.probs(&p, ci > 0.0, fresnel_dielectric(wi.dot(wh), self.eta).0);
        let refract = ci * wo.z < 0.0;
        let (dih, doh) = (wi.dot(wh), wo.dot(wh));
        let dwh_dwo = if reflect || !self.has.spec_trans {
            (1.0 / (4.0 * doh)).abs()
        } else {
            let denom = dih + eta_path * doh;
            (eta_path * eta_path * doh / (denom * denom)).abs()
        };
        let wi_up = mulsign(wi, ci);
        let mut pdf = 0.0;
        let refl_mm = reflect && mac_mic_compatible(wh, wi, wo, ci, true);
        if refl_mm {
            pdf += pr.spec_reflect * p.distr.pdf(wi_up, wh) * dwh_dwo;
        }
        if reflect {
            pdf += pr.diffuse * warp::cosine_hemisphere_pdf(wo);
        }
        if self.has.spec_trans && refract && mac_mic_compatible(wh, wi, wo, ci, false) {
            pdf += pr.spec_trans * p.distr.pdf(wi_up, wh) * dwh_dwo;
        }
        if self.has.clearcoat && refl_mm && pr.clearcoat > 0.0 {
            let gloss = self.clearcoat_gloss.eval_1(ctx);
            pdf += pr.clearcoat * Gtr1::new(lerp(0.1, 0.001, gloss)).pdf(wh) * dwh_dwo;
        }
        if pdf.is_finite() {
            pdf.max(0.0)
        } else {
            0.0
        }
    }

    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        let ci = wi.z;
        if ci == 0.0 {
            return None;
        }
        let front = ci > 0.0;
        let p = self.point(ctx);
        // Inside, only the transmission lobe's side exists.
        if !(front || self.has.spec_trans && p.bsdf > 0.0) {
            return None;
        }
        let (m, _) = p.distr.sample(mulsign(wi, ci), u2);
        let (f, cos_t, eta_it, eta_ti) = fresnel_dielectric(wi.dot(m), self.eta);
        let pr = self.probs(&p, front, f);
        // As Mitsuba: a sample whose microfacet disagrees with the macro surface about
        // the sides of wi and wo is dropped (its density is not what `pdf` reports).
        let (wo, eta) = if u1 < pr.diffuse {
            (warp::square_to_cosine_hemisphere(u2), 1.0)
        } else if u1 < pr.diffuse + pr.clearcoat {
            let gloss = self.clearcoat_gloss.eval_1(ctx);
            let m_cc = Gtr1::new(lerp(0.1, 0.001, gloss)).sample(u2);
            let wo = reflect_about(wi, m_cc);
            if !mac_mic_compatible(m_cc, wi, wo, ci, true) {
                return None;
            }
            (wo, 1.0)
        } else if u1 < pr.diffuse + pr.clearcoat + pr.spec_trans {
            let wo = refract_about(wi, m, cos_t, eta_ti);
            if !mac_mic_compatible(m, wi, wo, ci, false) || ci * wo.z >= 0.0 {
                return None;
            }
            (wo, eta_it)
        } else {
            let wo = reflect_about(wi, m);
            if !mac_mic_compatible(m, wi, wo, ci, true) {
                return None;
            }
            (wo, 1.0)
        };
        if eta == 1.0 && ci * wo.z <= 0.0 {
            return None;
        }
        // The density with the Fresnel term of wo's half vector: the same microfacet for
        // the specular lobes, and the other lobes' shares do not depend on it.
        let pdf = self.pdf(ctx, wi, wo);
        if !(pdf > 0.0) {
            return None;
        }
        let weight = self.eval(ctx, wi, wo) / pdf;
        Some(BsdfSample { wo, weight, pdf, eta, delta: false, null: false })
    }

    pub fn has_smooth(&self) -> bool {
        true
    }

    pub fn textures(&self) -> [&Texture; 11] {
        [
            &self.base_color,
            &self.roughness,
            &self.anisotropic,
            &self.metallic,
            &self.spec_trans,
            &self.spec_tint,
            &self.sheen,
            &self.sheen_tint,
            &self.flatness,
            &self.clearcoat,
            &self.clearcoat_gloss,
        ]
    }
}

/// `type="principled"`.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<super::Bsdf> {
    let mut t = |name: &str, default: f32, bounded: bool| b.texture_param(p, name, default, bounded);
    let base_color = t("base_color", 0.5, true)?;
    let roughness = t("roughness", 0.5, false)?;
    let anisotropic = t("anisotropic", 0.0, false)?;
    let metallic = t("metallic", 0.0, false)?;
    let spec_trans = t("spec_trans", 0.0, false)?;
    let spec_tint = t("spec_tint", 0.0, false)?;
    let sheen = t("sheen", 0.0, false)?;
    let sheen_tint = t("sheen_tint", 0.0, false)?;
    let flatness = t("flatness", 0.0, false)?;
    let clearcoat = t("clearcoat", 0.0, false)?;
    let clearcoat_gloss = t("clearcoat_gloss", 0.0, false)?;
    let has = Lobes {
        anisotropic: given(&anisotropic),
        metallic: given(&metallic),
        spec_trans: given(&spec_trans),
        spec_tint: given(&spec_tint),
        sheen: given(&sheen),
        sheen_tint: given(&sheen_tint),
        flatness: given(&flatness),
        clearcoat: given(&clearcoat),
    };
    let eta = match (p.float("eta")?, p.float("specular")?) {
        (Some(_), Some(_)) => return Err(p.err("give either 'eta' or 'specular', not both (one sets the other)")),
        (Some(eta), None) => {
            if !(eta > 0.0) || !eta.is_finite() {
                return Err(p.err(format!("eta must be positive and finite, got {eta}")));
            }
            // An index-matched interface is implausible for transmission, as in Mitsuba.
            if has.spec_trans && eta == 1.0 {
                1.001
            } else {
                eta
            }
        }
        (None, specular) => {
            let mut s = specular.unwrap_or(0.5);
            if !(0.0..12.5).contains(&s) {
                return Err(p.err(format!("specular must be in [0, 12.5) (0.08 specular is the reflectance), got {s}")));
            }
            if has.spec_trans && s == 0.0 {
                s = 1e-3;
            }
            2.0 / (1.0 - (0.08 * s).sqrt()) - 1.0
        }
    };
    Ok(super::Bsdf::Principled(Box::new(Principled {
        base_color,
        roughness,
        anisotropic,
        metallic,
        spec_trans,
        spec_tint,
        sheen,
        sheen_tint,
        flatness,
        clearcoat,
        clearcoat_gloss,
        eta,
        diffuse_rate: sampling_rate(p, "diffuse_reflectance_sampling_rate")?,
        specular_rate: sampling_rate(p, "main_specular_sampling_rate")?,
        clearcoat_rate: sampling_rate(p, "clearcoat_sampling_rate")?,
        has,
    })))
}
