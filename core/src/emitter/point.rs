//! An isotropic point light.
//!
//! ```xml
//! <emitter type="point">
//!     <point name="position" x="0" y="5" z="0"/>   <!-- or a to_world translation -->
//!     <rgb name="intensity" value="10"/>           <!-- W/sr; default 1 -->
//! </emitter>
//! ```

use super::LightSample;
use crate::loader::Builder;
use crate::math::{Spectrum, Vec3};
use crate::xml::props::Plugin;

#[derive(Debug, Clone)]
pub struct PointLight {
    pub position: Vec3,
    pub intensity: Spectrum,
}

impl PointLight {
    pub fn sample(&self, r: Vec3) -> Option<LightSample> {
        let to = self.position - r;
        let d2 = to.length_squared();
        if !(d2 > 0.0) {
            return None;
        }
        let dist = d2.sqrt();
        Some(LightSample {
            p: self.position,
            n: None,
            wi: to / dist,
            dist,
            value: self.intensity / d2,
            pdf: 1.0,
            delta: true,
        })
    }
}

/// `type="point"`.
pub fn load<'a>(_b: &mut Builder<'a>, p: &Plugin<'a>) -> crate::Result<super::Emitter> {
    let intensity = crate::loader::emitters::nonnegative(p, "intensity", Spectrum::ONE)?;
    let position = crate::loader::common::vector_or_to_world(
        p,
        "position",
        |m| m.transform_point3(glam::DVec3::ZERO),
        Vec3::ZERO,
    )?;
    Ok(super::Emitter::Point(PointLight { position, intensity }))
}
