//! A medium whose extinction and albedo vary in space, from volume textures.
//!
//! ```xml
//! <medium type="heterogeneous" id="smoke">
//!     <volume type="gridvolume" name="sigma_t">
//!         <string name="filename" value="smoke.vol"/>
//!     </volume>
//!     <rgb name="albedo" value="0.9"/>      <!-- or a <volume> -->
//!     <float name="scale" value="10"/>
//!     <boolean name="sample_emitters" value="true"/>
//!     <phase type="hg"><float name="g" value="0.5"/></phase>
//! </medium>
//! ```
//! The medium lives in its sigma_t grid's box and is sampled by delta tracking
//! against the grid's maximum times `scale`.

/// `type="heterogeneous"`.
pub fn load<'a>(b: &mut crate::loader::Builder<'a>, p: &crate::xml::props::Plugin<'a>) -> crate::Result<super::Medium> {
    let common = crate::loader::media::common(b, p)?;
    Ok(super::Medium::new(common.sigma_t, common.albedo, common.scale, common.phase, common.sample_emitters, false))
}
