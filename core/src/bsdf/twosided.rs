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

/// `v` mirrored through the surface (z negated, exactly as `-z`) if `mirror`.
#[inline(always)]
fn mirror_if(v: Vec3, mirror: bool) -> Vec3 {
    Vec3::new(v.x, v.y, f32::from_bits(v.z.to_bits() ^ ((mirror as u32) << 31)))
}

impl TwoSided {
    /// The side facing `wi`, with both directions mirrored onto its front if it is the
    /// back. Chosen without a branch: rays meet either side of a twosided surface about
    /// equally often (the shared Cornell box's walls), and a branch mispredicted every
    /// other call.
    #[inline(always)]
    fn facing(&self, wi: Vec3, wo: Vec3) -> (&Bsdf, Vec3, Vec3) {
        let back = !(wi.z > 0.0);
        (&self.sides[back as usize], mirror_if(wi, back), mirror_if(wo, back))
    }

    // A diffuse side (most twosided BSDFs) is called directly: through `Bsdf`'s dispatch
    // the call recurses and cannot be inlined (measured: ~2% of the instructions of a
    // render of the shared Cornell box, whose every surface is a twosided diffuse).
    pub fn eval(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> Spectrum {
        match self.facing(wi, wo) {
            (Bsdf::Diffuse(d), wi, wo) => d.eval(ctx, wi, wo),
            (b, wi, wo) => b.eval(ctx, wi, wo),
        }
    }
    pub fn pdf(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> f32 {
        match self.facing(wi, wo) {
            (Bsdf::Diffuse(d), wi, wo) => d.pdf(ctx, wi, wo),
            (b, wi, wo) => b.pdf(ctx, wi, wo),
        }
    }
    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        let front = wi.z > 0.0;
        let (side, wi, _) = self.facing(wi, Vec3::ZERO);
        let s = match side {
            Bsdf::Diffuse(d) => d.sample(ctx, wi, u1, u2),
            b => b.sample(ctx, wi, u1, u2),
        }?;
        Some(BsdfSample { wo: mirror_if(s.wo, !front), ..s })
    }
    pub fn has_smooth(&self) -> bool {
        let smooth = |b: &Bsdf| match b {
            Bsdf::Diffuse(_) => true,
            b => b.has_smooth(),
        };
        smooth(&self.sides[0]) || smooth(&self.sides[1])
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
