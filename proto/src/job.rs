//! The job contract (`kestrel_core::job::JobSpec`) to and from its wire form.

use crate::{v1, ProtoError};
use kestrel_core::adaptive::{Controls, DEFAULT_MAX_SPP};
use kestrel_core::job::{JobOptions, JobSpec, Schedule};
use kestrel_core::sampler::SamplerKind;

fn sampler_name(k: SamplerKind) -> &'static str {
    match k {
        SamplerKind::Independent => "independent",
        SamplerKind::Sobol => "sobol",
    }
}

impl From<&JobSpec> for v1::JobSpec {
    fn from(j: &JobSpec) -> Self {
        let o = &j.options;
        let c = o.adaptive.as_ref();
        v1::JobSpec {
            scene_path: j.scene_path.clone(),
            defines: o.defines.iter().map(|(k, v)| v1::Define { key: k.clone(), value: v.clone() }).collect(),
            integrator: o.integrator.clone().unwrap_or_default(),
            spp: o.spp.unwrap_or(0),
            seed: o.seed,
            sampler: o.sampler.clone().unwrap_or_default(),
            target_error: c.and_then(|c| c.target_error),
            time_budget_seconds: c.and_then(|c| c.time_budget),
            max_spp: c.map_or(0, |c| c.max_spp),
            tile_size: j.schedule.tile_size,
            spp_per_unit: j.schedule.spp_per_unit,
            target_unit_seconds: j.schedule.target_unit_seconds,
            priority: j.schedule.priority,
            deadline_unix_ms: j.schedule.deadline_unix_ms.unwrap_or(0),
            width: j.width,
            height: j.height,
            filter_margin: j.filter_margin,
            resolved_spp: j.spp,
            resolved_seed: j.seed,
            resolved_sampler: sampler_name(j.sampler).into(),
            variance_factor: j.variance_factor,
            alpha: j.alpha,
            channels: j.channels.name().into(),
            guide_bounds: j.guide_bounds.map_or(Vec::new(), |b| b.to_vec()),
        }
    }
}

impl TryFrom<&v1::JobSpec> for JobSpec {
    type Error = ProtoError;

    /// Only the form is checked here; what the values mean, by [`JobSpec::validate`].
    fn try_from(w: &v1::JobSpec) -> Result<Self, ProtoError> {
        let sampler = match w.resolved_sampler.as_str() {
            "independent" => SamplerKind::Independent,
            "sobol" => SamplerKind::Sobol,
            other => {
                return Err(ProtoError::Invalid { what: "resolved_sampler", why: format!("'{other}' is no sampler") })
            }
        };
        let adaptive = (w.target_error.is_some() || w.time_budget_seconds.is_some()).then_some(Controls {
            target_error: w.target_error,
            time_budget: w.time_budget_seconds,
            max_spp: if w.max_spp == 0 { DEFAULT_MAX_SPP } else { w.max_spp },
        });
        Ok(JobSpec {
            scene_path: w.scene_path.clone(),
            options: JobOptions {
                defines: w.defines.iter().map(|d| (d.key.clone(), d.value.clone())).collect(),
                integrator: (!w.integrator.is_empty()).then(|| w.integrator.clone()),
                spp: (w.spp != 0).then_some(w.spp),
                seed: w.seed,
                sampler: (!w.sampler.is_empty()).then(|| w.sampler.clone()),
                adaptive,
            },
            schedule: Schedule {
                tile_size: w.tile_size,
                spp_per_unit: w.spp_per_unit,
                target_unit_seconds: w.target_unit_seconds,
                priority: w.priority,
                deadline_unix_ms: (w.deadline_unix_ms > 0).then_some(w.deadline_unix_ms),
            },
            width: w.width,
            height: w.height,
            filter_margin: w.filter_margin,
            spp: w.resolved_spp,
            seed: w.resolved_seed,
            sampler,
            variance_factor: w.variance_factor,
            alpha: w.alpha,
            channels: kestrel_core::imageio::Channels::from_name(&w.channels).ok_or_else(|| ProtoError::Invalid {
                what: "channels",
                why: format!("'{}' is no image channels", w.channels),
            })?,
            guide_bounds: match w.guide_bounds.len() {
                0 => None,
                6 => Some(std::array::from_fn(|i| w.guide_bounds[i])),
                n => {
                    return Err(ProtoError::Invalid {
                        what: "guide_bounds",
                        why: format!("{n} numbers, not 6 (min x y z, max x y z)"),
                    })
                }
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_job_survives_the_wire() {
        let job = JobSpec {
            scene_path: "a/s.xml".into(),
            options: JobOptions {
                defines: vec![("res".into(), "8".into()), ("x".into(), "".into())],
                integrator: Some("direct".into()),
                spp: Some(3),
                seed: Some(0),
                sampler: Some("sobol".into()),
                adaptive: Some(Controls { target_error: Some(0.05), time_budget: Some(2.5), max_spp: 77 }),
            },
            schedule: Schedule {
                tile_size: 16,
                spp_per_unit: 2,
                target_unit_seconds: Some(1.5),
                priority: -3,
                deadline_unix_ms: Some(12345),
            },
            width: 40,
            height: 30,
            filter_margin: 2,
            spp: 3,
            seed: 9,
            sampler: SamplerKind::Sobol,
            variance_factor: 0.37,
            alpha: true,
            channels: kestrel_core::imageio::Channels::Rgb,
            guide_bounds: Some([-1.0, -2.5, 0.0, 1.0, f32::MIN_POSITIVE, 3.0]),
        };
        assert_eq!(JobSpec::try_from(&v1::JobSpec::from(&job)).unwrap(), job);
        let plain = JobSpec { options: JobOptions::default(), schedule: Schedule::default(), ..job.clone() };
        assert_eq!(JobSpec::try_from(&v1::JobSpec::from(&plain)).unwrap(), plain);
        let wire = v1::JobSpec { resolved_sampler: "halton".into(), ..v1::JobSpec::from(&job) };
        assert!(JobSpec::try_from(&wire).unwrap_err().to_string().contains("halton"));
        let wire = v1::JobSpec { guide_bounds: vec![1.0; 5], ..v1::JobSpec::from(&job) };
        assert!(JobSpec::try_from(&wire).unwrap_err().to_string().contains("guide_bounds"));
    }
}
