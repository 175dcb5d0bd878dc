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
//! A delta lobe drawn (conductor, dielectric, thindielectric, plastic's coating) is
//! weighed as Mitsuba 3.9.1 weighs it (probed with its Python API): its throughput and
//! probability, times the nested BSDF's share, plus the other BSDF's smooth value and
//! density in that direction, and the weight is their ratio. This mixes a discrete
//! probability with a density, so where the other BSDF also reflects towards the
//! mirror direction the estimate is below the blend's exact albedo (by ~9% for a
//! diffuse and smooth metal, 0.7 and 0.3); kestrel keeps it so that files render as in
//! Mitsuba. Masks and nulls in blends are still refused.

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
        let (mut s, share, other) = if u1 > w {
            let s = self.nested[0].sample(ctx, wi, ((u1 - w) / (1.0 - w)).min(1.0 - f32::EPSILON / 2.0), u2)?;
            (s, 1.0 - w, &self.nested[1])
        } else {
            (self.nested[1].sample(ctx, wi, (u1 / w).min(1.0 - f32::EPSILON / 2.0), u2)?, w, &self.nested[0])
        };
        // As Mitsuba 3.9.1: the drawn BSDF's value and density (for a delta lobe its
        // throughput and probability), times its share, plus the other BSDF's smooth
        // value and density in that direction. For a smooth sample this is exactly the
        // blend's eval and pdf.
        let pdf = share * s.pdf + (1.0 - share) * other.pdf(ctx, wi, s.wo);
        let value = s.weight * (share * s.pdf) + other.eval(ctx, wi, s.wo) * (1.0 - share);
        if !(pdf > 0.0) {
            return None;
        }
        s.weight = value / pdf;
        s.pdf = pdf;
        Some(s)
    }
    pub fn has_smooth(&self) -> bool {
        self.nested[0].has_smooth() || self.nested[1].has_smooth()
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
    Ok(Bsdf::Blend(BlendBsdf { weight, nested: Box::new(nested) }))
}
