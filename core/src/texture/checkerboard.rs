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
use crate::bsdf::ShadingCtx;
use crate::math::{Mat3, Spectrum, Vec2};

#[derive(Debug, Clone)]
pub struct Checkerboard {
    pub color0: Texture,
    pub color1: Texture,
    pub to_uv: Mat3,
}

impl Checkerboard {
    pub fn eval(&self, ctx: &ShadingCtx) -> Spectrum {
        if self.first_color(ctx.uv) {
            self.color0.eval(ctx)
        } else {
            self.color1.eval(ctx)
        }
    }

    /// A scalar lookup (a blend weight, a roughness). Mitsuba 3.9.1's checkerboard
    /// `eval_1` gives `color1` where `eval` gives `color0` and the other way round
    /// (checked with its Python API); kestrel does the same, so such scenes render alike.
    pub fn eval_1(&self, ctx: &ShadingCtx) -> f32 {
        if self.first_color(ctx.uv) {
            self.color1.eval_1(ctx)
        } else {
            self.color0.eval_1(ctx)
        }
    }

    fn first_color(&self, uv: Vec2) -> bool {
        let p = self.to_uv.transform_point2(uv);
        let f = p - p.floor();
        (f.x > 0.5) == (f.y > 0.5)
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
