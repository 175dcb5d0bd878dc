//! Sensors: `perspective`, `thinlens` and `orthographic`, with Mitsuba's framing. Camera space looks
//! down +z with +y up and +x towards the *left* of the image; `to_world` places it.

pub mod orthographic;
pub mod perspective;
pub mod thinlens;

use crate::math::{warp, Mat4, Vec2, Vec3};
use crate::shape::Ray;

#[derive(Debug, Clone)]
pub struct Camera {
    pub to_world: Mat4,
    /// tan(fov_x / 2) after the fov_axis conversion.
    pub tan_half_x: f32,
    /// Full-film aspect (width / height).
    pub aspect: f32,
    pub near_clip: f32,
    pub far_clip: f32,
    /// Thin lens: aperture radius (0 = pinhole) and focus distance.
    pub aperture_radius: f32,
    pub focus_distance: f32,
    /// Parallel rays along +z from the near plane; the film spans [-1, 1] in camera x
    /// (and [-1, 1] / aspect in y), so `to_world`'s scale sets the view's size.
    pub orthographic: bool,
    /// `perspective`'s principal point offset, in fractions of the film's width and
    /// height (Mitsuba's sign: +x moves the view to the right, +y down).
    pub principal_offset: Vec2,
}

/// Mitsuba's conversion of `fov` along `fov_axis` to the horizontal field of view (degrees).
pub fn fov_x_degrees(fov: f32, axis: &str, aspect: f32) -> Option<f32> {
    let to_x_from_y = |f: f32| (2.0 * ((f.to_radians() * 0.5).tan() * aspect).atan()).to_degrees();
    Some(match axis {
        "x" => fov,
        "y" => to_x_from_y(fov),
        "diagonal" => {
            let diagonal = 2.0 * (fov.to_radians() * 0.5).tan();
            let width = diagonal / (1.0 + 1.0 / (aspect * aspect)).sqrt();
            (2.0 * (width * 0.5).atan()).to_degrees()
        }
        "smaller" => {
            if aspect > 1.0 {
                to_x_from_y(fov)
            } else {
                fov
            }
        }
        "larger" => {
            if aspect > 1.0 {
                fov
            } else {
                to_x_from_y(fov)
            }
        }
        _ => return None,
    })
}

impl Camera {
    /// A primary ray through film position `film` in [0,1]^2 of the full film (x right, y down).
    pub fn sample_ray(&self, film: Vec2, aperture: Vec2) -> Ray {
        if self.orthographic {
            let local = Vec3::new(1.0 - 2.0 * film.x, (1.0 - 2.0 * film.y) / self.aspect, self.near_clip);
            let o = self.to_world.transform_point3(local);
            let dw = self.to_world.transform_vector3(Vec3::Z);
            let len = dw.length();
            return Ray { o, d: dw / len, tmin: 0.0, tmax: (self.far_clip - self.near_clip) * len };
        }
        let f = film + self.principal_offset;
        let near =
            Vec3::new((1.0 - 2.0 * f.x) * self.tan_half_x, (1.0 - 2.0 * f.y) * self.tan_half_x / self.aspect, 1.0);
        let (o_local, d_local) = if self.aperture_radius > 0.0 {
            let a = warp::square_to_uniform_disk_concentric(aperture) * self.aperture_radius;
            let ap = Vec3::new(a.x, a.y, 0.0);
            let focus = near * self.focus_distance;
            (ap, (focus - ap).normalize())
        } else {
            (Vec3::ZERO, near.normalize())
        };
        let inv_z = 1.0 / d_local.z;
        let o = self.to_world.transform_point3(o_local);
        let dw = self.to_world.transform_vector3(d_local);
        let len = dw.length();
        // Clip distances are along camera z; a scaled to_world rescales t too.
        Ray { o, d: dw / len, tmin: self.near_clip * inv_z * len, tmax: self.far_clip * inv_z * len }
    }
}
