//! A directional light (the sun, far away): parallel light along one direction.
//!
//! ```xml
//! <emitter type="directional">
//!     <vector name="direction" x="0" y="-1" z="0"/>   <!-- or to_world (local +z) -->
//!     <rgb name="irradiance" value="1"/>               <!-- W/m^2; default 1 -->
//! </emitter>
//! ```

use super::LightSample;
use crate::loader::Builder;
use crate::math::{Spectrum, Vec3};
use crate::xml::props::Plugin;

#[derive(Debug, Clone)]
pub struct DirectionalLight {
    /// Unit direction the light travels in.
    pub direction: Vec3,
    pub irradiance: Spectrum,
}

impl DirectionalLight {
    pub fn sample(&self) -> Option<LightSample> {
        let wi = -self.direction;
        Some(LightSample { p: wi, n: None, wi, dist: f32::INFINITY, value: self.irradiance, pdf: 1.0, delta: true })
    }
}

/// `type="directional"`.
pub fn load<'a>(_b: &mut Builder<'a>, p: &Plugin<'a>) -> crate::Result<super::Emitter> {
    let irradiance = crate::loader::emitters::nonnegative(p, "irradiance", Spectrum::ONE)?;
    let d =
        crate::loader::common::vector_or_to_world(p, "direction", |m| m.transform_vector3(glam::DVec3::Z), Vec3::Z)?;
    let direction = d.try_normalize().ok_or_else(|| p.err("the direction must not be zero"))?;
    Ok(super::Emitter::Directional(DirectionalLight { direction, irradiance }))
}
