//! A thin dielectric sheet (a window pane): light passes straight through or reflects,
//! with the inter-reflections inside the sheet summed in closed form.
//!
//! ```xml
//! <bsdf type="thindielectric">
//!     <string name="int_ior" value="bk7"/>
//!     <string name="ext_ior" value="air"/>
//!     <rgb name="specular_reflectance" value="1"/>
//!     <rgb name="specular_transmittance" value="1"/>
//! </bsdf>
//! ```

use super::fresnel::fresnel_dielectric;
use super::{BsdfSample, ShadingCtx};
use crate::math::{reflect, Spectrum, Vec2, Vec3};
use crate::texture::Texture;

#[derive(Debug, Clone)]
pub struct ThinDielectric {
    pub eta: f32,
    pub specular_reflectance: Texture,
    pub specular_transmittance: Texture,
}

impl ThinDielectric {
    /// Total reflectance R + T R T + T R R R T + ... = R + T^2 R / (1 - R^2).
    fn reflectance(&self, cos_i: f32) -> f32 {
        let mut r = fresnel_dielectric(cos_i.abs(), self.eta).0;
        let t = 1.0 - r;
        if r < 1.0 {
            r += t * t * r / (1.0 - r * r);
        }
        r
    }
    pub fn eval(&self, _: &ShadingCtx, _: Vec3, _: Vec3) -> Spectrum {
        Spectrum::ZERO
    }
    pub fn pdf(&self, _: &ShadingCtx, _: Vec3, _: Vec3) -> f32 {
        0.0
    }
    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, u1: f32, _u2: Vec2) -> Option<BsdfSample> {
        let r = self.reflectance(wi.z);
        if u1 <= r {
            Some(BsdfSample {
                wo: reflect(wi),
                weight: self.specular_reflectance.eval(ctx),
                pdf: r,
                eta: 1.0,
                delta: true,
                null: false,
            })
        } else {
            Some(BsdfSample {
                wo: -wi,
                weight: self.specular_transmittance.eval(ctx),
                pdf: 1.0 - r,
                eta: 1.0,
                delta: true,
                null: false,
            })
        }
    }
    pub fn has_smooth(&self) -> bool {
        false
    }
}

/// `type="thindielectric"`.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<super::Bsdf> {
    let eta = crate::loader::common::relative_ior(p, "bk7")?;
    let specular_reflectance = b.texture_param(p, "specular_reflectance", 1.0, true)?;
    let specular_transmittance = b.texture_param(p, "specular_transmittance", 1.0, true)?;
    Ok(super::Bsdf::ThinDielectric(ThinDielectric { eta, specular_reflectance, specular_transmittance }))
}
