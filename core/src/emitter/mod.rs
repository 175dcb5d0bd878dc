//! Light sources.
//!
//! # Contract
//! - `sample(geom, r, u)` picks a point (or direction) on the light as seen from the
//!   receiver at `r` and returns a [`LightSample`]: `value` is the radiance arriving
//!   at `r` along `wi` (for a delta light, intensity / distance^2), `pdf` its
//!   solid-angle density (1 for delta lights, flagged `delta`). `None` or a zero
//!   `value` means this sample carries no light (e.g. the back of an area light).
//! - `pdf_hit` is the solid-angle density with which `sample` would have produced the
//!   point a ray hit, so that BSDF sampling can be weighted against light sampling.

pub mod area;
pub mod constant;
pub mod directional;
pub mod directionalarea;
pub mod emission_pieces;
pub mod envmap;
pub mod point;
pub mod projector;
pub mod selection;
pub mod spot;

use crate::math::{Spectrum, Vec2, Vec3};
use crate::shape::{Geometry, Hit};
pub use area::AreaLight;
pub use constant::ConstantLight;
pub use directional::DirectionalLight;
pub use envmap::Envmap;
pub use point::PointLight;
pub use projector::Projector;
pub use selection::LightPicker;
pub use spot::SpotLight;

#[derive(Debug, Clone, Copy)]
pub struct LightSample {
    /// Point on the light; for infinite lights a direction-only sample (`dist` infinite).
    pub p: Vec3,
    /// Surface normal at `p` for area lights (shadow rays are offset off it).
    pub n: Option<Vec3>,
    /// Unit direction from the receiver towards the light.
    pub wi: Vec3,
    pub dist: f32,
    pub value: Spectrum,
    pub pdf: f32,
    pub delta: bool,
}

#[derive(Debug, Clone)]
pub enum Emitter {
    Area(AreaLight),
    Point(PointLight),
    Spot(SpotLight),
    Directional(DirectionalLight),
    Constant(ConstantLight),
    Envmap(Box<Envmap>),
    Projector(Box<Projector>),
}

impl Emitter {
    pub fn sample(&self, geom: &Geometry, r: Vec3, u: Vec2) -> Option<LightSample> {
        match self {
            Emitter::Area(a) => a.sample(geom, r, u),
            Emitter::Point(p) => p.sample(r),
            Emitter::Spot(p) => p.sample(r),
            Emitter::Directional(d) => d.sample(),
            Emitter::Constant(c) => c.sample(u),
            Emitter::Envmap(e) => e.sample(u),
            Emitter::Projector(p) => p.sample(r),
        }
    }
    /// Radiance leaving a hit point of this (area) light towards `toward` (unit, world).
    pub fn eval_hit(&self, geom: &Geometry, hit: &Hit, toward: Vec3) -> Spectrum {
        match self {
            Emitter::Area(a) => a.eval(geom, hit, toward),
            _ => Spectrum::ZERO,
        }
    }
    pub fn pdf_hit(&self, geom: &Geometry, r: Vec3, hit: &Hit) -> f32 {
        match self {
            Emitter::Area(a) => a.pdf(geom, r, hit),
            _ => 0.0,
        }
    }
    /// Radiance arriving from direction `d` (unit, world) for environment lights.
    pub fn eval_env(&self, d: Vec3) -> Spectrum {
        match self {
            Emitter::Constant(c) => c.eval(d),
            Emitter::Envmap(e) => e.eval(d),
            _ => Spectrum::ZERO,
        }
    }
    pub fn pdf_env(&self, d: Vec3) -> f32 {
        match self {
            Emitter::Constant(c) => c.pdf(d),
            Emitter::Envmap(e) => e.pdf(d),
            _ => 0.0,
        }
    }
    /// [`Self::eval_env`] and [`Self::pdf_env`] together, the same values: an envmap
    /// maps the direction to its texels once for both.
    pub fn eval_and_pdf_env(&self, d: Vec3) -> (Spectrum, f32) {
        match self {
            Emitter::Envmap(e) => e.eval_and_pdf(d),
            _ => (self.eval_env(d), self.pdf_env(d)),
        }
    }
    pub fn is_delta(&self) -> bool {
        matches!(self, Emitter::Point(_) | Emitter::Spot(_) | Emitter::Directional(_) | Emitter::Projector(_))
    }
    pub fn is_environment(&self) -> bool {
        matches!(self, Emitter::Constant(_) | Emitter::Envmap(_))
    }
}
