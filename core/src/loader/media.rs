//! The media families: media, phase functions and volume textures, XML type name to
//! constructor (each in its plugin's file under `crate::medium`, `crate::phase`,
//! `crate::volume`), and what every medium reads.

use super::{Builder, Registry};
use crate::error::{Error, Result};
use crate::medium::Medium;
use crate::phase::PhaseFunction;
use crate::volume::Volume;
use crate::xml::props::Plugin;
use crate::xml::Node;

pub type MediumCtor = for<'a, 'b, 'c> fn(&'b mut Builder<'a>, &'c Plugin<'a>) -> Result<Medium>;
pub type PhaseCtor = for<'c> fn(&'c Plugin) -> Result<PhaseFunction>;
pub type VolumeCtor = for<'a, 'b, 'c> fn(&'b mut Builder<'a>, &'c Plugin<'a>) -> Result<Volume>;

pub static MEDIA: Registry<MediumCtor> = Registry {
    family: "medium",
    entries: &[
        ("homogeneous", crate::medium::homogeneous::load),
        ("heterogeneous", crate::medium::heterogeneous::load),
    ],
};

pub static PHASES: Registry<PhaseCtor> = Registry {
    family: "phase function",
    entries: &[
        ("isotropic", crate::phase::isotropic::load),
        ("hg", crate::phase::hg::load),
        ("rayleigh", crate::phase::rayleigh::load),
    ],
};

fn const_volume(p: &Plugin) -> Result<Volume> {
    crate::volume::constvolume::load(p)
}

pub static VOLUMES: Registry<VolumeCtor> = Registry {
    family: "volume",
    entries: &[("constvolume", |_, p| const_volume(p)), ("gridvolume", crate::volume::gridvolume::load)],
};

/// What homogeneous and heterogeneous media share.
pub struct Common {
    pub sigma_t: Volume,
    pub albedo: Volume,
    pub scale: f32,
    pub phase: PhaseFunction,
    pub sample_emitters: bool,
}

pub fn common<'a>(b: &mut Builder<'a>, p: &Plugin<'a>) -> Result<Common> {
    let sigma_t = volume_param(b, p, "sigma_t", 1.0)?;
    let albedo = volume_param(b, p, "albedo", 0.75)?;
    let scale = p.float_or("scale", 1.0)?;
    if !(scale >= 0.0 && scale.is_finite()) {
        return Err(p.err(format!("scale must be finite and >= 0, got {scale}")));
    }
    if !(sigma_t.max().max_element() * scale).is_finite() {
        return Err(p.err("sigma_t times scale is not finite"));
    }
    let phase = match p.object("phase")? {
        None => PhaseFunction::Isotropic,
        Some(n) => {
            let pp = Plugin::new(n, b.ids);
            let f = (PHASES.lookup(&pp)?)(&pp)?;
            pp.finish()?;
            f
        }
    };
    Ok(Common { sigma_t, albedo, scale, phase, sample_emitters: p.bool_or("sample_emitters", true)? })
}

/// A volume-valued parameter: a float or colour, or a nested `<volume>` (or a `<ref>`).
fn volume_param<'a>(b: &mut Builder<'a>, p: &Plugin<'a>, name: &str, default: f32) -> Result<Volume> {
    let v = match p.named(name)? {
        None => Volume::Constant(crate::math::Spectrum::splat(default)),
        Some(n) if n.tag == "volume" => volume(b, n)?,
        Some(_) => Volume::Constant(p.color(name)?.unwrap()),
    };
    if !(v.max().min_element() >= 0.0) || !v.max().is_finite() {
        return Err(p.err(format!("'{name}' must be finite and not negative")));
    }
    Ok(v)
}

pub fn volume<'a>(b: &mut Builder<'a>, n: &'a Node) -> Result<Volume> {
    let p = Plugin::new(n, b.ids);
    let v = (VOLUMES.lookup(&p)?)(b, &p)?;
    p.finish()?;
    Ok(v)
}

impl<'a> Builder<'a> {
    /// The medium a `<medium>` node declares (built once however often it is referenced).
    pub fn medium(&mut self, n: &'a Node) -> Result<u32> {
        if n.tag != "medium" {
            return Err(Error::at(&n.loc, format!("expected a <medium>, found {}", n.describe())));
        }
        if let Some(&i) = self.medium_cache.get(&super::node_key(n)) {
            return Ok(i);
        }
        let p = Plugin::new(n, self.ids);
        let m = (MEDIA.lookup(&p)?)(self, &p)?;
        p.finish()?;
        self.media.push(m);
        let i = (self.media.len() - 1) as u32;
        self.medium_cache.insert(super::node_key(n), i);
        Ok(i)
    }

    /// A shape's or sensor's medium slot: a nested `<medium name="...">` or a
    /// `<ref name="..." id="..."/>`.
    pub fn medium_slot(&mut self, p: &Plugin<'a>, name: &str) -> Result<Option<u32>> {
        match p.named(name)? {
            None => Ok(None),
            Some(n) => self.medium(n).map(Some),
        }
    }
}
