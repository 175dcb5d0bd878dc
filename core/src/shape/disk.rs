//! The unit disk in the z = 0 plane, normal +z, mapped by `to_world`.
//!
//! ```xml
//! <shape type="disk">
//!     <transform name="to_world"> ... </transform>
//!     <boolean name="flip_normals" value="false"/>
//! </shape>
//! ```

use crate::math::{warp, Mat4, Vec2, Vec3, PI};

#[derive(Debug, Clone)]
pub struct Disk {
    pub to_world: Mat4,
    pub to_local: Mat4,
    pub normal: Vec3,
    pub area: f32,
}

impl Disk {
    pub fn new(m: Mat4, flip: bool) -> Self {
        let to_local = m.inverse();
        let n = to_local.transpose().transform_vector3(Vec3::Z).normalize();
        let dx = m.transform_vector3(Vec3::X);
        let dy = m.transform_vector3(Vec3::Y);
        Disk { to_world: m, to_local, normal: if flip { -n } else { n }, area: PI * dx.cross(dy).length() }
    }

    pub fn intersect(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> f32 {
        let lo = self.to_local.transform_point3(o);
        let ld = self.to_local.transform_vector3(d);
        if ld.z == 0.0 {
            return f32::INFINITY;
        }
        let t = -lo.z / ld.z;
        if !(t > tmin && t < tmax) {
            return f32::INFINITY;
        }
        let p = lo + ld * t;
        if p.x * p.x + p.y * p.y <= 1.0 {
            t
        } else {
            f32::INFINITY
        }
    }

    /// Mitsuba's disk uv: (r, phi / 2pi), with dp/du and dp/dv.
    pub fn uv_at(&self, p: Vec3) -> (Vec2, Vec3, Vec3) {
        let l = self.to_local.transform_point3(p);
        let r = (l.x * l.x + l.y * l.y).sqrt();
        let mut phi = l.y.atan2(l.x);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        let radial = Vec3::new(l.x, l.y, 0.0).normalize_or(Vec3::X);
        let dpdu = self.to_world.transform_vector3(radial);
        let dpdv = self.to_world.transform_vector3(Vec3::new(-radial.y, radial.x, 0.0) * (2.0 * PI * r));
        (Vec2::new(r, phi / (2.0 * PI)), dpdu, dpdv)
    }

    /// Area of the uv cell [u0, u1] x [v0, v1] (r = u, phi = 2 pi v).
    pub fn cell_area(&self, (u0, u1, v0, v1): (f32, f32, f32, f32)) -> f64 {
        let scale = self.area as f64 / std::f64::consts::PI;
        scale * std::f64::consts::PI * (v1 - v0) as f64 * ((u1 as f64).powi(2) - (u0 as f64).powi(2))
    }

    /// A point uniform by area in a uv cell: its position, normal and uv.
    pub fn point_in_cell(&self, (u0, u1, v0, v1): (f32, f32, f32, f32), u: Vec2) -> (Vec3, Vec3, Vec2) {
        let r = (u0 * u0 + (u1 * u1 - u0 * u0) * u.x).max(0.0).sqrt();
        let v = v0 + (v1 - v0) * u.y;
        let (s, c) = (2.0 * PI * v).sin_cos();
        (self.to_world.transform_point3(Vec3::new(r * c, r * s, 0.0)), self.normal, Vec2::new(r, v))
    }

    pub fn sample_position(&self, u: Vec2) -> Vec3 {
        let q = warp::square_to_uniform_disk_concentric(u);
        self.to_world.transform_point3(Vec3::new(q.x, q.y, 0.0))
    }
}

/// `type="disk"`.
pub fn load<'a>(
    _b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
) -> crate::Result<super::ShapeGeom> {
    let tw = crate::loader::shapes::to_world(p)?;
    let d = Disk::new(tw.as_mat4(), p.bool_or("flip_normals", false)?);
    if !(d.area > 0.0) || !d.normal.is_finite() {
        return Err(p.err("to_world collapses the disk (zero area or not finite)"));
    }
    Ok(super::ShapeGeom::Disk(d))
}
