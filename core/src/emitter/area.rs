//! Emission from the front side of a shape (the side its normal points to).
//!
//! ```xml
//! <shape type="rectangle">
//!     <emitter type="area">
//!         <rgb name="radiance" value="17, 12, 4"/>   <!-- or a texture, by the surface's uv -->
//!     </emitter>
//! </shape>
//! ```
//! A textured radiance is looked up at the uv a hit at the point would have, and points
//! are sampled by the texture's luminance times area ([`super::emission_pieces`]) on
//! meshes, disks and cylinders; a sphere keeps sampling the solid angle of its visible
//! cap, which does better there.

use super::LightSample;
use crate::math::{Spectrum, Vec2, Vec3};
use crate::shape::{Geometry, Hit};

#[derive(Debug, Clone)]
pub struct AreaLight {
    pub shape: u32,
    /// The radiance where it is constant (for a texture: its mean, which picking lights
    /// by power reads).
    pub radiance: Spectrum,
    /// A textured radiance, looked up by the surface's uv.
    pub texture: Option<crate::texture::Texture>,
    /// For a textured light: its pieces weighted by radiance times area (built once
    /// the shape exists, see [`AreaLight::prepare`]).
    pub pieces: Option<std::sync::Arc<super::emission_pieces::EmissionPieces>>,
}

impl AreaLight {
    /// Cut a textured light into pieces for sampling by its texture (a no-op for
    /// untextured lights), once its shape is built.
    pub fn prepare(&mut self, shape: &crate::shape::Shape) {
        if let Some(t) = &self.texture {
            if let Some(pieces) = super::emission_pieces::EmissionPieces::build(&shape.geom, t) {
                tracing::debug!(pieces = pieces.len(), "textured area light cut for sampling");
                self.pieces = Some(std::sync::Arc::new(pieces));
            }
        }
    }

    pub fn sample(&self, geom: &Geometry, r: Vec3, u: Vec2) -> Option<LightSample> {
        let shape = &geom.shapes[self.shape as usize];
        let (p, n, pdf, uv) = match (&self.texture, &self.pieces) {
            (None, _) => shape.sample_direction(r, u).map(|(p, n, pdf)| (p, n, pdf, Vec2::ZERO))?,
            (Some(_), Some(pieces)) => {
                let (p, n, uv, pdf_area) = pieces.sample(&shape.geom, u)?;
                (p, n, solid_angle(pdf_area, r, p, n), uv)
            }
            (Some(_), None) => shape.sample_direction_uv(r, u)?,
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
        match &self.pieces {
            None => geom.shapes[self.shape as usize].pdf_direction(r, hit.p, hit.ng),
            Some(pieces) => solid_angle(pieces.pdf_area(hit.prim as usize, hit.bary, hit.uv), r, hit.p, hit.ng),
        }
    }
}

/// A density per unit area at `p` (normal `n`) as seen from `r`, per solid angle.
fn solid_angle(pdf_area: f32, r: Vec3, p: Vec3, n: Vec3) -> f32 {
    let to = p - r;
    let d2 = to.length_squared();
    let cos = to.dot(n).abs() / d2.sqrt();
    if cos > 0.0 {
        pdf_area * d2 / cos
    } else {
        0.0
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
    Ok(super::Emitter::Area(AreaLight { shape, radiance, texture, pieces: None }))
}
