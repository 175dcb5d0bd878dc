//! A surface that is not there for light: every path crosses it unchanged.
//!
//! ```xml
//! <bsdf type="null"/>
//! ```
//! As Mitsuba 3: `eval` and `pdf` are zero and `sample` always returns the null lobe
//! (`wo = -wi`, weight 1, pdf 1). Shadow rays do not see through it and a crossing counts
//! towards `max_depth`, as in Mitsuba 3.9.1's `path`; it mostly serves as the boundary of
//! a medium.

use super::{Bsdf, BsdfSample, ShadingCtx};
use crate::math::{Spectrum, Vec2, Vec3};

#[derive(Debug, Clone, Copy)]
pub struct Null;

impl Null {
    pub fn eval(&self, _: &ShadingCtx, _: Vec3, _: Vec3) -> Spectrum {
        Spectrum::ZERO
    }
    pub fn pdf(&self, _: &ShadingCtx, _: Vec3, _: Vec3) -> f32 {
        0.0
    }
    pub fn sample(&self, _: &ShadingCtx, wi: Vec3, _: f32, _: Vec2) -> Option<BsdfSample> {
        Some(BsdfSample::null_crossing(wi, 1.0))
    }
    pub fn has_smooth(&self) -> bool {
        false
    }
}

/// `type="null"`: no parameters.
pub fn load<'a>(_: &mut crate::loader::Builder<'a>, _: &crate::xml::props::Plugin<'a>) -> crate::Result<Bsdf> {
    Ok(Bsdf::Null(Null))
}

impl BsdfSample {
    /// Crossing the surface unchanged, drawn with probability `pdf`.
    pub fn null_crossing(wi: Vec3, pdf: f32) -> BsdfSample {
        BsdfSample { wo: -wi, weight: Spectrum::ONE, pdf, eta: 1.0, delta: true, null: true }
    }
}
