//! A medium with the same extinction everywhere.
//!
//! ```xml
//! <medium type="homogeneous" id="fog">
//!     <rgb name="sigma_t" value="1"/>       <!-- extinction per unit length; a float,
//!                                                colour or constvolume; default 1 -->
//!     <rgb name="albedo" value="0.75"/>     <!-- a float, colour or any <volume> -->
//!     <float name="scale" value="1"/>       <!-- multiplies sigma_t -->
//!     <boolean name="sample_emitters" value="true"/>
//!     <phase type="isotropic"/>             <!-- default isotropic -->
//! </medium>
//! ```

/// `type="homogeneous"`.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<super::Medium> {
    let common = crate::loader::media::common(b, p)?;
    if let crate::volume::Volume::Grid(_) = common.sigma_t {
        return Err(p.err("a homogeneous medium's sigma_t must be constant (use a heterogeneous medium for a grid)"));
    }
    Ok(super::Medium::new(common.sigma_t, common.albedo, common.scale, common.phase, common.sample_emitters, true))
}
