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
use crate::math::{warp, Spectrum, Vec2, Vec3, INV_FOUR_PI};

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
pub fn load<'a>(
    _b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
    shape: Option<u32>,
) -> crate::Result<super::Emitter> {
    crate::loader::emitters::standalone(p, shape)?;
    let radiance = crate::loader::emitters::nonnegative(p, "radiance", Spectrum::ONE)?;
    Ok(super::Emitter::Constant(ConstantLight { radiance }))
}
