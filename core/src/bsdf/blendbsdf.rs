//! A blend of two BSDFs by a weight (a float or a texture).
//!
//! ```xml
//! <bsdf type="blendbsdf">
//!     <float name="weight" value="0.3"/>   <!-- or <texture name="weight" ...>; default 0.5 -->
//!     <bsdf type="diffuse"/>                <!-- weight 0: only this one -->
//!     <bsdf type="roughconductor"/>         <!-- weight 1: only this one -->
//! </bsdf>
//! ```
//! As Mitsuba 3: `eval` and `pdf` are `(1 - w) x first + w x second` with `w` clamped to
//! [0, 1]; `sample` picks the second with probability `w` (the first otherwise) and
//! returns the blend's weight and pdf for the direction it drew, which matches Mitsuba
//! 3.9.1's images (measured; returning the nested BSDF's own weight and pdf made rough
//! blends ~1.3% brighter than Mitsuba's).
//!
//! Blends with a delta lobe (conductor, dielectric, thindielectric, plastic) are refused
//! for now: kestrel's and Mitsuba's images of them differ by 1-2% and the cause is not
//! found yet (the materials issue tracks it).

use super::{Bsdf, BsdfSample, ShadingCtx};
use crate::math::{Spectrum, Vec2, Vec3};
use crate::texture::Texture;

#[derive(Debug, Clone)]
pub struct BlendBsdf {
    pub weight: Texture,
    pub nested: Box<[Bsdf; 2]>,
}

impl BlendBsdf {
    #[inline]
    fn weight(&self, ctx: &ShadingCtx) -> f32 {
        self.weight.eval_fraction(ctx)
    }
    pub fn eval(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> Spectrum {
        let w = self.weight(ctx);
        self.nested[0].eval(ctx, wi, wo) * (1.0 - w) + self.nested[1].eval(ctx, wi, wo) * w
    }
    pub fn pdf(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> f32 {
        let w = self.weight(ctx);
        self.nested[0].pdf(ctx, wi, wo) * (1.0 - w) + self.nested[1].pdf(ctx, wi, wo) * w
    }
    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        let w = self.weight(ctx);
        let mut s = if u1 > w {
            self.nested[0].sample(ctx, wi, ((u1 - w) / (1.0 - w)).min(1.0 - f32::EPSILON / 2.0), u2)
        } else {
            self.nested[1].sample(ctx, wi, (u1 / w).min(1.0 - f32::EPSILON / 2.0), u2)
        }?;
        if !s.delta {
            let pdf = self.pdf(ctx, wi, s.wo);
            s.weight = self.eval(ctx, wi, s.wo) / pdf;
            s.pdf = pdf;
        }
        Some(s)
    }
    pub fn has_smooth(&self) -> bool {
        self.nested[0].has_smooth() || self.nested[1].has_smooth()
    }
}

/// Whether a BSDF has a delta lobe (a perfectly specular reflection or refraction).
fn has_delta_lobe(b: &Bsdf) -> bool {
    match b {
        Bsdf::Conductor(_)
        | Bsdf::Dielectric(_)
        | Bsdf::ThinDielectric(_)
        | Bsdf::Plastic(_)
        | Bsdf::Mask(_)
        | Bsdf::Null(_) => true,
        other => other.children().iter().any(has_delta_lobe),
    }
}

/// `type="blendbsdf"`: `weight` (float or texture, default 0.5) and two nested BSDFs.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<Bsdf> {
    let weight = b.texture_param(p, "weight", 0.5, true)?;
    let kids = p.objects("bsdf")?;
    let [first, second] = kids.as_slice() else {
        return Err(p.err(format!("needs exactly two nested <bsdf>, found {}", kids.len())));
    };
    let (first, second) = (b.bsdf(first)?, b.bsdf(second)?);
    let nested = [first, second].map(|i| b.bsdfs[i as usize].clone());
    if nested.iter().any(has_delta_lobe) {
        return Err(p.err(
            "a blendbsdf of a BSDF with a delta lobe (conductor, dielectric, thindielectric, plastic, mask, null) \
             is not supported yet; blends of diffuse and rough BSDFs are",
        ));
    }
    Ok(Bsdf::Blend(BlendBsdf { weight, nested: Box::new(nested) }))
}
