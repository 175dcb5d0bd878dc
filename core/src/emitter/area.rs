//! Emission from the front side of a shape (the side its normal points to).
//!
//! ```xml
//! <shape type="rectangle">
//!     <emitter type="area">
//!         <rgb name="radiance" value="17, 12, 4"/>
//!     </emitter>
//! </shape>
//! ```

use super::LightSample;
use crate::math::{Spectrum, Vec2, Vec3};
use crate::shape::{Geometry, Hit};

#[derive(Debug, Clone)]
pub struct AreaLight {
    pub shape: u32,
    pub radiance: Spectrum,
}

impl AreaLight {
    pub fn sample(&self, geom: &Geometry, r: Vec3, u: Vec2) -> Option<LightSample> {
        let shape = &geom.shapes[self.shape as usize];
        let (p, n, pdf) = shape.sample_direction(r, u)?;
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
        Some(LightSample { p, n: Some(n), wi, dist, value: self.radiance, pdf, delta: false })
    }
    pub fn eval(&self, hit: &Hit, toward: Vec3) -> Spectrum {
        if hit.ns.dot(toward) > 0.0 {
            self.radiance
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
    _b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
    shape: u32,
) -> crate::Result<super::Emitter> {
    use crate::xml::props::TexSource;
    let radiance = match p.texture("radiance")? {
        Some(TexSource::Constant(c, _)) => c,
        Some(TexSource::Node(t)) => {
            return Err(crate::Error::at(&t.loc, "textured area light radiance is not supported; give a colour"))
        }
        None => return Err(p.err("needs a 'radiance'")),
    };
    if radiance.min_element() < 0.0 {
        return Err(p.err("'radiance' must not be negative"));
    }
    Ok(super::Emitter::Area(AreaLight { shape, radiance }))
}
