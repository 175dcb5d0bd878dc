//! kestrel-core: a physically based path tracer that reads Mitsuba 3 scene files.
//!
//! The data path is `load -> render_rect -> Block::merge -> Block::develop`; the farm
//! uses the same functions, split into work units.

// `!(x > 0.0)` is how this crate rejects NaN along with the out-of-range values.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod adaptive;
pub mod bsdf;
pub mod camera;
pub mod compare;
pub mod converge;
pub mod emitter;
pub mod error;
pub mod film;
pub mod guiding;
pub mod imageio;
pub mod integrator;
pub mod job;
pub mod loader;
pub mod math;
pub mod medium;
pub mod phase;
pub mod render;
pub mod resolver;
pub mod sampler;
pub mod scene;
pub mod shape;
pub mod spectrum;
pub mod texture;
pub mod volume;
pub mod xml;

pub use error::{Error, Result};
pub use loader::{load_file, load_str, LoadOptions};
pub use scene::Scene;
