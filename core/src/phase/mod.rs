//! Phase functions: how light scatters at a point inside a medium.
//!
//! # Contract (every variant)
//! - `d` is the direction the light path travels along when it reaches the point
//!   (from the camera side), `wo` the scattered direction; both unit, world space.
//! - `eval(d, wo)` is the phase function's value, which is also the density (per solid
//!   angle) with which `sample` draws `wo`: every phase function here is sampled
//!   exactly, so a sample's weight is 1.
//! - Values integrate to 1 over the sphere; none is negative or NaN for unit inputs.

pub mod hg;
pub mod isotropic;
pub mod rayleigh;

use crate::math::{Vec2, Vec3};

#[derive(Debug, Clone, Copy)]
pub enum PhaseFunction {
    Isotropic,
    HenyeyGreenstein(hg::Hg),
    Rayleigh,
}

impl PhaseFunction {
    #[inline]
    pub fn eval(&self, d: Vec3, wo: Vec3) -> f32 {
        let cos = d.dot(wo).clamp(-1.0, 1.0);
        match self {
            PhaseFunction::Isotropic => isotropic::VALUE,
            PhaseFunction::HenyeyGreenstein(h) => h.eval(cos),
            PhaseFunction::Rayleigh => rayleigh::eval(cos),
        }
    }
    /// A scattered direction and its density.
    #[inline]
    pub fn sample(&self, d: Vec3, u: Vec2) -> (Vec3, f32) {
        let (local, pdf) = match self {
            PhaseFunction::Isotropic => return (crate::math::warp::square_to_uniform_sphere(u), isotropic::VALUE),
            PhaseFunction::HenyeyGreenstein(h) => h.sample_local(u),
            PhaseFunction::Rayleigh => rayleigh::sample_local(u),
        };
        (crate::math::Frame::from_normal(d).to_world(local).normalize(), pdf)
    }
}
