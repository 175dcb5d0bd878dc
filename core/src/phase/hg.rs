//! The Henyey-Greenstein phase function.
//!
//! ```xml
//! <phase type="hg">
//!     <float name="g" value="0.8"/>   <!-- mean cosine, in (-1, 1): > 0 forward -->
//! </phase>
//! ```
//! p(cos) = (1 - g^2) / (4 pi (1 + g^2 - 2 g cos)^1.5), cos between the direction of
//! travel and the scattered direction (Mitsuba's convention: g > 0 scatters forward).

use crate::math::{Vec2, Vec3, PI};

#[derive(Debug, Clone, Copy)]
pub struct Hg {
    pub g: f32,
}

impl Hg {
    pub fn eval(&self, cos: f32) -> f32 {
        let g = self.g;
        let denom = 1.0 + g * g - 2.0 * g * cos;
        (1.0 - g * g) / (4.0 * PI * denom * denom.max(0.0).sqrt())
    }
    /// A direction in the frame whose z is the direction of travel, and its density.
    pub fn sample_local(&self, u: Vec2) -> (Vec3, f32) {
        let g = self.g;
        let cos = if g.abs() < 1e-3 {
            1.0 - 2.0 * u.x
        } else {
            let sq = (1.0 - g * g) / (1.0 + g - 2.0 * g * u.x);
            ((1.0 + g * g - sq * sq) / (2.0 * g)).clamp(-1.0, 1.0)
        };
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        let (s, c) = (2.0 * PI * u.y).sin_cos();
        (Vec3::new(sin * c, sin * s, cos), self.eval(cos))
    }
}

/// `type="hg"`.
pub fn load(p: &crate::xml::props::Plugin) -> crate::Result<super::PhaseFunction> {
    let g = p.float_or("g", 0.8)?;
    if !(g > -1.0 && g < 1.0) {
        return Err(p.err(format!("g must lie strictly between -1 and 1, got {g}")));
    }
    Ok(super::PhaseFunction::HenyeyGreenstein(Hg { g }))
}
