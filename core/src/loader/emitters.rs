//! The emitter family: XML type name to constructor. Each constructor lives in its
//! plugin's file under `crate::emitter`.

use super::{Builder, Registry};
use crate::emitter::*;
use crate::error::Result;
use crate::math::Spectrum;
use crate::xml::props::Plugin;

/// Reads the plugin's properties into an [`Emitter`]; `shape` is the index of the shape
/// it is attached to (only `area` emitters are).
pub type EmitterCtor = for<'a, 'b, 'c> fn(&'b mut Builder<'a>, &'c Plugin<'a>, Option<u32>) -> Result<Emitter>;

pub static EMITTERS: Registry<EmitterCtor> = Registry {
    family: "emitter",
    entries: &[
        ("area", area::load),
        ("point", point::load),
        ("spot", spot::load),
        ("directional", directional::load),
        ("constant", constant::load),
        ("envmap", envmap::load),
    ],
};

/// A colour property that must not be negative (radiance, intensity, irradiance).
pub fn nonnegative(p: &Plugin, name: &str, default: Spectrum) -> Result<Spectrum> {
    let s = p.color(name)?.unwrap_or(default);
    if s.min_element() < 0.0 {
        return Err(p.err(format!("'{name}' must not be negative")));
    }
    Ok(s)
}

/// Emitters other than `area` stand alone.
pub fn standalone(p: &Plugin, shape: Option<u32>) -> Result<()> {
    match shape {
        Some(_) => Err(p.err("only type=\"area\" emitters can be attached to a shape")),
        None => Ok(()),
    }
}
