//! Emission from the front side of a shape (the side its normal points to).
//!
//! ```xml
//! <shape type="rectangle">
//!     <emitter type="area">
//!         <rgb name="radiance" value="17, 12, 4"/>   <!-- or a texture, by the surface's uv -->
//!     </emitter>
//! </shape>
//! ```
//! A textured radiance is looked up at the uv a hit at the point would have; points are
//! sampled by area as for a constant one (not yet by the texture's luminance), which is
//! unbiased, only noisier where the texture is mostly dark.

use super::LightSample;
use crate::math::{Spectrum, Vec2, Vec3};
use crate::shape::{Geometry, Hit};

#[derive(Debug, Clone)]
pub struct AreaLight {
    pub shape: u32,
    /// The radiance where it is constant (for a texture: its mean, which picking lights
    /// by power reads).
    pub radiance: Spectrum,
    /// A textured radiance, looked up by the surface's uv (points are still sampled by
    /// area, not by the texture).
    pub texture: Option<crate::texture::Texture>,
}

impl AreaLight {
    pub fn sample(&self, geom: &Geometry, r: Vec3, u: Vec2) -> Option<LightSample> {
        let shape = &geom.shapes[self.shape as usize];
        let (p, n, pdf, uv) = match self.texture {
            None => shape.sample_direction(r, u).map(|(p, n, pdf)| (p, n, pdf, Vec2::ZERO))?,
            Some(_) => shape.sample_direction_uv(r, u)?,
        };
        let to = p - r;
        let dist = to.length();
        if !(dist > 0.0) || !(pdf > 0.0) || !pdf.is_finite() {
            return None;
        }
        let wi = to / dist;
        // One-sided: light leaves only along the normal's side.
        if n.dot(-wi) <= 0.0 {
            return None;
        }
        Some(LightSample { p, n: Some(n), wi, dist, value: self.radiance_at(uv), pdf, delta: false })
    }
    #[inline]
    fn radiance_at(&self, uv: Vec2) -> Spectrum {
        match &self.texture {
            None => self.radiance,
            Some(t) => t.eval(&crate::bsdf::ShadingCtx::at_uv(uv)).max(Spectrum::ZERO),
        }
    }
    pub fn eval(&self, hit: &Hit, toward: Vec3) -> Spectrum {
        if hit.ns.dot(toward) > 0.0 {
            self.radiance_at(hit.uv)
        } else {
            Spectrum::ZERO
        }
    }
    pub fn pdf(&self, geom: &Geometry, r: Vec3, hit: &Hit) -> f32 {
        geom.shapes[self.shape as usize].pdf_direction(r, hit.p, hit.ng)
    }
}

/// `type="area"`, inside a `<shape>` (or declared with an id and referenced by one).
pub fn load<'a>(
    b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
    shape: u32,
) -> crate::Result<super::Emitter> {
    use crate::xml::props::TexSource;
    let (radiance, texture) = match p.texture("radiance")? {
        Some(TexSource::Constant(c, _)) => (c, None),
        Some(src @ TexSource::Node(t)) => {
            let tex = b.texture(src, false)?;
            if !tex.mesh_attributes().is_empty() {
                return Err(crate::Error::at(&t.loc, "an area light's radiance cannot be a mesh_attribute yet"));
            }
            (Spectrum::splat(tex.mean()), Some(tex))
        }
        None => return Err(p.err("needs a 'radiance'")),
    };
    if radiance.min_element() < 0.0 || radiance.is_nan() {
        return Err(p.err("'radiance' must not be negative"));
    }
    Ok(super::Emitter::Area(AreaLight { shape, radiance, texture }))
}
