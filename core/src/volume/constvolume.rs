//! A volume with one value everywhere.
//!
//! ```xml
//! <volume type="constvolume" name="albedo">
//!     <rgb name="value" value="0.9, 0.8, 0.7"/>   <!-- or a float; default 1 -->
//! </volume>
//! ```

/// `type="constvolume"`.
pub fn load(p: &crate::xml::props::Plugin) -> crate::Result<super::Volume> {
    let value = p.color("value")?.unwrap_or(crate::math::Spectrum::ONE);
    if !(value.min_element() >= 0.0) || !value.is_finite() {
        return Err(p.err(format!("'value' must be finite and not negative, got {value}")));
    }
    Ok(super::Volume::Constant(value))
}
