//! An open cylinder (no caps), analytic, as Mitsuba's `cylinder`.
//!
//! ```xml
//! <shape type="cylinder">
//!     <point name="p0" x="0" y="0" z="0"/>    <!-- centre of one end; default origin -->
//!     <point name="p1" x="0" y="0" z="1"/>    <!-- centre of the other; default (0, 0, 1) -->
//!     <float name="radius" value="1"/>
//!     <boolean name="flip_normals" value="false"/>   <!-- default: normals point outwards -->
//!     <transform name="to_world"> ... </transform>
//! </shape>
//! ```
//! Local space is the unit cylinder x^2 + y^2 = 1, 0 <= z <= 1, placed by
//! `to_world * translate(p0) * frame(p1 - p0) * scale(radius, radius, length)` with
//! Mitsuba's frame about the axis, so uv = (phi / 2pi, z) lines up with Mitsuba's.
//! As an area light it is sampled uniformly by area.

use crate::math::{Frame, Mat4, Vec2, Vec3, PI};

#[derive(Debug, Clone)]
pub struct Cylinder {
    pub to_world: Mat4,
    pub to_local: Mat4,
    pub flip: bool,
    pub area: f32,
}

impl Cylinder {
    /// Ray parameter of the nearest hit in (tmin, tmax), in f64 like the sphere.
    pub fn intersect(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> f32 {
        let m = self.to_local.as_dmat4();
        let o = m.transform_point3(o.as_dvec3());
        let d = m.transform_vector3(d.as_dvec3());
        let a = d.x * d.x + d.y * d.y;
        if a == 0.0 {
            return f32::INFINITY;
        }
        let b = o.x * d.x + o.y * d.y;
        let c = o.x * o.x + o.y * o.y - 1.0;
        let disc = b * b - a * c;
        if disc < 0.0 {
            return f32::INFINITY;
        }
        let q = -b - b.signum() * disc.sqrt();
        let (t0, t1) = if q == 0.0 { (0.0, 0.0) } else { (q / a, c / q) };
        let (near, far) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
        for t in [near, far] {
            let z = o.z + d.z * t;
            let tf = t as f32;
            if tf > tmin && tf < tmax && (0.0..=1.0).contains(&z) {
                return tf;
            }
        }
        f32::INFINITY
    }

    /// The point on the surface nearest `p` (cancels the error of o + t d), its normal,
    /// uv, dp/du and dp/dv.
    pub fn surface_at(&self, p: Vec3) -> (Vec3, Vec3, Vec2, Vec3, Vec3) {
        let l = self.to_local.transform_point3(p);
        let radial = Vec2::new(l.x, l.y).normalize_or(Vec2::X);
        let local = Vec3::new(radial.x, radial.y, l.z.clamp(0.0, 1.0));
        let p = self.to_world.transform_point3(local);
        let n = self.normal_local(radial);
        let mut phi = radial.y.atan2(radial.x);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        let dpdu = self.to_world.transform_vector3(Vec3::new(-radial.y, radial.x, 0.0)) * (2.0 * PI);
        let dpdv = self.to_world.transform_vector3(Vec3::Z);
        (p, n, Vec2::new(phi / (2.0 * PI), local.z), dpdu, dpdv)
    }

    fn normal_local(&self, radial: Vec2) -> Vec3 {
        let n = self.to_local.transpose().transform_vector3(Vec3::new(radial.x, radial.y, 0.0)).normalize_or(Vec3::Z);
        if self.flip {
            -n
        } else {
            n
        }
    }

    /// Area of the uv cell [u0, u1] x [v0, v1] (phi = 2 pi u, z = v): uniform, as the
    /// sampling by area below takes it.
    pub fn cell_area(&self, (u0, u1, v0, v1): (f32, f32, f32, f32)) -> f64 {
        self.area as f64 * (u1 - u0) as f64 * (v1 - v0) as f64
    }

    /// A point uniform by area in a uv cell: its position, normal and uv.
    pub fn point_in_cell(&self, (u0, u1, v0, v1): (f32, f32, f32, f32), u: Vec2) -> (Vec3, Vec3, Vec2) {
        let uv = Vec2::new(u0 + (u1 - u0) * u.x, v0 + (v1 - v0) * u.y);
        let (s, c) = (2.0 * PI * uv.x).sin_cos();
        (self.to_world.transform_point3(Vec3::new(c, s, uv.y)), self.normal_local(Vec2::new(c, s)), uv)
    }

    /// A point uniform by area, and its normal.
    pub fn sample_position(&self, u: Vec2) -> (Vec3, Vec3) {
        let (s, c) = (2.0 * PI * u.y).sin_cos();
        let p = self.to_world.transform_point3(Vec3::new(c, s, u.x));
        (p, self.normal_local(Vec2::new(c, s)))
    }

    /// Corners of the local bounding box in world space.
    pub fn corners(&self) -> [Vec3; 8] {
        let mut out = [Vec3::ZERO; 8];
        for (i, o) in out.iter_mut().enumerate() {
            let l =
                Vec3::new(if i & 1 == 0 { -1.0 } else { 1.0 }, if i & 2 == 0 { -1.0 } else { 1.0 }, (i >> 2) as f32);
            *o = self.to_world.transform_point3(l);
        }
        out
    }
}

/// `type="cylinder"`.
pub fn load<'a>(
    _b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
) -> crate::Result<super::ShapeGeom> {
    let p0 = p.point("p0")?.unwrap_or(Vec3::ZERO);
    let p1 = p.point("p1")?.unwrap_or(Vec3::Z);
    let radius = p.float_or("radius", 1.0)?;
    if !(radius > 0.0) {
        return Err(p.err(format!("radius must be positive, got {radius}")));
    }
    let axis = p1 - p0;
    let length = axis.length();
    if !(length > 0.0) || !length.is_finite() {
        return Err(p.err("p0 and p1 must be distinct"));
    }
    let f = Frame::from_normal(axis / length);
    let local = glam::DMat4::from_cols(
        (f.s * radius).as_dvec3().extend(0.0),
        (f.t * radius).as_dvec3().extend(0.0),
        (f.n * length).as_dvec3().extend(0.0),
        p0.as_dvec3().extend(1.0),
    );
    let to_world = crate::loader::shapes::to_world(p)? * local;
    let m3 = glam::DMat3::from_mat4(to_world);
    if !(m3.determinant().abs() > 0.0) || !to_world.is_finite() {
        return Err(p.err("to_world collapses the cylinder"));
    }
    // Sampling by area needs a circular cross-section at right angles to the axis.
    let (x, y, z) = (m3.x_axis, m3.y_axis, m3.z_axis);
    let r_world = x.length();
    let len_world = z.length();
    let tol = 1e-4 * r_world.max(len_world);
    if (y.length() - r_world).abs() > 1e-4 * r_world
        || x.dot(y).abs() > tol * r_world
        || x.dot(z).abs() > tol * len_world
        || y.dot(z).abs() > tol * len_world
    {
        return Err(
            p.err("to_world may rotate, translate and scale a cylinder, but not shear it or squash its cross-section")
        );
    }
    let area = (2.0 * std::f64::consts::PI * r_world * len_world) as f32;
    Ok(super::ShapeGeom::Cylinder(Cylinder {
        to_world: to_world.as_mat4(),
        to_local: to_world.inverse().as_mat4(),
        flip: p.bool_or("flip_normals", false)?,
        area,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> Cylinder {
        // Radius 0.5 around the y axis, from y = 1 to y = 3.
        let m = glam::Mat4::from_cols(
            glam::Vec4::new(0.5, 0.0, 0.0, 0.0),
            glam::Vec4::new(0.0, 0.0, -0.5, 0.0),
            glam::Vec4::new(0.0, 2.0, 0.0, 0.0),
            glam::Vec4::new(0.0, 1.0, 0.0, 1.0),
        );
        Cylinder { to_world: m, to_local: m.inverse(), flip: false, area: 2.0 * PI }
    }

    #[test]
    fn hits_lie_on_the_surface_where_the_closed_form_says() {
        let c = unit();
        for x in [-0.49f32, -0.3, 0.0, 0.2, 0.45] {
            let t = c.intersect(Vec3::new(x, 2.0, 5.0), Vec3::new(0.0, 0.0, -1.0), 0.0, f32::INFINITY);
            let want = 5.0 - (0.25 - x * x).sqrt();
            assert!((t - want).abs() < 1e-5, "x {x}: t {t} vs {want}");
            let (p, n, uv, _, _) = c.surface_at(Vec3::new(x, 2.0, 5.0 - t));
            assert!((Vec2::new(p.x, p.z).length() - 0.5).abs() < 1e-6 && (n.y).abs() < 1e-6 && n.z > 0.0);
            assert!((uv.y - 0.5).abs() < 1e-6, "v runs along the axis");
        }
        // Past the radius, past the ends, or along the axis: no hit; from inside: the wall.
        assert!(c.intersect(Vec3::new(0.51, 2.0, 5.0), Vec3::new(0.0, 0.0, -1.0), 0.0, 1e9).is_infinite());
        assert!(c.intersect(Vec3::new(0.0, 3.1, 5.0), Vec3::new(0.0, 0.0, -1.0), 0.0, 1e9).is_infinite());
        assert!(c.intersect(Vec3::new(0.0, 9.0, 0.0), Vec3::new(0.0, -1.0, 0.0), 0.0, 1e9).is_infinite());
        let t = c.intersect(Vec3::new(0.0, 2.0, 0.0), Vec3::new(1.0, 0.0, 0.0), 0.0, 1e9);
        assert!((t - 0.5).abs() < 1e-6);
    }

    #[test]
    fn samples_are_uniform_on_the_surface() {
        let c = unit();
        let (mut mean_y, n) = (0.0f64, 4096);
        for i in 0..n {
            let u = Vec2::new((i as f32 + 0.5) / n as f32, (i as f32 * 0.618_034).fract());
            let (p, nrm) = c.sample_position(u);
            assert!(
                (Vec2::new(p.x, p.z).length() - 0.5).abs() < 1e-5
                    && (Vec2::new(nrm.x, nrm.z).length() - 1.0).abs() < 1e-5
            );
            mean_y += p.y as f64 / n as f64;
        }
        assert!((mean_y - 2.0).abs() < 1e-3, "{mean_y}");
    }
}
