//! Makes a one-sided BSDF scatter on both sides (or a different BSDF on the back).
//!
//! ```xml
//! <bsdf type="twosided">
//!     <bsdf type="diffuse"/>            <!-- front (and back, if only one is given) -->
//!     <bsdf type="diffuse"/>            <!-- optional: back side -->
//! </bsdf>
//! ```
//! Seen from the back, both directions are mirrored through the surface (z -> -z),
//! the back BSDF is queried, and a sampled direction is mirrored back.

use super::{Bsdf, BsdfSample, ShadingCtx};
use crate::math::{Spectrum, Vec2, Vec3};

#[derive(Debug, Clone)]
pub struct TwoSided {
    pub sides: Box<[Bsdf; 2]>,
}

fn flip(v: Vec3) -> Vec3 {
    Vec3::new(v.x, v.y, -v.z)
}

impl TwoSided {
    pub fn eval(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> Spectrum {
        if wi.z > 0.0 {
            self.sides[0].eval(ctx, wi, wo)
        } else {
            self.sides[1].eval(ctx, flip(wi), flip(wo))
        }
    }
    pub fn pdf(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z > 0.0 {
            self.sides[0].pdf(ctx, wi, wo)
        } else {
            self.sides[1].pdf(ctx, flip(wi), flip(wo))
        }
    }
    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        if wi.z > 0.0 {
            self.sides[0].sample(ctx, wi, u1, u2)
        } else {
            let mut s = self.sides[1].sample(ctx, flip(wi), u1, u2)?;
            s.wo = flip(s.wo);
            Some(s)
        }
    }
    pub fn has_smooth(&self) -> bool {
        self.sides[0].has_smooth() || self.sides[1].has_smooth()
    }
}

/// The name of a BSDF family that lets light through the surface, if `b` is one.
fn transmitting(b: &Bsdf) -> Option<&'static str> {
    match b {
        Bsdf::Dielectric(_) => Some("dielectric"),
        Bsdf::ThinDielectric(_) => Some("thindielectric"),
        Bsdf::RoughDielectric(_) => Some("roughdielectric"),
        Bsdf::Mask(_) => Some("mask"),
        Bsdf::Null(_) => Some("null"),
        Bsdf::Principled(p) if p.has.spec_trans => Some("principled with spec_trans"),
        Bsdf::PrincipledThin(_) => Some("principledthin"),
        other => other.children().iter().find_map(transmitting),
    }
}

/// `type="twosided"`: one nested BSDF for both sides, or two (front, back).
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<Bsdf> {
    let kids = p.objects("bsdf")?;
    let built = match kids.as_slice() {
        [a] => {
            let a = b.bsdf(a)?;
            [a, a]
        }
        [a, bk] => [b.bsdf(a)?, b.bsdf(bk)?],
        _ => return Err(p.err(format!("needs one or two nested <bsdf>, found {}", kids.len()))),
    };
    let sides = built.map(|i| b.bsdfs[i as usize].clone());
    if sides.iter().any(|s| matches!(s, Bsdf::TwoSided(_))) {
        return Err(p.err("a twosided BSDF cannot nest another twosided BSDF"));
    }
    if let Some(t) = sides.iter().find_map(transmitting) {
        return Err(p.err(format!(
            "a twosided BSDF can only nest BSDFs without transmission, as in Mitsuba 3 ({t} transmits; \
             put the twosided inside it, e.g. a mask of a twosided diffuse)"
        )));
    }
    Ok(Bsdf::TwoSided(TwoSided { sides: Box::new(sides) }))
}
