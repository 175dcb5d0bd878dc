//! Parameter readers that several plugins share.

use super::Builder;
use crate::bsdf::fresnel::{lookup_conductor, lookup_ior};
use crate::bsdf::microfacet::MicrofacetType;
use crate::error::{Error, Result};
use crate::math::{DMat4, Mat3, Spectrum, Vec3};
use crate::texture::Texture;
use crate::xml::props::Plugin;

/// A light placed by a vector property or by `to_world` (what `from_world` makes of it).
pub fn vector_or_to_world(
    p: &Plugin,
    name: &str,
    from_world: impl Fn(&DMat4) -> glam::DVec3,
    default: Vec3,
) -> Result<Vec3> {
    match (p.point(name)?, p.transform("to_world")?) {
        (Some(_), Some(_)) => Err(p.err(format!("give either '{name}' or 'to_world', not both"))),
        (Some(v), None) => Ok(v),
        (None, Some(m)) => Ok(from_world(&m).as_vec3()),
        (None, None) => Ok(default),
    }
}

/// An index of refraction: a number or one of Mitsuba's names.
pub fn ior(p: &Plugin, name: &str, default: &str) -> Result<f32> {
    let v = match p.string(name) {
        Ok(Some((s, loc))) => lookup_ior(s).ok_or_else(|| {
            Error::at(loc, format!("unknown {name} '{s}' (a number, or a name such as bk7, water, air)"))
        })?,
        Ok(None) => p.float(name)?.unwrap_or_else(|| lookup_ior(default).unwrap()),
        Err(_) => p.float(name)?.unwrap(),
    };
    if !(v > 0.0) {
        return Err(p.err(format!("{name} must be positive, got {v}")));
    }
    Ok(v)
}

/// `int_ior / ext_ior` with the plugin's default interior.
pub fn relative_ior(p: &Plugin, default_int: &str) -> Result<f32> {
    Ok(ior(p, "int_ior", default_int)? / ior(p, "ext_ior", "air")?)
}

/// A conductor's complex IOR: `material`, or `eta` and `k` as colours or textures
/// (as Mitsuba allows); default "none" (F = 1).
pub fn conductor_ior<'a>(b: &mut Builder<'a>, p: &Plugin<'a>) -> Result<(Texture, Texture)> {
    let material = p.string("material")?;
    let (eta, k) = (p.texture("eta")?, p.texture("k")?);
    let constant = |(e, k): (Spectrum, Spectrum)| (Texture::Constant(e), Texture::Constant(k));
    match (material, eta.is_some() || k.is_some()) {
        (Some(_), true) => Err(p.err("give either 'material' or 'eta' and 'k', not both")),
        (Some((m, loc)), false) => lookup_conductor(m)
            .map(constant)
            .ok_or_else(|| Error::at(loc, format!("unknown conductor material '{m}' (e.g. Ag, Al, Au, Cu, Cr, none)"))),
        (None, false) => Ok(constant(lookup_conductor("none").unwrap())),
        (None, true) => {
            let eta = b.texture_param(p, "eta", 0.0, false)?;
            let k = b.texture_param(p, "k", 1.0, false)?;
            for (name, t) in [("eta", &eta), ("k", &k)] {
                if let Texture::Constant(c) = t {
                    if !(c.min_element() >= 0.0) {
                        return Err(p.err(format!("'{name}' must not be negative, got {c}")));
                    }
                }
            }
            Ok((eta, k))
        }
    }
}

pub use crate::bsdf::microfacet::MicrofacetParams;

/// A microfacet BSDF's `distribution`, `alpha` (or `alpha_u` and `alpha_v`) and
/// `sample_visible`.
pub fn microfacet_params<'a>(b: &mut Builder<'a>, p: &Plugin<'a>) -> Result<MicrofacetParams> {
    let kind = match p.string_or("distribution", "beckmann")? {
        "beckmann" => MicrofacetType::Beckmann,
        "ggx" => MicrofacetType::Ggx,
        o => return Err(p.err(format!("distribution '{o}' (use beckmann or ggx)"))),
    };
    let alpha = p.texture("alpha")?;
    let au = p.texture("alpha_u")?;
    let av = p.texture("alpha_v")?;
    let (alpha_u, alpha_v) = match (alpha, au, av) {
        (Some(a), None, None) => {
            let t = b.texture(a, false)?;
            (t.clone(), t)
        }
        (None, Some(u), Some(v)) => (b.texture(u, false)?, b.texture(v, false)?),
        (None, None, None) => (Texture::Constant(Spectrum::splat(0.1)), Texture::Constant(Spectrum::splat(0.1))),
        _ => return Err(p.err("give either 'alpha' or both 'alpha_u' and 'alpha_v'")),
    };
    for t in [&alpha_u, &alpha_v] {
        if let Texture::Constant(c) = t {
            if !(c.min_element() >= 0.0) {
                return Err(p.err(format!("roughness must not be negative, got {}", c.x)));
            }
        }
    }
    Ok(MicrofacetParams { kind, alpha_u, alpha_v, sample_visible: p.bool_or("sample_visible", true)? })
}

/// A texture's `to_uv` as a 2D affine map (Mitsuba uses its upper-left 3x3 in 2D).
pub fn to_uv(p: &Plugin) -> Result<Mat3> {
    Ok(match p.transform("to_uv")? {
        Some(m) => {
            let m = m.as_mat4();
            Mat3::from_cols(
                glam::Vec3::new(m.x_axis.x, m.x_axis.y, 0.0),
                glam::Vec3::new(m.y_axis.x, m.y_axis.y, 0.0),
                glam::Vec3::new(m.w_axis.x, m.w_axis.y, 1.0),
            )
        }
        None => Mat3::IDENTITY,
    })
}
