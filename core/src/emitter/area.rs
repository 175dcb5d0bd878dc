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
//! cap, which does better there. On a mesh the radiance can be one of its attributes
//! (`<texture name="radiance" type="mesh_attribute">`, vertex colours say): looked up
//! by the triangle and barycentrics, sampled by the attribute's bound over each
//! triangle, its area-weighted mean as the light's power.

use super::LightSample;
use crate::math::{Spectrum, Vec2, Vec3};
use crate::shape::{Geometry, Hit, ShapeGeom};
use crate::texture::Texture;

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
        if let (Some(Texture::MeshAttribute(t)), ShapeGeom::Mesh(mesh)) = (&self.texture, &shape.geom) {
            self.radiance = attribute_mean(mesh, &t.name) * t.scale;
        }
        if let Some(t) = &self.texture {
            if let Some(pieces) = super::emission_pieces::EmissionPieces::build(&shape.geom, t) {
                tracing::debug!(pieces = pieces.len(), "textured area light cut for sampling");
                self.pieces = Some(std::sync::Arc::new(pieces));
            }
        }
    }

    pub fn sample(&self, geom: &Geometry, r: Vec3, u: Vec2) -> Option<LightSample> {
        let shape = &geom.shapes[self.shape as usize];
        let Some(texture) = &self.texture else {
            // The common case, kept lean: a constant radiance.
            let (p, n, pdf) = shape.sample_direction(r, u)?;
            return leaving(r, p, n, pdf, self.radiance);
        };
        let (p, n, pdf, uv, on) = match &self.pieces {
            Some(pieces) => {
                let s = pieces.sample(&shape.geom, u)?;
                (s.p, s.n, solid_angle(s.pdf_area, r, s.p, s.n), s.uv, (s.prim, s.bary))
            }
            None => shape.sample_direction_uv(r, u).map(|(p, n, pdf, uv)| (p, n, pdf, uv, (0, Vec2::ZERO)))?,
        };
        leaving(r, p, n, pdf, self.textured(texture, geom, uv, on))
    }

    /// The radiance at a point of the light: by its uv, or on a mesh by its triangle
    /// and barycentrics `(prim, bary)` (for a mesh attribute).
    #[inline]
    fn radiance_at(&self, geom: &Geometry, uv: Vec2, on: (u32, Vec2)) -> Spectrum {
        match &self.texture {
            None => self.radiance,
            Some(t) => self.textured(t, geom, uv, on),
        }
    }

    #[inline(never)]
    fn textured(&self, t: &Texture, geom: &Geometry, uv: Vec2, (prim, bary): (u32, Vec2)) -> Spectrum {
        let mut ctx = crate::bsdf::ShadingCtx::at_uv(uv);
        if let ShapeGeom::Mesh(m) = &geom.shapes[self.shape as usize].geom {
            (ctx.mesh, ctx.prim, ctx.bary) = (Some(m), prim, bary);
        }
        t.eval(&ctx).max(Spectrum::ZERO)
    }
    pub fn eval(&self, geom: &Geometry, hit: &Hit, toward: Vec3) -> Spectrum {
        if hit.ns.dot(toward) > 0.0 {
            self.radiance_at(geom, hit.uv, (hit.prim, hit.bary))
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

/// The area-weighted mean of a mesh attribute (each channel at least 0), the power a
/// light of that radiance is picked by.
fn attribute_mean(mesh: &crate::shape::mesh::Mesh, name: &str) -> Spectrum {
    let Some(a) = mesh.attributes.iter().find(|a| a.name == name) else { return Spectrum::ZERO };
    let (mut sum, mut area) = (glam::DVec3::ZERO, 0.0f64);
    for (t, &v) in mesh.indices.iter().enumerate() {
        // A linear function's mean over a triangle is its corners' mean.
        let corners = [Vec2::ZERO, Vec2::X, Vec2::Y].map(|b| a.at(t, v, b).max(Spectrum::ZERO));
        let w = mesh.tri_area(t) as f64;
        sum += (corners[0] + corners[1] + corners[2]).as_dvec3() * (w / 3.0);
        area += w;
    }
    if area > 0.0 {
        (sum / area).as_vec3()
    } else {
        Spectrum::ZERO
    }
}

/// The light sample at `p` (normal `n`) seen from `r` with density `pdf` per solid
/// angle, if light leaves toward `r` (one-sided: along the normal's side).
#[inline]
fn leaving(r: Vec3, p: Vec3, n: Vec3, pdf: f32, value: Spectrum) -> Option<LightSample> {
    let to = p - r;
    let dist = to.length();
    if !(dist > 0.0) || !(pdf > 0.0) || !pdf.is_finite() {
        return None;
    }
    let wi = to / dist;
    if n.dot(-wi) <= 0.0 {
        return None;
    }
    Some(LightSample { p, n: Some(n), wi, dist, value, pdf, delta: false })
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
            if !matches!(tex, Texture::MeshAttribute(_)) && !tex.mesh_attributes().is_empty() {
                return Err(crate::Error::at(
                    &t.loc,
                    "an area light's radiance can be a mesh_attribute, not a texture holding one",
                ));
            }
            // A mesh attribute's mean is set once the mesh is known (`prepare`).
            (Spectrum::splat(tex.mean()), Some(tex))
        }
        None => return Err(p.err("needs a 'radiance'")),
    };
    if radiance.min_element() < 0.0 || radiance.is_nan() {
        return Err(p.err("'radiance' must not be negative"));
    }
    Ok(super::Emitter::Area(AreaLight { shape, radiance, texture, pieces: None }))
}
