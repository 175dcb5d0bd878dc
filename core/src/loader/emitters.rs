//! The emitter family: XML type name to constructor. Each constructor lives in its
//! plugin's file under `crate::emitter`.

use super::{Builder, Registry};
use crate::emitter::*;
use crate::error::Result;
use crate::math::Spectrum;
use crate::xml::props::Plugin;

/// An emitter's constructor: an area emitter is built for the shape it is attached
/// to; every other kind stands alone.
#[derive(Clone, Copy)]
pub enum EmitterCtor {
    Area(for<'a, 'b, 'c> fn(&'b mut Builder<'a>, &'c Plugin<'a>, u32) -> Result<Emitter>),
    Standalone(for<'a, 'b, 'c> fn(&'b mut Builder<'a>, &'c Plugin<'a>) -> Result<Emitter>),
    /// Attached to a shape, but no light kestrel's integrators can see: checked only.
    Unseen(for<'a, 'b, 'c> fn(&'b mut Builder<'a>, &'c Plugin<'a>) -> Result<()>),
}

pub static EMITTERS: Registry<EmitterCtor> = Registry {
    family: "emitter",
    entries: &[
        ("area", EmitterCtor::Area(area::load)),
        ("point", EmitterCtor::Standalone(point::load)),
        ("spot", EmitterCtor::Standalone(spot::load)),
        ("directional", EmitterCtor::Standalone(directional::load)),
        ("constant", EmitterCtor::Standalone(constant::load)),
        ("envmap", EmitterCtor::Standalone(envmap::load)),
        ("projector", EmitterCtor::Standalone(projector::load)),
        ("directionalarea", EmitterCtor::Unseen(directionalarea::load)),
    ],
};

/// Build the emitter `p` describes, attached to shape `shape` if any (None: an emitter
/// that adds no light kestrel can see).
pub fn build<'a>(b: &mut Builder<'a>, p: &Plugin<'a>, shape: Option<u32>) -> Result<Option<Emitter>> {
    match (EMITTERS.lookup(p)?, shape) {
        (EmitterCtor::Area(f), Some(s)) => f(b, p, s).map(Some),
        (EmitterCtor::Unseen(f), Some(_)) => f(b, p).map(|()| None),
        (EmitterCtor::Area(_) | EmitterCtor::Unseen(_), None) => {
            Err(p.err("an area emitter must be placed inside a <shape>"))
        }
        (EmitterCtor::Standalone(f), None) => f(b, p).map(Some),
        (EmitterCtor::Standalone(_), Some(_)) => {
            Err(p.err("only area emitters (area, directionalarea) can be attached to a shape"))
        }
    }
}

/// A colour property that must not be negative (radiance, intensity, irradiance).
pub fn nonnegative(p: &Plugin, name: &str, default: Spectrum) -> Result<Spectrum> {
    let s = p.color(name)?.unwrap_or(default);
    if s.min_element() < 0.0 {
        return Err(p.err(format!("'{name}' must not be negative")));
    }
    Ok(s)
}
