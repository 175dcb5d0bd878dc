//! Mitsuba's `directionalarea`: an area light that emits only along its surface's
//! normal.
//!
//! ```xml
//! <shape type="rectangle">
//!     <emitter type="directionalarea">
//!         <rgb name="radiance" value="1"/>   <!-- a colour or a texture -->
//!     </emitter>
//! </shape>
//! ```
//! No ray from the camera or a surface meets it at exactly its one direction, and
//! Mitsuba's emitter is never connected to a surface point either (its `eval` and
//! `sample_direction` are zero): only particle tracers see it. kestrel's integrators
//! trace from the camera, so, as in Mitsuba's `path` and `direct`, it adds no light;
//! the file loads, its parameters are checked, and its shape gets the black default
//! BSDF of an emitter's shape.

/// `type="directionalarea"`: checks the parameters; there is nothing to build.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<()> {
    if p.transform("to_world")?.is_some() {
        return Err(p.err("an area light inherits its shape's to_world and takes none itself (as in Mitsuba)"));
    }
    let radiance = b.texture_param(p, "radiance", 1.0, false)?;
    if let crate::texture::Texture::Constant(c) = radiance {
        if !(c.min_element() >= 0.0) {
            return Err(p.err("'radiance' must not be negative"));
        }
    }
    tracing::warn!(
        at = %p.loc(),
        "a directionalarea emitter adds no light here: it emits only along its normal, which only a particle \
         tracer finds (as in Mitsuba's path and direct integrators)"
    );
    Ok(())
}
