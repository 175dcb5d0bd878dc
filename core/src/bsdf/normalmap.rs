//! Normal mapping: a texture gives the shading normal of a nested BSDF.
//!
//! ```xml
//! <bsdf type="normalmap">
//!     <texture name="normalmap" type="bitmap">
//!         <string name="filename" value="normals.png"/>
//!         <boolean name="raw" value="true"/>        <!-- normal maps are not sRGB -->
//!     </texture>
//!     <boolean name="flip_invalid_normals" value="true"/>
//!     <boolean name="use_shadowing_function" value="true"/>
//!     <bsdf type="roughplastic"/>
//! </bsdf>
//! ```
//! As Mitsuba 3.9.1: the texture's colour c gives the normal 2c - 1 in the local
//! shading frame ((0.5, 0.5, 1) changes nothing), mirrored about the unperturbed
//! normal if it faces away from `wi` (`flip_invalid_normals`), normalized; the new
//! tangent is the local x axis orthogonalized against it. See `perturbed` for
//! evaluation and the shadowing term.

use super::perturbed::{flip_invalid, FramePerturbing, Perturbed};
use super::{Bsdf, ShadingCtx};
use crate::math::{Frame, Vec3};
use crate::texture::Texture;

#[derive(Debug, Clone)]
pub struct NormalMap {
    pub normals: Texture,
    pub flip_invalid: bool,
    pub shadowing: bool,
    pub nested: Box<Bsdf>,
}

impl FramePerturbing for NormalMap {
    fn nested(&self) -> &Bsdf {
        &self.nested
    }
    fn perturbed(&self, ctx: &ShadingCtx, wi: Vec3) -> Perturbed<'_> {
        let mut m = self.normals.eval(ctx) * 2.0 - Vec3::ONE;
        if self.flip_invalid {
            m = flip_invalid(m, wi);
        }
        let n = m.normalize_or(Vec3::Z);
        Perturbed { frame: Frame::from_normal_tangent(n, Vec3::X), shadowing: self.shadowing, nested: &self.nested }
    }
}

/// `type="normalmap"`: the `normalmap` texture, the two options of
/// `perturbed::options` and one nested BSDF.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<Bsdf> {
    let Some(src) = p.texture("normalmap")? else {
        return Err(p.err("needs a 'normalmap' texture"));
    };
    let normals = b.texture(src, false)?;
    let (flip_invalid, shadowing) = super::perturbed::options(p)?;
    let nested = super::perturbed::nested_bsdf(b, p)?;
    Ok(Bsdf::NormalMap(NormalMap { normals, flip_invalid, shadowing, nested }))
}
