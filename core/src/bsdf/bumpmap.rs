//! Bump mapping: a height field tilts the shading frame of a nested BSDF.
//!
//! ```xml
//! <bsdf type="bumpmap">
//!     <texture type="bitmap">                      <!-- the height field, any name -->
//!         <string name="filename" value="bumps.png"/>
//!         <boolean name="raw" value="true"/>
//!     </texture>
//!     <float name="scale" value="1"/>               <!-- gradient multiplier -->
//!     <boolean name="flip_invalid_normals" value="true"/>
//!     <boolean name="use_shadowing_function" value="true"/>
//!     <bsdf type="roughplastic"/>
//! </bsdf>
//! ```
//! As Mitsuba 3.9.1: the height's luminance gradient by (u, v) (bilinear, as Mitsuba's
//! `eval_1_grad`; other textures have none, so Mitsuba refuses them at render time and
//! kestrel at load) displaces dp/du and dp/dv along the shading normal; their cross
//! product, turned to the geometric normal's side (and mirrored if it faces away from
//! `wi`, `flip_invalid_normals`), is the new normal. The new tangent is Mitsuba's:
//! world-space dp/du orthogonalized against that normal as if it were in local
//! coordinates (what Mitsuba 3.9.1's code computes; it matters only to anisotropic
//! nested BSDFs, and kestrel follows it so their images agree). See `perturbed` for
//! evaluation and the shadowing term.

use super::perturbed::{flip_invalid, FramePerturbing, Perturbed};
use super::{Bsdf, ShadingCtx};
use crate::math::{Frame, Vec3};
use crate::texture::{Bitmap, Texture};

#[derive(Debug, Clone)]
pub struct BumpMap {
    pub height: Bitmap,
    pub scale: f32,
    pub flip_invalid: bool,
    pub shadowing: bool,
    pub nested: Box<Bsdf>,
}

impl FramePerturbing for BumpMap {
    fn nested(&self) -> &Bsdf {
        &self.nested
    }
    fn perturbed(&self, ctx: &ShadingCtx, wi: Vec3) -> Perturbed<'_> {
        let g = self.height.eval_1_grad(ctx.uv) * self.scale;
        let (dpdu, dpdv) = (ctx.frame.to_local(ctx.dpdu), ctx.frame.to_local(ctx.dpdv));
        let du = Vec3::new(dpdu.x, dpdu.y, g.x);
        let dv = Vec3::new(dpdv.x, dpdv.y, g.y);
        let mut n = du.cross(dv).normalize_or(Vec3::Z);
        if ctx.frame.to_local(ctx.ng).dot(n) < 0.0 {
            n = -n;
        }
        if self.flip_invalid {
            n = flip_invalid(n, wi);
        }
        let frame = Frame::from_normal_tangent(n, ctx.dpdu);
        Perturbed { frame, shadowing: self.shadowing, nested: &self.nested }
    }
}

/// `type="bumpmap"`: one nested `<texture>` (a bitmap), `scale`, the two options of
/// `perturbed::options` and one nested BSDF.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<Bsdf> {
    let texs = p.objects("texture")?;
    let [tex] = texs.as_slice() else {
        return Err(p.err(format!("needs exactly one nested <texture> (the height field), found {}", texs.len())));
    };
    let height = match b.texture(crate::xml::props::TexSource::Node(tex), false)? {
        Texture::Bitmap(bm) => bm,
        _ => return Err(crate::Error::at(
            &tex.loc,
            "a bumpmap's height field must be a bitmap: other textures have no gradient (Mitsuba 3 refuses them too)",
        )),
    };
    let scale = p.float_or("scale", 1.0)?;
    if !scale.is_finite() {
        return Err(p.err("'scale' must be finite"));
    }
    let (flip_invalid, shadowing) = super::perturbed::options(p)?;
    let nested = super::perturbed::nested_bsdf(b, p)?;
    Ok(Bsdf::BumpMap(BumpMap { height, scale, flip_invalid, shadowing, nested }))
}
