//! A directional light (the sun, far away): parallel light along one direction.
//!
//! ```xml
//! <emitter type="directional">
//!     <vector name="direction" x="0" y="-1" z="0"/>   <!-- or to_world (local +z) -->
//!     <rgb name="irradiance" value="1"/>               <!-- W/m^2; default 1 -->
//! </emitter>
//! ```

use super::LightSample;
use crate::math::{Spectrum, Vec3};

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
