//! A spot light: a point light whose intensity falls off linearly in angle from
//! `beam_width` to `cutoff_angle` around its local +z axis.
//!
//! ```xml
//! <emitter type="spot">
//!     <transform name="to_world"><lookat origin="0, 5, 0" target="0, 0, 0" up="0, 0, 1"/></transform>
//!     <rgb name="intensity" value="10"/>          <!-- W/sr at the centre; default 1 -->
//!     <float name="cutoff_angle" value="20"/>     <!-- degrees; default 20 -->
//!     <float name="beam_width" value="15"/>       <!-- degrees; default 3/4 of cutoff -->
//!     <texture name="texture" type="bitmap"> ... </texture>  <!-- optional: projected -->
//! </emitter>
//! ```
//! With a `texture`, the intensity is multiplied by it as Mitsuba 3.9.1 projects it
//! (checked with its Python API): a local direction d looks up
//! uv = (0.5 + 0.5 d.x / (d.z tan(cutoff)), 0.5 + 0.5 d.y / (d.z tan(cutoff))).

use super::LightSample;
use crate::loader::Builder;
use crate::math::{Mat4, Spectrum, Vec3};
use crate::xml::props::Plugin;

#[derive(Debug, Clone)]
pub struct SpotLight {
    pub to_world: Mat4,
    pub to_local: Mat4,
    pub position: Vec3,
    pub intensity: Spectrum,
    pub cutoff: f32,
    pub cos_cutoff: f32,
    pub cos_beam: f32,
    pub inv_transition: f32,
    pub texture: Option<crate::texture::Texture>,
    /// tan(cutoff): the texture spans the cone's tangent plane.
    pub uv_factor: f32,
}

impl SpotLight {
    pub fn new(to_world: Mat4, intensity: Spectrum, cutoff_deg: f32, beam_deg: f32) -> Self {
        let (c, b) = (cutoff_deg.to_radians(), beam_deg.to_radians());
        SpotLight {
            to_local: to_world.inverse(),
            position: to_world.transform_point3(Vec3::ZERO),
            to_world,
            intensity,
            cutoff: c,
            cos_cutoff: c.cos(),
            cos_beam: b.cos(),
            inv_transition: if c > b { 1.0 / (c - b) } else { 0.0 },
            texture: None,
            uv_factor: c.tan(),
        }
    }
    /// The projected texture's value towards local direction `local` (1 without one).
    fn texture_at(&self, local: Vec3) -> Spectrum {
        let Some(t) = &self.texture else { return Spectrum::ONE };
        let d = local.normalize_or_zero();
        let k = 0.5 / (d.z * self.uv_factor);
        let uv = crate::math::Vec2::new(0.5 + d.x * k, 0.5 + d.y * k);
        if !uv.is_finite() {
            return Spectrum::ZERO;
        }
        t.eval(&crate::bsdf::ShadingCtx::at_uv(uv))
    }
    /// Mitsuba's falloff: 1 inside the beam, linear in angle to 0 at the cutoff.
    pub fn falloff(&self, local: Vec3) -> f32 {
        let ct = local.normalize_or_zero().z;
        if ct <= self.cos_cutoff {
            return 0.0;
        }
        if ct >= self.cos_beam {
            1.0
        } else {
            ((self.cutoff - ct.clamp(-1.0, 1.0).acos()) * self.inv_transition).clamp(0.0, 1.0)
        }
    }
    /// A point light's sample, times the falloff towards the receiver.
    pub fn sample(&self, r: Vec3) -> Option<LightSample> {
        let mut ls = super::PointLight { position: self.position, intensity: self.intensity }.sample(r)?;
        let local = self.to_local.transform_vector3(-ls.wi);
        let f = self.falloff(local);
        if f == 0.0 {
            return None;
        }
        ls.value *= self.texture_at(local) * f;
        Some(ls)
    }
}

/// `type="spot"`.
pub fn load<'a>(b: &mut Builder<'a>, p: &Plugin<'a>) -> crate::Result<super::Emitter> {
    let intensity = crate::loader::emitters::nonnegative(p, "intensity", Spectrum::ONE)?;
    let cutoff = p.float_or("cutoff_angle", 20.0)?;
    let beam = p.float_or("beam_width", cutoff * 0.75)?;
    if !(cutoff > 0.0 && cutoff <= 180.0 && beam >= 0.0 && beam <= cutoff) {
        return Err(p.err(format!("need 0 <= beam_width <= cutoff_angle <= 180, got {beam} and {cutoff}")));
    }
    let tw = p.transform("to_world")?.unwrap_or(crate::math::DMat4::IDENTITY);
    let mut spot = SpotLight::new(tw.as_mat4(), intensity, cutoff, beam);
    if let Some(src) = p.texture("texture")? {
        if cutoff >= 90.0 {
            return Err(p.err("a textured spot needs cutoff_angle < 90 (its texture spans the cone's tangent plane)"));
        }
        spot.texture = Some(b.texture(src, false)?);
    }
    Ok(super::Emitter::Spot(spot))
}
