//! What `principled` and `principledthin` share (Mitsuba 3.9.1's `principledhelpers.h`):
//! Schlick's Fresnel, the Disney roughness mapping, the GTR1 clearcoat distribution,
//! and the check that macro and micro surface agree on the sides of wi and wo.

use super::microfacet::{Microfacet, MicrofacetType};
use crate::math::{mulsign, safe_sqrt, Spectrum, Vec2, Vec3, PI};
use crate::texture::Texture;

/// Whether a lobe's parameter was given as something other than zero (Mitsuba's
/// `get_flag`): a lobe that is off costs nothing and, for `spec_trans`, changes how eta
/// is sanitised.
pub fn given(t: &Texture) -> bool {
    !matches!(t, Texture::Constant(c) if *c == Spectrum::ZERO)
}

/// An optional parameter's value at the shading point: zero when it was not given
/// (Mitsuba skips the texture lookup then).
#[inline]
pub fn optional(given: bool, t: &Texture, ctx: &super::ShadingCtx) -> f32 {
    if given {
        t.eval_1(ctx)
    } else {
        0.0
    }
}

/// A lobe's `*_sampling_rate` (default 1; finite, not negative).
pub fn sampling_rate(p: &crate::xml::props::Plugin, name: &str) -> crate::Result<f32> {
    let r = p.float_or(name, 1.0)?;
    if !(r >= 0.0) || !r.is_finite() {
        return Err(p.err(format!("{name} must be a finite rate >= 0, got {r}")));
    }
    Ok(r)
}

/// (1 - cos)^5, clamped.
pub fn schlick_weight(cos: f32) -> f32 {
    let m = (1.0 - cos).clamp(0.0, 1.0);
    let m2 = m * m;
    m2 * m2 * m
}

/// drjit's `lerp(a, b, t)`.
#[inline]
pub fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + t * (b - a)
}

/// Schlick's approximation R0 + (1 - R0) w, with w from the transmitted angle when the
/// light enters a less dense side.
pub fn calc_schlick(r0: Spectrum, cos_i: f32, eta: f32) -> Spectrum {
    let outside = cos_i >= 0.0;
    let (eta_it, eta_ti) = if outside { (eta, 1.0 / eta) } else { (1.0 / eta, eta) };
    let cos_t = safe_sqrt(1.0 - (1.0 - cos_i * cos_i) * eta_ti * eta_ti);
    let w = if eta_it > 1.0 { schlick_weight(cos_i.abs()) } else { schlick_weight(cos_t) };
    Spectrum::splat(w) + r0 * (1.0 - w)
}

pub fn schlick_r0(eta: f32) -> f32 {
    let r = (eta - 1.0) / (eta + 1.0);
    r * r
}

/// The base colour divided by its luminance (white if it has none), for tints.
pub fn tint(base: Spectrum, lum: f32) -> Spectrum {
    if lum > 0.0 {
        base / lum
    } else {
        Spectrum::ONE
    }
}

/// Macro and micro surface agree: wi on the side of `m` oriented like wi, and wo on that
/// side for reflection or on the other for transmission.
pub fn mac_mic_compatible(m: Vec3, wi: Vec3, wo: Vec3, cos_i: f32, reflection: bool) -> bool {
    let m = mulsign(m, cos_i);
    wi.dot(m) > 0.0 && if reflection { wo.dot(m) > 0.0 } else { wo.dot(-m) > 0.0 }
}

/// Disney's mapping of roughness and anisotropy to GGX's alphas (at least 0.001).
pub fn ggx(anisotropic: f32, roughness: f32, has_anisotropic: bool) -> Microfacet {
    let r2 = roughness * roughness;
    let (ax, ay) = if has_anisotropic {
        let aspect = (1.0 - 0.9 * anisotropic).sqrt();
        ((r2 / aspect).max(0.001), (r2 * aspect).max(0.001))
    } else {
        (r2.max(0.001), r2.max(0.001))
    };
    Microfacet::new(MicrofacetType::Ggx, ax, ay, true)
}

/// Burley's GTR1 (the clearcoat's normal distribution), sampled by D(m) cos(m).
pub struct Gtr1 {
    alpha2: f32,
}

impl Gtr1 {
    pub fn new(alpha: f32) -> Self {
        Gtr1 { alpha2: alpha * alpha }
    }
    pub fn eval(&self, m: Vec3) -> f32 {
        let ct = m.z;
        let a2 = self.alpha2;
        let result = (a2 - 1.0) / (PI * a2.ln() * (1.0 + (a2 - 1.0) * ct * ct));
        if result * ct > 1e-20 {
            result
        } else {
            0.0
        }
    }
    pub fn pdf(&self, m: Vec3) -> f32 {
        if m.z < 0.0 {
            0.0
        } else {
            m.z * self.eval(m)
        }
    }
    pub fn sample(&self, u: Vec2) -> Vec3 {
        let (sin_phi, cos_phi) = (2.0 * PI * u.x).sin_cos();
        let cos2 = (1.0 - self.alpha2.powf(1.0 - u.y)) / (1.0 - self.alpha2);
        let sin_t = (1.0 - cos2).max(0.0).sqrt();
        let cos_t = cos2.max(0.0).sqrt();
        Vec3::new(cos_phi * sin_t, sin_phi * sin_t, cos_t)
    }
}

/// Separable Smith GGX shadowing with a fixed alpha (the clearcoat's 0.25).
pub fn clearcoat_g(wi: Vec3, wo: Vec3, wh: Vec3, alpha: f32) -> f32 {
    smith_ggx1(wi, wh, alpha) * smith_ggx1(wo, wh, alpha)
}

fn smith_ggx1(v: Vec3, wh: Vec3, alpha: f32) -> f32 {
    if v.dot(wh) * v.z <= 0.0 {
        return 0.0;
    }
    if v.z == 1.0 {
        return 1.0;
    }
    let c2 = v.z * v.z;
    let tan2 = (1.0 - c2) / c2;
    2.0 / (1.0 + (1.0 + alpha * alpha * tan2).sqrt())
}

/// The diffuse, retro-reflection and fake-subsurface response both models share
/// (Burley 2015), times 1/pi, without the lobe weight and cosine.
pub fn diffuse_response(cos_i: f32, cos_o: f32, cos_d: f32, roughness: f32, flatness: Option<f32>) -> f32 {
    let fo = schlick_weight(cos_o.abs());
    let fi = schlick_weight(cos_i.abs());
    let f_diff = (1.0 - 0.5 * fi) * (1.0 - 0.5 * fo);
    let rr = 2.0 * roughness * cos_d * cos_d;
    let f_retro = rr * (fo + fi + fo * fi * (rr - 1.0));
    let f = match flatness {
        None => f_diff + f_retro,
        Some(flatness) => {
            let fss90 = rr / 2.0;
            let fss = lerp(1.0, fss90, fo) * lerp(1.0, fss90, fi);
            let f_ss = 1.25 * (fss * (1.0 / (cos_o.abs() + cos_i.abs()) - 0.5) + 0.5);
            lerp(f_diff + f_retro, f_ss, flatness)
        }
    };
    f * crate::math::INV_PI
}

/// The sheen colour: white, or tinted towards the base colour by `sheen_tint`.
pub fn sheen_color(base: Spectrum, sheen_tint: Option<f32>) -> Spectrum {
    match sheen_tint {
        None => Spectrum::ONE,
        Some(t) => {
            let c = tint(base, crate::math::luminance(base));
            Spectrum::ONE + (c - Spectrum::ONE) * t
        }
    }
}
