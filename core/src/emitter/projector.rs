//! A projector: a point light that casts an image, framed like a perspective camera.
//!
//! ```xml
//! <emitter type="projector">
//!     <transform name="to_world"><lookat origin="0, 4, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
//!     <texture name="irradiance" type="bitmap"> ... </texture>  <!-- or a colour -->
//!     <float name="scale" value="1"/>
//!     <float name="fov" value="30"/>               <!-- or fov_axis / focal_length -->
//! </emitter>
//! ```
//! As Mitsuba 3.9.1: the image spans the field of view as a perspective camera's film
//! would (aspect from the image's resolution, 1 for a colour), and a surface facing the
//! projector at local depth 1 receives `scale` times the image's value as irradiance:
//! the value at a receiver at local depth z, seen at cosine c to the projector's axis,
//! is pi x scale x E(uv) / (z^2 c).

use super::LightSample;
use crate::loader::Builder;
use crate::math::{Mat4, Vec2, Vec3};
use crate::texture::Texture;
use crate::xml::props::Plugin;

#[derive(Debug, Clone)]
pub struct Projector {
    pub to_local: Mat4,
    pub position: Vec3,
    /// The local +z axis in world space, as `to_world` maps it (Mitsuba's `ds.n`).
    pub axis: Vec3,
    pub irradiance: Texture,
    pub scale: f32,
    pub tan_half_x: f32,
    pub aspect: f32,
}

impl Projector {
    pub fn sample(&self, r: Vec3) -> Option<LightSample> {
        let l = self.to_local.transform_point3(r);
        if !(l.z > 0.0) {
            return None;
        }
        // The inverse of the perspective camera's film-to-direction mapping.
        let uv = Vec2::new(
            0.5 - 0.5 * l.x / (l.z * self.tan_half_x),
            0.5 - 0.5 * l.y * self.aspect / (l.z * self.tan_half_x),
        );
        if !(uv.cmpge(Vec2::ZERO).all() && uv.cmple(Vec2::ONE).all()) {
            return None;
        }
        let to = self.position - r;
        let dist = to.length();
        if !(dist > 0.0) {
            return None;
        }
        let wi = to / dist;
        let cos = -self.axis.dot(wi);
        let e = self.irradiance.eval(&crate::bsdf::ShadingCtx::at_uv(uv));
        let value = e * (std::f32::consts::PI * self.scale / (l.z * l.z * cos));
        if !value.is_finite() || !(cos > 0.0) {
            return None;
        }
        Some(LightSample { p: self.position, n: None, wi, dist, value, pdf: 1.0, delta: true })
    }
}

/// `type="projector"`.
pub fn load<'a>(b: &mut Builder<'a>, p: &Plugin<'a>) -> crate::Result<super::Emitter> {
    let irradiance = match p.texture("irradiance")? {
        Some(src) => b.texture(src, false)?,
        None => return Err(p.err("needs an 'irradiance' (a texture or a colour)")),
    };
    let aspect = match &irradiance {
        Texture::Bitmap(bm) => bm.image.width as f32 / bm.image.height as f32,
        _ => 1.0,
    };
    let scale = p.float_or("scale", 1.0)?;
    if !(scale >= 0.0 && scale.is_finite()) {
        return Err(p.err(format!("'scale' must be finite and >= 0, got {scale}")));
    }
    let fov_x = crate::camera::perspective::fov_x(p, aspect)?;
    let tw = p.transform("to_world")?.unwrap_or(crate::math::DMat4::IDENTITY).as_mat4();
    Ok(super::Emitter::Projector(Box::new(Projector {
        to_local: tw.inverse(),
        position: tw.transform_point3(Vec3::ZERO),
        axis: tw.transform_vector3(Vec3::Z),
        irradiance,
        scale,
        tan_half_x: (fov_x.to_radians() * 0.5).tan(),
        aspect,
    })))
}
