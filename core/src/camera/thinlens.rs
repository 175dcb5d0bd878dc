//! A camera with a thin lens: depth of field.
//!
//! ```xml
//! <sensor type="thinlens">
//!     <float name="aperture_radius" value="0.1"/>   <!-- required -->
//!     <float name="focus_distance" value="5"/>      <!-- default far_clip -->
//!     ... every parameter of perspective ...
//! </sensor>
//! ```

use super::Camera;
use crate::loader::Builder;
use crate::scene::FilmSpec;
use crate::xml::props::Plugin;
use crate::Result;

/// `type="thinlens"`.
pub fn load<'a>(_b: &mut Builder<'a>, p: &Plugin<'a>, film: &FilmSpec) -> Result<Camera> {
    let mut camera = super::perspective::projective(p, film)?;
    let a = p.float("aperture_radius")?.ok_or_else(|| p.err("thinlens needs 'aperture_radius'"))?;
    if !(a >= 0.0) {
        return Err(p.err(format!("aperture_radius must be >= 0, got {a}")));
    }
    camera.aperture_radius = a;
    camera.focus_distance = super::perspective::focus_distance(p, &camera)?;
    Ok(camera)
}
