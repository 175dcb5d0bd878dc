//! The integrator: `path`, `volpath`, `direct` and `direct_bsdf` with Mitsuba's
//! parameters, kestrel's `guided`, and `-i NAME` replacing the file's choice.

use crate::error::{Error, Loc, Result};
use crate::scene::{IntegratorKind, IntegratorSpec, LightSelection};
use crate::xml::props::{Ids, Plugin};
use crate::xml::Node;

pub const INTEGRATORS: &[&str] = &["path", "volpath", "guided", "direct", "direct_bsdf"];
pub const MAX_DEPTH_CAP: u32 = 64;

pub fn spec(node: Option<&Node>, ids: &Ids, cli: Option<&str>, root_loc: &Loc) -> Result<IntegratorSpec> {
    let file_type = node.map(|n| n.req_attr("type")).transpose()?;
    let name = cli.or(file_type).unwrap_or("path").to_string();
    let loc = node.map(|n| &n.loc).unwrap_or(root_loc);
    if name == "volpathmis" {
        let msg = "integrator 'volpathmis' is not supported yet; 'volpath' renders the same expected image \
                   (spectral MIS changes only the noise of chromatic media)";
        return Err(match cli {
            Some(_) => Error::Params(msg.into()),
            None => Error::at(loc, msg),
        });
    }
    if !INTEGRATORS.contains(&name.as_str()) {
        let msg = format!("unknown integrator '{name}' (kestrel has: {})", INTEGRATORS.join(", "));
        return Err(match cli {
            Some(_) => Error::Params(msg),
            None => Error::at(loc, msg),
        });
    }
    let empty = Node { tag: "integrator".into(), attrs: vec![], children: vec![], loc: loc.clone() };
    let node = node.unwrap_or(&empty);
    let p = Plugin::new(node, ids);
    let hide_emitters = p.bool_or("hide_emitters", false)?;
    let count = |v: i64, what: &str| -> Result<u32> {
        u32::try_from(v).map_err(|_| p.err(format!("'{what}' must be >= 0, got {v}")))
    };
    let mut spec = IntegratorSpec {
        kind: IntegratorKind::Path,
        max_depth: MAX_DEPTH_CAP,
        rr_depth: 3,
        hide_emitters,
        emitter_samples: 1,
        bsdf_samples: 0,
        name: name.clone(),
        light_selection: LightSelection::Power,
        bsdf_fraction: 0.5,
        one_light_sample: true,
        splitting: false,
        caustics: false,
    };
    match name.as_str() {
        "path" | "volpath" | "guided" => {
            spec.kind = match name.as_str() {
                "volpath" => IntegratorKind::VolPath,
                "guided" => IntegratorKind::Guided,
                _ => IntegratorKind::Path,
            };
            if name == "guided" {
                let f = p.float_or("bsdf_fraction", 0.5)?;
                if !(f > 0.0 && f <= 1.0) {
                    return Err(p.err(format!("bsdf_fraction must be in (0, 1], got {f}")));
                }
                spec.bsdf_fraction = f;
                spec.one_light_sample = match p.string_or("light_sampling", "one")? {
                    "one" => true,
                    "each" => false,
                    o => return Err(p.err(format!("light_sampling '{o}' (use one or each)"))),
                };
                spec.splitting = p.bool_or("splitting", true)?;
                spec.caustics = p.bool_or("caustics", false)?;
            }
            let md = p.int_or("max_depth", -1)?;
            if md < -1 {
                return Err(p.err(format!("max_depth must be -1 (unlimited) or >= 0, got {md}")));
            }
            spec.max_depth = if md == -1 { MAX_DEPTH_CAP } else { (md as u32).min(MAX_DEPTH_CAP) };
            // Mitsuba's defaults: 5 for volpath, 3 for path (only the noise differs).
            let rr = p.int_or("rr_depth", if name == "volpath" { 5 } else { 3 })?;
            if rr < 1 {
                return Err(p.err(format!("rr_depth must be >= 1, got {rr}")));
            }
            spec.rr_depth = rr as u32;
            spec.light_selection = match p.string_or("light_selection", "power")? {
                "power" => LightSelection::Power,
                "uniform" => LightSelection::Uniform,
                o => return Err(p.err(format!("light_selection '{o}' (use power or uniform)"))),
            };
        }
        _ => {
            spec.kind = IntegratorKind::Direct;
            let shading = p.int("shading_samples")?;
            let mut em = count(p.int_or("emitter_samples", shading.unwrap_or(1))?, "emitter_samples")?;
            let mut bs = count(
                p.int_or("bsdf_samples", shading.unwrap_or(if name == "direct_bsdf" { 1 } else { 0 }))?,
                "bsdf_samples",
            )?;
            // On the command line the two names always mean the two single strategies.
            match (cli, name.as_str()) {
                (Some(_), "direct") => {
                    em = em.max(1);
                    bs = 0;
                }
                (_, "direct_bsdf") => {
                    bs = bs.max(1);
                    em = 0;
                }
                _ => {}
            }
            if em == 0 && bs == 0 {
                return Err(p.err("emitter_samples and bsdf_samples are both 0: nothing to estimate"));
            }
            spec.emitter_samples = em;
            spec.bsdf_samples = bs;
        }
    }
    if cli.is_some() && file_type != Some(name.as_str()) {
        // Parameters of the file's integrator that this one does not understand.
        let mut dropped = Vec::new();
        let finish = p.finish();
        if finish.is_err() {
            for c in &node.children {
                if let Some(n) = c.attr("name") {
                    let path_like = ["max_depth", "rr_depth", "hide_emitters", "light_selection"].contains(&n);
                    let known = match name.as_str() {
                        "path" | "volpath" => path_like,
                        "guided" => {
                            path_like || ["bsdf_fraction", "light_sampling", "splitting", "caustics"].contains(&n)
                        }
                        _ => ["emitter_samples", "bsdf_samples", "shading_samples", "hide_emitters"].contains(&n),
                    };
                    if !known {
                        dropped.push(n.to_string());
                    }
                }
            }
            tracing::warn!(integrator = %name, dropped = ?dropped, "integrator parameters not understood by the chosen integrator were dropped");
        }
    } else {
        p.finish()?;
    }
    Ok(spec)
}
