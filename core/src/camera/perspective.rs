//! The pinhole camera.
//!
//! ```xml
//! <sensor type="perspective">
//!     <float name="fov" value="45"/>              <!-- degrees, or focal_length -->
//!     <string name="focal_length" value="50mm"/>  <!-- 35 mm equivalent; default 50mm -->
//!     <string name="fov_axis" value="x"/>         <!-- x, y, diagonal, smaller, larger -->
//!     <float name="near_clip" value="0.01"/>
//!     <float name="far_clip" value="10000"/>
//!     <float name="focus_distance" value="..."/>  <!-- read, as Mitsuba does; no effect -->
//!     <float name="principal_point_offset_x" value="0"/>  <!-- fractions of the film -->
//!     <float name="principal_point_offset_y" value="0"/>
//!     <transform name="to_world"> ... </transform>
//!     <film .../> <sampler .../>
//! </sensor>
//! ```

use super::{fov_x_degrees, Camera};
use crate::loader::sensors::{check_camera_to_world, clip_range};
use crate::loader::Builder;
use crate::scene::FilmSpec;
use crate::xml::props::Plugin;
use crate::Result;

/// The horizontal field of view in degrees from `fov` + `fov_axis` or `focal_length`.
pub fn fov_x(p: &Plugin, aspect: f32) -> Result<f32> {
    let fov = p.float("fov")?;
    let focal = p.string("focal_length")?;
    let axis = p.string_or("fov_axis", "x")?;
    match (fov, focal) {
        (Some(_), Some(_)) => Err(p.err("give either 'fov' or 'focal_length', not both")),
        (Some(f), None) => {
            if !(f > 0.0 && f < 180.0) {
                return Err(p.err(format!("fov must be in (0, 180) degrees, got {f}")));
            }
            fov_x_degrees(f, axis, aspect)
                .ok_or_else(|| p.err(format!("unknown fov_axis '{axis}' (x, y, diagonal, smaller, larger)")))
        }
        (None, f) => {
            let s = f.map(|(s, _)| s).unwrap_or("50mm");
            let mm: f32 = s
                .trim()
                .trim_end_matches("mm")
                .trim()
                .parse()
                .map_err(|_| p.err(format!("focal_length '{s}' is not like '50mm'")))?;
            if !(mm > 0.0) {
                return Err(p.err("focal_length must be positive"));
            }
            let fov = (2.0 * ((36.0f32 * 36.0 + 24.0 * 24.0).sqrt() / (2.0 * mm)).atan()).to_degrees();
            Ok(fov_x_degrees(fov, "diagonal", aspect).unwrap())
        }
    }
}

/// The parameters every projective camera reads; the lens is added by `thinlens`.
pub fn projective(p: &Plugin, film: &FilmSpec) -> Result<Camera> {
    let aspect = film.width as f32 / film.height as f32;
    let fov_x = fov_x(p, aspect)?;
    let (near_clip, far_clip) = clip_range(p)?;
    let to_world = crate::loader::shapes::to_world(p)?;
    check_camera_to_world(p, &to_world)?;
    Ok(Camera {
        to_world: to_world.as_mat4(),
        tan_half_x: (fov_x.to_radians() * 0.5).tan(),
        aspect,
        near_clip,
        far_clip,
        aperture_radius: 0.0,
        focus_distance: 1.0,
        orthographic: false,
        principal_offset: crate::math::Vec2::ZERO,
    })
}

/// `focus_distance`, Mitsuba's default: `far_clip`.
pub fn focus_distance(p: &Plugin, camera: &Camera) -> Result<f32> {
    let f = p.float_or("focus_distance", camera.far_clip)?;
    if !(f > 0.0) {
        return Err(p.err(format!("focus_distance must be positive, got {f}")));
    }
    Ok(f)
}

/// `type="perspective"`.
pub fn load<'a>(_b: &mut Builder<'a>, p: &Plugin<'a>, film: &FilmSpec) -> Result<Camera> {
    let mut camera = projective(p, film)?;
    focus_distance(p, &camera)?;
    let offset = crate::math::Vec2::new(
        p.float_or("principal_point_offset_x", 0.0)?,
        p.float_or("principal_point_offset_y", 0.0)?,
    );
    if !offset.is_finite() {
        return Err(p.err("the principal point offset must be finite"));
    }
    camera.principal_offset = offset;
    Ok(camera)
}
