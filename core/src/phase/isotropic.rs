//! Isotropic scattering: every direction equally likely.
//!
//! ```xml
//! <phase type="isotropic"/>
//! ```

/// 1 / (4 pi).
pub const VALUE: f32 = 0.25 * std::f32::consts::FRAC_1_PI;

/// `type="isotropic"`.
pub fn load(p: &crate::xml::props::Plugin) -> crate::Result<super::PhaseFunction> {
    let _ = p;
    Ok(super::PhaseFunction::Isotropic)
}
