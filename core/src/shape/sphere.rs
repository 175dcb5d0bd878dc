//! An analytic sphere, so that a sphere light is sampled by the solid angle it subtends.
//!
//! ```xml
//! <shape type="sphere">
//!     <point name="center" x="0" y="0" z="0"/>
//!     <float name="radius" value="1"/>
//!     <transform name="to_world"> ... </transform>   <!-- translation, rotation, uniform scale -->
//!     <boolean name="flip_normals" value="false"/>
//! </shape>
//! ```

use crate::math::{safe_sqrt, warp, Frame, Vec2, Vec3, PI};

#[derive(Debug, Clone)]
pub struct Sphere {
    pub center: Vec3,
    pub radius: f32,
    pub flip: bool,
    /// The rotation of `to_world` (columns: local x, y, z in world space): the uv
    /// parameterization turns with the sphere, as in Mitsuba.
    pub frame: glam::Mat3,
}

impl Sphere {
    /// Ray parameter of the nearest hit beyond `tmin` (computed in f64: spheres far from
    /// the origin or very small lose the root to cancellation in f32).
    pub fn intersect(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> f32 {
        let oc = (o - self.center).as_dvec3();
        let d = d.as_dvec3();
        let a = d.length_squared();
        let b = oc.dot(d);
        let r = self.radius as f64;
        // Hearn-Baker form of the discriminant: stable when the ray passes far from the centre.
        let l = oc - d * (b / a);
        let disc = r * r - l.length_squared();
        if disc < 0.0 {
            return f32::INFINITY;
        }
        let q = -b - b.signum() * (a * disc).sqrt();
        let (t0, t1) = if q == 0.0 { (0.0, 0.0) } else { (q / a, (oc.length_squared() - r * r) / q) };
        let (near, far) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
        for t in [near, far] {
            let t = t as f32;
            if t > tmin && t < tmax {
                return t;
            }
        }
        f32::INFINITY
    }

    pub fn normal_at(&self, p: Vec3) -> Vec3 {
        let n = (p - self.center).normalize_or(Vec3::Z);
        if self.flip {
            -n
        } else {
            n
        }
    }

    /// Mitsuba's sphere uv: (phi / 2pi, theta / pi) in the local frame, with dp/du and
    /// dp/dv (at the poles dp/dv is Mitsuba's stand-in, the frame's x axis).
    pub fn uv_at(&self, p: Vec3) -> (Vec2, Vec3, Vec3) {
        let l = self.frame.transpose() * ((p - self.center) / self.radius);
        let mut phi = l.y.atan2(l.x);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        let theta = l.z.clamp(-1.0, 1.0).acos();
        let dpdu = self.frame * Vec3::new(-l.y, l.x, 0.0) * (2.0 * PI * self.radius);
        let rd = (l.x * l.x + l.y * l.y).sqrt();
        let dpdv_local = if rd > 0.0 { Vec3::new(l.z * l.x / rd, l.z * l.y / rd, -rd) } else { Vec3::X };
        let dpdv = self.frame * dpdv_local * (PI * self.radius);
        (Vec2::new(phi / (2.0 * PI), theta / PI), dpdu, dpdv)
    }

    pub fn area(&self) -> f32 {
        4.0 * PI * self.radius * self.radius
    }

    /// Area of the uv cell [u0, u1] x [v0, v1] (phi = 2 pi u, theta = pi v).
    pub fn cell_area(&self, (u0, u1, v0, v1): (f32, f32, f32, f32)) -> f64 {
        let r2 = (self.radius as f64).powi(2);
        let cos = |v: f32| (std::f64::consts::PI * v as f64).cos();
        r2 * 2.0 * std::f64::consts::PI * (u1 - u0) as f64 * (cos(v0) - cos(v1))
    }

    /// A point uniform by area in a uv cell, from `u` in [0, 1)^2: its position, normal
    /// and uv.
    pub fn point_in_cell(&self, (u0, u1, v0, v1): (f32, f32, f32, f32), u: Vec2) -> (Vec3, Vec3, Vec2) {
        let uu = u0 + (u1 - u0) * u.x;
        let (c0, c1) = ((PI * v0).cos(), (PI * v1).cos());
        let cos_t = (c0 + (c1 - c0) * u.y).clamp(-1.0, 1.0);
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let (sp, cp) = (2.0 * PI * uu).sin_cos();
        let d = self.frame * Vec3::new(sin_t * cp, sin_t * sp, cos_t);
        let p = self.center + d * self.radius;
        let n = if self.flip { -d } else { d };
        (p, n, Vec2::new(uu, cos_t.acos() / PI))
    }

    /// The cone the sphere subtends from a point at squared distance `dist2` from its
    /// centre, as (sin^2 theta_max, 1 - cos theta_max), if the point is outside (by a
    /// margin; on or inside it is sampled by area). 1 - cos comes from the identity
    /// 1 - sqrt(1 - x) = x / (1 + sqrt(1 - x)), exact for tiny cones.
    fn cone_from(&self, dist2: f32) -> Option<(f32, f32)> {
        let r2 = self.radius * self.radius;
        if !(dist2 > r2 * (1.0 + 1e-4)) {
            return None;
        }
        let sin2_max = r2 / dist2;
        Some((sin2_max, sin2_max / (1.0 + (1.0 - sin2_max).sqrt())))
    }

    /// A point uniform by area (density 1 / area) and its normal.
    pub fn sample_area(&self, u: Vec2) -> (Vec3, Vec3) {
        let d = warp::square_to_uniform_sphere(u);
        (self.center + d * self.radius, if self.flip { -d } else { d })
    }

    /// Sample a point as seen from `r`: uniform in the subtended cone when outside,
    /// uniform by area when inside. Returns (point, normal, solid-angle pdf).
    pub fn sample_direction(&self, r: Vec3, u: Vec2) -> Option<(Vec3, Vec3, f32)> {
        let dc = self.center - r;
        let dist2 = dc.length_squared();
        if let Some((sin2_max, one_minus_cos_max)) = self.cone_from(dist2) {
            let dist = dist2.sqrt();
            // The cone's direction at angle theta from the axis (cos theta uniform in
            // [cos theta_max, 1]), from 1 - cos theta so that tiny cones keep it.
            let one_minus_cos = u.y * one_minus_cos_max;
            let cos_t = 1.0 - one_minus_cos;
            let sin2_t = one_minus_cos * (2.0 - one_minus_cos);
            // Where it meets the sphere, as the angle alpha at the centre between the
            // reference point and the hit (law of sines in the triangle they make with
            // the centre: beta = theta + alpha, sin beta = sin theta / sin theta_max):
            // no ray to intersect and no normalisation, and neither sine nor cosine of
            // alpha loses digits for tiny cones or at the cone's axis.
            let inv_sin_max = dist / self.radius;
            let cos_b = safe_sqrt(1.0 - sin2_t / sin2_max);
            let cos_a = sin2_t * inv_sin_max + cos_t * cos_b;
            let sin_a = safe_sqrt(sin2_t) * (cos_t * inv_sin_max - cos_b).max(0.0);
            let (s, c) = (2.0 * PI * u.x).sin_cos();
            let frame = Frame::from_normal(dc / dist);
            // The outward normal at the hit: back towards the reference point by cos
            // alpha, out to the side the direction leans to by sin alpha.
            let n = frame.to_world(Vec3::new(sin_a * c, sin_a * s, -cos_a));
            let p = self.center + n * self.radius;
            let pdf = 1.0 / (2.0 * PI * one_minus_cos_max);
            Some((p, if self.flip { -n } else { n }, pdf))
        } else {
            let (p, nn) = self.sample_area(u);
            let to = p - r;
            let d2 = to.length_squared();
            let cos = (to.normalize_or_zero().dot(nn)).abs();
            if cos <= 0.0 || d2 <= 0.0 {
                return None;
            }
            Some((p, nn, d2 / (cos * self.area())))
        }
    }

    pub fn pdf_direction(&self, r: Vec3, p: Vec3, n: Vec3) -> f32 {
        if let Some((_, one_minus_cos_max)) = self.cone_from((self.center - r).length_squared()) {
            1.0 / (2.0 * PI * one_minus_cos_max)
        } else {
            let to = p - r;
            let cos = to.normalize_or_zero().dot(n).abs();
            if cos <= 0.0 {
                return 0.0;
            }
            to.length_squared() / (cos * self.area())
        }
    }
}

/// `type="sphere"`.
pub fn load<'a>(
    _b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
) -> crate::Result<super::ShapeGeom> {
    let to_world = crate::loader::shapes::to_world(p)?;
    let flip = p.bool_or("flip_normals", false)?;
    let center = p.point("center")?.unwrap_or(Vec3::ZERO);
    let radius = p.float_or("radius", 1.0)?;
    if !(radius > 0.0) {
        return Err(p.err(format!("radius must be positive, got {radius}")));
    }
    let c = to_world.transform_point3(center.as_dvec3());
    let sx = to_world.x_axis.truncate().length();
    let sy = to_world.y_axis.truncate().length();
    let sz = to_world.z_axis.truncate().length();
    if (sx - sy).abs() > 1e-4 * sx || (sx - sz).abs() > 1e-4 * sx {
        return Err(p.err("to_world of a sphere may only scale uniformly"));
    }
    let m3 = glam::DMat3::from_mat4(to_world);
    // Orthogonal (a mirror included), so its transpose maps world to local.
    let frame = (m3 * (1.0 / sx)).as_mat3();
    Ok(super::ShapeGeom::Sphere(Sphere { center: c.as_vec3(), radius: (radius as f64 * sx) as f32, flip, frame }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cone sample's point is where the sampled direction meets the sphere: against
    /// that ray cast in f64, for cones from tiny to nearly a hemisphere, out to the limb.
    /// (The ray cast in f32 that this replaced lost tiny cones: 1 - cos_max rounded in
    /// f32 is 0 below a radius of ~2.4e-4 of the distance, and every sample went to the
    /// cap's centre.)
    #[test]
    fn cone_sample_lies_where_its_direction_meets_the_sphere() {
        let frame = glam::Mat3::IDENTITY;
        for (radius, dist) in [(1.0f32, 1.0003f32), (1.0, 1.01), (1.0, 1.5), (0.5, 4.0), (1e-3, 10.0), (1e-4, 1e3)] {
            for flip in [false, true] {
                let sphere = Sphere { center: Vec3::new(0.3, -0.2, 0.1), radius, flip, frame };
                let r = sphere.center + Vec3::new(0.48, -0.6, 0.64) * dist;
                for i in 0..64 {
                    for j in 0..64 {
                        let mut u = Vec2::new((i as f32 + 0.5) / 64.0, (j as f32 + 0.5) / 64.0);
                        if j == 63 {
                            u.y = 1.0 - f32::EPSILON / 2.0;
                        }
                        let (p, n, pdf) = sphere.sample_direction(r, u).expect("outside the sphere");
                        // The same cone direction, cast at the sphere in f64.
                        let dc = (sphere.center - r).as_dvec3();
                        let w = (sphere.center - r) / (sphere.center - r).length();
                        let sin2_max = (radius as f64 / dc.length()).powi(2);
                        let one_minus = u.y as f64 * sin2_max / (1.0 + (1.0 - sin2_max).sqrt());
                        let sin_t = (one_minus * (2.0 - one_minus)).sqrt();
                        let phi = std::f64::consts::TAU * u.x as f64;
                        let local = glam::DVec3::new(sin_t * phi.cos(), sin_t * phi.sin(), 1.0 - one_minus);
                        let f = Frame::from_normal(w);
                        let d = (f.s.as_dvec3() * local.x + f.t.as_dvec3() * local.y + f.n.as_dvec3() * local.z)
                            .normalize();
                        let b = dc.dot(d);
                        let l2 = (dc - d * b).length_squared();
                        let t = b - (radius as f64 * radius as f64 - l2).max(0.0).sqrt();
                        let want = r.as_dvec3() + d * t;
                        let err = (p.as_dvec3() - want).length() / radius as f64;
                        // The limb is ill-conditioned for either construction, and an f32
                        // direction is good to a few 1e-8 radians, times the distance.
                        let tol = if j == 63 { 2e-2 } else { 2e-4 } + 4.0 * (f32::EPSILON * dist / radius) as f64;
                        assert!(err < tol, "r {radius} d {dist} u {u}: {p} against {want}, off {err:e} radii");
                        let outward = (p - sphere.center) / radius;
                        let want_n = if flip { -outward } else { outward };
                        // p's own rounding, against the radius, bounds the reference normal.
                        let tol_n = 1e-5 + 8.0 * f32::EPSILON * (p.abs().max_element() / radius);
                        assert!(
                            (n - want_n).length() < tol_n && (n.length() - 1.0).abs() < 1e-6,
                            "{n} against {want_n}"
                        );
                        assert_eq!(pdf, sphere.pdf_direction(r, p, n));
                    }
                }
            }
        }
    }
}
