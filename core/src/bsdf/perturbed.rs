//! A nested BSDF seen in a perturbed shading frame: what `bumpmap` and `normalmap`
//! share, as Mitsuba 3.9.1 evaluates it.
//!
//! The perturbed frame is given in the local coordinates of the unperturbed one.
//! `wi` and `wo` are carried into it; a direction on opposite sides of the two frames
//! (`wo.z` and `wo'.z` of different signs) gets nothing. With `shadowing`, values and
//! sampled weights are multiplied by the microfacet-based shadowing term of Estevez et
//! al. 2019 (Mitsuba's `eval_shadow_terminator`), which softens the terminator a
//! perturbed normal otherwise leaves hard: with a = min(tan^2(theta_n) / 8, 1),
//! G = 2 / (1 + sqrt(1 + a tan^2(theta_o))).

use super::{Bsdf, BsdfSample, ShadingCtx};
use crate::math::{Frame, Spectrum, Vec2, Vec3};

/// Flips a perturbed normal that faces away from `wi` (Mitsuba's
/// `flip_invalid_normals`, after Schüssler et al. 2017): mirrors it about the
/// unperturbed normal, keeping its height.
pub fn flip_invalid(n: Vec3, wi: Vec3) -> Vec3 {
    if wi.z * wi.dot(n) <= 0.0 {
        Vec3::new(-n.x, -n.y, n.z)
    } else {
        n
    }
}

fn tan2_theta(v: Vec3) -> f32 {
    let c2 = v.z * v.z;
    (1.0 - c2).max(0.0) / c2
}

/// Mitsuba's `eval_shadow_terminator(n, wo)`, both in the unperturbed frame.
pub fn shadow_terminator(n: Vec3, wo: Vec3) -> f32 {
    let a2 = (0.125 * tan2_theta(n)).min(1.0);
    let g = 2.0 / (1.0 + (1.0 + a2 * tan2_theta(wo)).sqrt());
    if g.is_finite() {
        g
    } else {
        0.0
    }
}

pub struct Perturbed<'a> {
    pub frame: Frame,
    pub shadowing: bool,
    pub nested: &'a Bsdf,
}

impl Perturbed<'_> {
    /// The context seen by the nested BSDF: the same surface, its frame the perturbed one.
    fn ctx<'c>(&self, ctx: &ShadingCtx<'c>) -> ShadingCtx<'c> {
        let (outer, f) = (&ctx.frame, &self.frame);
        let frame = Frame { s: outer.to_world(f.s), t: outer.to_world(f.t), n: outer.to_world(f.n) };
        ShadingCtx { frame, ..*ctx }
    }
    fn shadowing(&self, wo: Vec3) -> f32 {
        if self.shadowing {
            shadow_terminator(self.frame.n, wo)
        } else {
            1.0
        }
    }
    pub fn eval(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> Spectrum {
        let wo_p = self.frame.to_local(wo);
        if !(wo.z * wo_p.z > 0.0) {
            return Spectrum::ZERO;
        }
        self.nested.eval(&self.ctx(ctx), self.frame.to_local(wi), wo_p) * self.shadowing(wo)
    }
    pub fn pdf(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> f32 {
        let wo_p = self.frame.to_local(wo);
        if !(wo.z * wo_p.z > 0.0) {
            return 0.0;
        }
        self.nested.pdf(&self.ctx(ctx), self.frame.to_local(wi), wo_p)
    }
    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        let mut s = self.nested.sample(&self.ctx(ctx), self.frame.to_local(wi), u1, u2)?;
        let wo = self.frame.to_world(s.wo);
        if !(s.wo.z * wo.z > 0.0) {
            return None;
        }
        s.wo = wo;
        s.weight *= self.shadowing(wo);
        Some(s)
    }
}

/// An adapter that evaluates its nested BSDF in a perturbed frame: it says which frame,
/// this gives it the BSDF methods.
pub trait FramePerturbing {
    fn perturbed(&self, ctx: &ShadingCtx, wi: Vec3) -> Perturbed<'_>;
    fn nested(&self) -> &Bsdf;
    fn eval(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> Spectrum {
        self.perturbed(ctx, wi).eval(ctx, wi, wo)
    }
    fn pdf(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> f32 {
        self.perturbed(ctx, wi).pdf(ctx, wi, wo)
    }
    fn sample(&self, ctx: &ShadingCtx, wi: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        self.perturbed(ctx, wi).sample(ctx, wi, u1, u2)
    }
    fn has_smooth(&self) -> bool {
        self.nested().has_smooth()
    }
}

/// Mitsuba's `flip_invalid_normals` and `use_shadowing_function` (both default true).
pub fn options(p: &crate::xml::props::Plugin) -> crate::Result<(bool, bool)> {
    Ok((p.bool_or("flip_invalid_normals", true)?, p.bool_or("use_shadowing_function", true)?))
}

/// The one nested `<bsdf>` of an adapter.
pub fn nested_bsdf<'a>(
    b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
) -> crate::Result<Box<Bsdf>> {
    let kids = p.objects("bsdf")?;
    let [nested] = kids.as_slice() else {
        return Err(p.err(format!("needs exactly one nested <bsdf>, found {}", kids.len())));
    };
    let i = b.bsdf(nested)?;
    Ok(Box::new(b.bsdfs[i as usize].clone()))
}
