//! Two-colour checkerboard in uv space.
//!
//! ```xml
//! <texture type="checkerboard" name="reflectance">
//!     <rgb name="color0" value="0.4"/>   <!-- default 0.4 -->
//!     <rgb name="color1" value="0.2"/>   <!-- default 0.2 -->
//!     <transform name="to_uv"> <scale x="4" y="4"/> </transform>
//! </texture>
//! ```
//! color0 where the fractional parts of u and v are both above or both below 1/2.

use super::Texture;
use crate::math::{Mat3, Spectrum, Vec2};

#[derive(Debug, Clone)]
pub struct Checkerboard {
    pub color0: Texture,
    pub color1: Texture,
    pub to_uv: Mat3,
}

impl Checkerboard {
    pub fn eval(&self, uv: Vec2) -> Spectrum {
        let p = self.to_uv.transform_point2(uv);
        let f = p - p.floor();
        if (f.x > 0.5) == (f.y > 0.5) {
            self.color0.eval(uv)
        } else {
            self.color1.eval(uv)
        }
    }
}

/// `type="checkerboard"`.
pub fn load<'a>(
    b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
    bounded: bool,
) -> crate::Result<Texture> {
    let to_uv = crate::loader::common::to_uv(p)?;
    let color0 = b.texture_param(p, "color0", 0.4, bounded)?;
    let color1 = b.texture_param(p, "color1", 0.2, bounded)?;
    Ok(Texture::Checkerboard(Box::new(Checkerboard { color0, color1, to_uv })))
}
