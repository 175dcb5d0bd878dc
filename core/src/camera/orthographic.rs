//! A camera with parallel rays.
//!
//! ```xml
//! <sensor type="orthographic">
//!     <transform name="to_world">
//!         <scale x="2" y="2"/>       <!-- the view spans 2 x 2 / aspect before scaling -->
//!         <lookat origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/>
//!     </transform>
//!     <float name="near_clip" value="0.01"/>
//!     <float name="far_clip" value="10000"/>
//!     <film .../> <sampler .../>
//! </sensor>
//! ```
//! As in Mitsuba, rays start on the near plane and run along the camera's +z;
//! `focus_distance` is read and has no effect.

use super::Camera;
use crate::loader::sensors::{check_camera_to_world, clip_range};
use crate::loader::Builder;
use crate::scene::FilmSpec;
use crate::xml::props::Plugin;
use crate::Result;

/// `type="orthographic"`.
pub fn load<'a>(_b: &mut Builder<'a>, p: &Plugin<'a>, film: &FilmSpec) -> Result<Camera> {
    let (near_clip, far_clip) = clip_range(p)?;
    let to_world = crate::loader::shapes::to_world(p)?;
    check_camera_to_world(p, &to_world)?;
    let camera = Camera {
        to_world: to_world.as_mat4(),
        tan_half_x: 0.0,
        aspect: film.width as f32 / film.height as f32,
        near_clip,
        far_clip,
        aperture_radius: 0.0,
        focus_distance: 1.0,
        orthographic: true,
        principal_offset: crate::math::Vec2::ZERO,
    };
    super::perspective::focus_distance(p, &camera)?;
    Ok(camera)
}
