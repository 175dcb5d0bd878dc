//! An opacity mask: a BSDF that is partly not there (leaves, fences, cut-outs).
//!
//! ```xml
//! <bsdf type="mask">
//!     <float name="opacity" value="0.5"/>   <!-- or <texture name="opacity" ...>; default 0.5 -->
//!     <bsdf type="diffuse"/>                 <!-- what the opaque part is -->
//! </bsdf>
//! ```
//! As Mitsuba 3: with opacity `a` (clamped to [0, 1]), `eval` and `pdf` are `a` times the
//! nested BSDF's; `sample` picks the nested BSDF with probability `a` (its weight
//! unchanged, its pdf times `a`) and otherwise crosses the surface unchanged: a null
//! lobe (`wo = -wi`, weight 1, pdf `1 - a`). Shadow rays do not see through a mask, and
//! a null crossing counts towards `max_depth`, as in Mitsuba 3.9.1's `path` (see the
//! path integrator for how a path that only crossed nulls is treated).

use super::{Bsdf, BsdfSample, ShadingCtx};
use crate::math::{Spectrum, Vec2, Vec3};
use crate::texture::Texture;

#[derive(Debug, Clone)]
pub struct Mask {
    pub opacity: Texture,
    pub nested: Box<Bsdf>,
}

impl Mask {
    #[inline]
    fn opacity(&self, ctx: &ShadingCtx) -> f32 {
        self.opacity.eval_fraction(ctx)
    }
    pub fn eval(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> Spectrum {
        self.nested.eval(ctx, wi, wo) * self.opacity(ctx)
    }
    pub fn pdf(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> f32 {
        self.nested.pdf(ctx, wi, wo) * self.opacity(ctx)
    }
    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        let a = self.opacity(ctx);
        if u1 < a {
            let mut s = self.nested.sample(ctx, wi, (u1 / a).min(1.0 - f32::EPSILON / 2.0), u2)?;
            s.pdf *= a;
            Some(s)
        } else {
            Some(BsdfSample::null_crossing(wi, 1.0 - a))
        }
    }
    pub fn has_smooth(&self) -> bool {
        self.nested.has_smooth()
    }
}

/// `type="mask"`: `opacity` (float or texture, default 0.5) and one nested BSDF.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<Bsdf> {
    let opacity = b.texture_param(p, "opacity", 0.5, true)?;
    let nested = super::perturbed::nested_bsdf(b, p)?;
    Ok(Bsdf::Mask(Mask { opacity, nested }))
}
