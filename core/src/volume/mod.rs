//! Volume textures: values over 3D space, for media's `sigma_t` and `albedo`.
//!
//! # Contract
//! - `eval(p)` is the value at world point `p` (zero outside a grid's box), never
//!   negative or NaN.
//! - `max()` bounds `eval` everywhere, per channel (the majorant of delta tracking).
//! - `bounds()` is the world-space box outside which the value is zero (None: all of
//!   space).

pub mod constvolume;
pub mod gridvolume;

use crate::math::{Spectrum, Vec3};
use std::sync::Arc;

#[derive(Debug, Clone)]
pub enum Volume {
    Constant(Spectrum),
    Grid(Arc<gridvolume::GridVolume>),
}

impl Volume {
    #[inline]
    pub fn eval(&self, p: Vec3) -> Spectrum {
        match self {
            Volume::Constant(c) => *c,
            Volume::Grid(g) => g.eval(p),
        }
    }
    pub fn max(&self) -> Spectrum {
        match self {
            Volume::Constant(c) => *c,
            Volume::Grid(g) => g.max,
        }
    }
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        match self {
            Volume::Constant(_) => None,
            Volume::Grid(g) => Some(g.bounds),
        }
    }
    /// Bytes this volume holds (for the bench).
    pub fn bytes(&self) -> usize {
        match self {
            Volume::Constant(_) => 0,
            Volume::Grid(g) => g.data.len() * std::mem::size_of::<f32>(),
        }
    }
}
