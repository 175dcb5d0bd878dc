//! Uniform radiance from every direction (an environment at infinity).
//!
//! ```xml
//! <emitter type="constant">
//!     <rgb name="radiance" value="1"/>   <!-- default 1 -->
//! </emitter>
//! ```
//! Sampled uniformly over the sphere, which for a constant environment is exact
//! importance sampling.

use super::LightSample;
use crate::loader::Builder;
use crate::math::{warp, Spectrum, Vec2, Vec3, INV_FOUR_PI};
use crate::xml::props::Plugin;

#[derive(Debug, Clone)]
pub struct ConstantLight {
    pub radiance: Spectrum,
}

impl ConstantLight {
    pub fn sample(&self, u: Vec2) -> Option<LightSample> {
        let wi = warp::square_to_uniform_sphere(u);
        Some(LightSample {
            p: wi,
            n: None,
            wi,
            dist: f32::INFINITY,
            value: self.radiance,
            pdf: INV_FOUR_PI,
            delta: false,
        })
    }
    pub fn eval(&self, _d: Vec3) -> Spectrum {
        self.radiance
    }
    pub fn pdf(&self, _d: Vec3) -> f32 {
        INV_FOUR_PI
    }
}

/// `type="constant"`.
pub fn load<'a>(_b: &mut Builder<'a>, p: &Plugin<'a>) -> crate::Result<super::Emitter> {
    let radiance = crate::loader::emitters::nonnegative(p, "radiance", Spectrum::ONE)?;
    Ok(super::Emitter::Constant(ConstantLight { radiance }))
}
