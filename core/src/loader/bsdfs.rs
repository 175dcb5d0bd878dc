//! The BSDF family: XML type name to constructor. Each constructor lives in its
//! plugin's file under `crate::bsdf`.

use super::{Builder, Registry};
use crate::bsdf::*;
use crate::error::Result;
use crate::xml::props::Plugin;

/// Reads the plugin's properties (nested BSDFs through the builder) into a [`Bsdf`].
pub type BsdfCtor = for<'a, 'b, 'c> fn(&'b mut Builder<'a>, &'c Plugin<'a>) -> Result<Bsdf>;

pub static BSDFS: Registry<BsdfCtor> = Registry {
    family: "BSDF",
    entries: &[
        ("diffuse", diffuse::load),
        ("twosided", twosided::load),
        ("conductor", conductor::load),
        ("roughconductor", roughconductor::load),
        ("dielectric", dielectric::load),
        ("thindielectric", thindielectric::load),
        ("roughdielectric", roughdielectric::load),
        ("plastic", plastic::load),
        ("roughplastic", roughplastic::load),
        ("pplastic", pplastic::load),
        ("principled", principled::load),
        ("principledthin", principledthin::load),
        ("blendbsdf", blendbsdf::load),
        ("mask", mask::load),
        ("null", null::load),
        ("bumpmap", bumpmap::load),
        ("normalmap", normalmap::load),
    ],
};
