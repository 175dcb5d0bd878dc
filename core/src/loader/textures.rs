//! The texture family: XML type name to constructor. Each constructor lives in its
//! plugin's file under `crate::texture`.

use super::{Builder, Registry};
use crate::error::Result;
use crate::texture::*;
use crate::xml::props::Plugin;

/// Reads the plugin's properties into a [`Texture`]; the flag says the value is
/// reflectance-like (constants outside [0, 1] are warned about).
pub type TextureCtor = for<'a, 'b, 'c> fn(&'b mut Builder<'a>, &'c Plugin<'a>, bool) -> Result<Texture>;

pub static TEXTURES: Registry<TextureCtor> = Registry {
    family: "texture",
    entries: &[
        ("bitmap", bitmap::load),
        ("checkerboard", checkerboard::load),
        ("mesh_attribute", mesh_attribute::load),
    ],
};
