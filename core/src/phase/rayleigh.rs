//! Rayleigh scattering (particles much smaller than the wavelength).
//!
//! ```xml
//! <phase type="rayleigh"/>
//! ```
//! p(cos) = 3 (1 + cos^2) / (16 pi).

use crate::math::{Vec2, Vec3, PI};

pub fn eval(cos: f32) -> f32 {
    3.0 / (16.0 * PI) * (1.0 + cos * cos)
}

/// A direction in the frame whose z is the direction of travel, and its density:
/// cos theta by inverting its CDF (a cubic, solved in closed form).
pub fn sample_local(u: Vec2) -> (Vec3, f32) {
    let z = 2.0 * (2.0 * u.x - 1.0);
    let tmp = (z * z + 1.0).sqrt();
    let a = (z + tmp).cbrt();
    let b = (z - tmp).cbrt();
    let cos = (a + b).clamp(-1.0, 1.0);
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    let (s, c) = (2.0 * PI * u.y).sin_cos();
    (Vec3::new(sin * c, sin * s, cos), eval(cos))
}

/// `type="rayleigh"`.
pub fn load(p: &crate::xml::props::Plugin) -> crate::Result<super::PhaseFunction> {
    let _ = p;
    Ok(super::PhaseFunction::Rayleigh)
}
