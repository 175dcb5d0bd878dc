//! A rough plastic: a diffuse base under a rough dielectric coating (Mitsuba's model,
//! with the coating's transmittance precomputed per incident angle).
//!
//! ```xml
//! <bsdf type="roughplastic">
//!     <string name="distribution" value="beckmann"/>   <!-- or "ggx" -->
//!     <float name="alpha" value="0.1"/>
//!     <boolean name="sample_visible" value="true"/>
//!     <rgb name="diffuse_reflectance" value="0.5"/>
//!     <rgb name="specular_reflectance" value="1"/>
//!     <string name="int_ior" value="polypropylene"/>
//!     <string name="ext_ior" value="air"/>
//!     <boolean name="nonlinear" value="false"/>
//! </bsdf>
//! ```
//! Specular: F D G / (4 cos_i). Diffuse: R_d / (1 - R_int) t(cos_i) t(cos_o) / (pi eta^2)
//! cos_o, where t is the rough coating's transmittance and R_int its internal
//! hemispherical reflectance, both integrated at load time (as Mitsuba does).

use super::fresnel::{fresnel_dielectric, reflect_about, refract_about};
use super::microfacet::{Microfacet, MicrofacetType};
use super::{BsdfSample, ShadingCtx};
use crate::math::{warp, Spectrum, Vec2, Vec3, INV_PI};
use crate::texture::Texture;

/// Entries of the transmittance table over cos theta in [0, 1].
const TABLE_RES: usize = 64;

#[derive(Debug, Clone)]
pub struct RoughPlastic {
    pub distr: Microfacet,
    pub eta: f32,
    pub diffuse_reflectance: Texture,
    pub specular_reflectance: Texture,
    pub nonlinear: bool,
    pub specular_sampling_weight: f32,
    external_transmittance: Box<[f32; TABLE_RES]>,
    internal_reflectance: f32,
}

/// Gauss-Legendre nodes and weights on [-1, 1] (Newton on the Legendre recurrence).
fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 0.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            dp = n as f64 * (z * p1 - p0) / (z * z - 1.0);
            let dz = p1 / dp;
            z -= dz;
            if dz.abs() < 1e-15 {
                break;
            }
        }
        x[i] = z;
        w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
    (x, w)
}

/// Albedo of a rough dielectric interface for incidence `wi`: its reflected part
/// (`transmit` false) or its transmitted part, integrated over visible normals.
pub fn interface_albedo(distr: &Microfacet, wi: Vec3, eta: f32, transmit: bool) -> f64 {
    let res = if eta > 1.0 { 32 } else { 128 };
    let (nodes, weights) = gauss_legendre(res);
    let mut d = *distr;
    d.sample_visible = true;
    let mut sum = 0.0;
    for (i, &xi) in nodes.iter().enumerate() {
        for (j, &yj) in nodes.iter().enumerate() {
            let u = Vec2::new((0.5 * xi + 0.5) as f32, (0.5 * yj + 0.5) as f32);
            let w = weights[i] * weights[j] * 0.25;
            let (m, _) = d.sample(wi, u);
            let (f, cos_t, _, eta_ti) = fresnel_dielectric(wi.dot(m), eta);
            let v = if transmit {
                let wo = refract_about(wi, m, cos_t, eta_ti);
                if wo.z < 0.0 {
                    (1.0 - f) * d.smith_g1(wo, m)
                } else {
                    0.0
                }
            } else {
                let wo = reflect_about(wi, m);
                if wo.z > 0.0 {
                    f * d.smith_g1(wo, m)
                } else {
                    0.0
                }
            };
            sum += w * v as f64;
        }
    }
    sum
}

type Tables = (Box<[f32; TABLE_RES]>, f32);
/// (is GGX, alpha_u bits, alpha_v bits, visible normals, eta bits).
type TableKey = (bool, u32, u32, bool, u32);

/// The coating's transmittance table and internal reflectance, computed once per
/// (distribution, alpha, eta) in a process: they take ~1 s for Beckmann, whose visible
/// normals are sampled by numerical inversion.
fn tables(distr: &Microfacet, eta: f32) -> Tables {
    use rayon::prelude::*;
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    static CACHE: OnceLock<Mutex<HashMap<TableKey, Tables>>> = OnceLock::new();
    let key = (
        distr.kind == MicrofacetType::Ggx,
        distr.alpha_u.to_bits(),
        distr.alpha_v.to_bits(),
        distr.sample_visible,
        eta.to_bits(),
    );
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(t) = cache.lock().unwrap().get(&key) {
        return t.clone();
    }
    let rows: Vec<(f32, f64)> = (0..TABLE_RES)
        .into_par_iter()
        .map(|i| {
            let mu = (i as f32 / (TABLE_RES - 1) as f32).max(1e-6);
            let wi = Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
            (interface_albedo(distr, wi, eta, true) as f32, interface_albedo(distr, wi, 1.0 / eta, false) * mu as f64)
        })
        .collect();
    let mut external = Box::new([0.0f32; TABLE_RES]);
    for (e, r) in external.iter_mut().zip(&rows) {
        *e = r.0;
    }
    let internal = (rows.iter().map(|r| r.1).sum::<f64>() / TABLE_RES as f64 * 2.0) as f32;
    let t = (external, internal);
    cache.lock().unwrap().insert(key, t.clone());
    t
}

impl RoughPlastic {
    pub fn new(distr: Microfacet, eta: f32, diffuse: Texture, specular: Texture, nonlinear: bool) -> Self {
        let (external, internal) = tables(&distr, eta);
        let d_mean = diffuse.mean();
        let s_mean = specular.mean();
        RoughPlastic {
            distr,
            eta,
            specular_sampling_weight: s_mean / (d_mean + s_mean),
            diffuse_reflectance: diffuse,
            specular_reflectance: specular,
            nonlinear,
            external_transmittance: external,
            internal_reflectance: internal,
        }
    }
    fn transmittance(&self, cos: f32) -> f32 {
        let x = cos.clamp(0.0, 1.0) * (TABLE_RES - 1) as f32;
        let i = (x as usize).min(TABLE_RES - 2);
        let f = x - i as f32;
        self.external_transmittance[i] * (1.0 - f) + self.external_transmittance[i + 1] * f
    }
    fn probs(&self, cos_i: f32) -> (f32, f32) {
        super::plastic::lobe_probabilities(self.transmittance(cos_i), self.specular_sampling_weight)
    }
    pub fn eval(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> Spectrum {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Spectrum::ZERO;
        }
        let h = (wi + wo).normalize();
        let dv = self.distr.eval(h);
        let f = fresnel_dielectric(wi.dot(h), self.eta).0;
        let spec = self.specular_reflectance.eval(ctx) * (f * dv * self.distr.g(wi, wo, h) / (4.0 * wi.z));
        let d = self.diffuse_reflectance.eval(ctx);
        let d = if self.nonlinear {
            d / (Spectrum::ONE - d * self.internal_reflectance)
        } else {
            d / (1.0 - self.internal_reflectance)
        };
        let diff = d * (INV_PI / (self.eta * self.eta) * wo.z * self.transmittance(wi.z) * self.transmittance(wo.z));
        spec + diff
    }
    pub fn pdf(&self, _ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        let (ps, pd) = self.probs(wi.z);
        let h = (wi + wo).normalize();
        let spec = if self.distr.sample_visible {
            self.distr.eval(h) * self.distr.smith_g1(wi, h) / (4.0 * wi.z)
        } else {
            self.distr.pdf(wi, h) / (4.0 * wo.dot(h))
        };
        ps * spec + pd * warp::cosine_hemisphere_pdf(wo)
    }
    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        if wi.z <= 0.0 {
            return None;
        }
        let (ps, _) = self.probs(wi.z);
        let wo = if u1 < ps {
            reflect_about(wi, self.distr.sample(wi, u2).0)
        } else {
            warp::square_to_cosine_hemisphere(u2)
        };
        if wo.z <= 0.0 {
            return None;
        }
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

/// `type="roughplastic"`.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<super::Bsdf> {
    let (eta, diffuse, specular, nonlinear) = super::plastic::load_common(b, p)?;
    let m = crate::loader::common::microfacet_params(b, p)?;
    let (Texture::Constant(au), Texture::Constant(av)) = (&m.alpha_u, &m.alpha_v) else {
        return Err(p.err("roughplastic takes a constant alpha (its tables are precomputed)"));
    };
    if au != av {
        return Err(p.err("roughplastic is isotropic: give 'alpha', not alpha_u / alpha_v"));
    }
    let distr = Microfacet::new(m.kind, au.x, av.x, m.sample_visible);
    Ok(super::Bsdf::RoughPlastic(Box::new(RoughPlastic::new(distr, eta, diffuse, specular, nonlinear))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smooth_limit_of_the_transmittance_is_fresnel() {
        let d = Microfacet::new(MicrofacetType::Ggx, 1e-4, 1e-4, true);
        for mu in [0.2f32, 0.6, 1.0] {
            let wi = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            let t = interface_albedo(&d, wi, 1.5, true);
            let expect = 1.0 - fresnel_dielectric(mu, 1.5).0 as f64;
            assert!((t - expect).abs() < 1e-3, "mu {mu}: {t} vs {expect}");
        }
        let (x, w) = gauss_legendre(8);
        let int: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(6)).sum();
        assert!((int - 2.0 / 7.0).abs() < 1e-12);
    }
}
