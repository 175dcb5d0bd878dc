//! The job contract: from a scene and the user's options to the resolved job that the
//! `kestrel` binary, the submitting client, the coordinator and the worker all agree on.
//!
//! `JobOptions` is what a user asks for (the flags of `kestrel` and of
//! `kestrel-coord submit`); [`JobSpec::resolve`] fixes everything the scene decides
//! (image size, filter margin, spp, seed, sampler, variance factor, alpha) once, on
//! the submitting machine; the coordinator plans from it after [`JobSpec::validate`]
//! without loading geometry; a worker loads the scene with [`JobSpec::load_options`]
//! and proves with [`JobSpec::check_loaded`] that it has the job it was given.
//! The wire form (`kestrel.v1.JobSpec`) and its conversion live in `kestrel-proto`.

use crate::adaptive::Controls;
use crate::loader::{parse_sampler, LoadOptions};
use crate::math::Vec3;
use crate::sampler::SamplerKind;
use crate::scene::Scene;

/// What a guided job's guide is laid over: the scene's bounds (None: not guided).
fn guide_bounds(scene: &Scene) -> Option<[f32; 6]> {
    (scene.integrator.kind == crate::scene::IntegratorKind::Guided).then(|| {
        let (lo, hi) = (scene.geometry.bounds_min, scene.geometry.bounds_max);
        [lo.x, lo.y, lo.z, hi.x, hi.y, hi.z]
    })
}

/// Largest image edge a job may have.
pub const MAX_EDGE: u32 = 1 << 16;
/// Largest filter margin (pixels a sample reaches beyond its own) a job may have.
pub const MAX_FILTER_MARGIN: u32 = 8;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum JobError {
    /// A field no job can have.
    #[error("{0}")]
    Invalid(String),
    /// The scene a worker loaded is not the scene the job was resolved from.
    #[error("the scene loads with {field} {scene}, the job says {job}")]
    Mismatch { field: &'static str, scene: String, job: String },
}

/// What the user asks for.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JobOptions {
    /// `-D key=value`, in order.
    pub defines: Vec<(String, String)>,
    /// `-i NAME`: replaces the scene's integrator type.
    pub integrator: Option<String>,
    /// `-s N`: replaces the scene's sample count.
    pub spp: Option<u32>,
    /// `--seed N`: replaces the sampler's seed.
    pub seed: Option<u64>,
    /// `--sampler NAME`: `independent` or `sobol`.
    pub sampler: Option<String>,
    /// `--target-error` / `--time-budget` / `--max-spp`: None renders a fixed spp.
    pub adaptive: Option<Controls>,
}

impl JobOptions {
    /// The loader's options for these choices (the sampler name checked).
    pub fn load_options(&self) -> crate::Result<LoadOptions> {
        Ok(LoadOptions {
            params: self.defines.clone(),
            integrator: self.integrator.clone(),
            spp: self.spp,
            seed: self.seed,
            sampler: self.sampler.as_deref().map(parse_sampler).transpose()?,
        })
    }

    /// Refuse choices that cannot mean anything, before any scene is loaded.
    pub fn validate(&self) -> Result<(), JobError> {
        if let Some(c) = &self.adaptive {
            c.validate().map_err(JobError::Invalid)?;
        }
        if let Some(s) = &self.sampler {
            parse_sampler(s).map_err(|e| JobError::Invalid(e.to_string()))?;
        }
        Ok(())
    }
}

/// The longest unit time a job may aim for (a day: leases and retries stay bounded).
pub const MAX_UNIT_SECONDS: f64 = 86400.0;

/// How the farm splits and orders a job; a one-process render ignores it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Schedule {
    /// Tile edge in pixels (0: the coordinator's default).
    pub tile_size: u32,
    /// Samples per pixel of one unit (0: the coordinator's default).
    pub spp_per_unit: u32,
    /// Size units' sample ranges so that each takes about this many seconds, from the
    /// measured speed of the job's first units (None: `spp_per_unit`, or the
    /// coordinator's `--target-unit-seconds` when that is 0 too).
    pub target_unit_seconds: Option<f64>,
    /// Higher runs first; FIFO within a priority.
    pub priority: i32,
    /// A budgeted job's deadline in ms since the Unix epoch, set by the coordinator at
    /// acceptance so that it survives a restart.
    pub deadline_unix_ms: Option<u64>,
}

/// The resolved job: everything that decides its image and its plan.
#[derive(Debug, Clone, PartialEq)]
pub struct JobSpec {
    /// The main scene file inside the bundle (relative, '/'-separated).
    pub scene_path: String,
    pub options: JobOptions,
    pub schedule: Schedule,
    /// The film's crop: the image the job makes.
    pub width: u32,
    pub height: u32,
    /// Pixels beyond a tile its samples' filter reaches.
    pub filter_margin: u32,
    /// Samples per pixel of a fixed-spp job (the scene's, or the user's `-s`).
    pub spp: u32,
    pub seed: u64,
    pub sampler: SamplerKind,
    /// The filter's variance factor, which the adaptive error estimate needs.
    pub variance_factor: f64,
    /// The film writes alpha: partials carry a coverage plane.
    pub alpha: bool,
    /// The colour channels the image file holds (the scene's pixel_format).
    pub channels: crate::imageio::Channels,
    /// A guided job: the scene's bounds (min then max), which its first round's guide
    /// covers ([`crate::guiding::Guide::initial`]); None for every other integrator.
    pub guide_bounds: Option<[f32; 6]>,
}

impl JobSpec {
    /// The job `options` make of `scene`, loaded from the bundle's `scene_path`.
    pub fn resolve(scene: &Scene, scene_path: String, options: JobOptions, schedule: Schedule) -> JobSpec {
        let crop = scene.film.crop;
        JobSpec {
            scene_path,
            options,
            schedule,
            width: crop.w,
            height: crop.h,
            filter_margin: scene.film.filter.margin(),
            spp: scene.spp,
            seed: scene.seed,
            sampler: scene.sampler,
            variance_factor: scene.film.filter.variance_factor(),
            alpha: scene.film.alpha,
            channels: scene.film.channels,
            guide_bounds: guide_bounds(scene),
        }
    }

    /// A guided job's first round's guide (None for other jobs).
    pub fn initial_guide(&self) -> Option<crate::guiding::Guide> {
        let b = self.guide_bounds?;
        Some(crate::guiding::Guide::initial(Vec3::new(b[0], b[1], b[2]), Vec3::new(b[3], b[4], b[5])))
    }

    /// What a worker loads the scene with: the user's options, with spp and seed
    /// pinned to the resolved ones.
    pub fn load_options(&self) -> crate::Result<LoadOptions> {
        Ok(LoadOptions { spp: Some(self.spp), seed: Some(self.seed), ..self.options.load_options()? })
    }

    pub fn adaptive(&self) -> Option<&Controls> {
        self.options.adaptive.as_ref()
    }

    /// The most samples the job can take: width x height x (max) spp, None past u64.
    pub fn max_samples(&self) -> Option<u64> {
        let spp = self.adaptive().map_or(self.spp as u64, |c| c.max_spp);
        (self.width as u64).checked_mul(self.height as u64)?.checked_mul(spp)
    }

    /// Refuse a job no scene resolves to (what a careless or hostile client may send).
    pub fn validate(&self) -> Result<(), JobError> {
        let bad = |m: String| Err(JobError::Invalid(m));
        if self.width == 0 || self.height == 0 || self.spp == 0 {
            return bad("the job has no image size or sample count".into());
        }
        if self.width > MAX_EDGE || self.height > MAX_EDGE || self.filter_margin > MAX_FILTER_MARGIN {
            return bad(format!(
                "image {}x{} (margin {}) is out of range",
                self.width, self.height, self.filter_margin
            ));
        }
        if self.scene_path.is_empty() {
            return bad("the job names no scene file".into());
        }
        self.options.validate()?;
        if let Some(t) = self.schedule.target_unit_seconds {
            if !(t.is_finite() && t > 0.0 && t <= MAX_UNIT_SECONDS) {
                return bad(format!("target unit seconds {t} is not in (0, {MAX_UNIT_SECONDS}]"));
            }
        }
        let spp = self.adaptive().map_or(self.spp as u64, |c| c.max_spp);
        let reach = (2 * self.filter_margin as u64 + 1).pow(2);
        if spp.checked_mul(reach).is_none_or(|n| n > crate::film::MAX_PIXEL_SAMPLES) {
            return bad(format!(
                "{spp} spp with a filter reaching {reach} pixels is more than a pixel's exact sums can hold \
                 ({} samples per pixel at most)",
                crate::film::MAX_PIXEL_SAMPLES
            ));
        }
        if let Some(b) = self.guide_bounds {
            // NaN or infinite bounds (an empty scene's) are the initial guide's to
            // replace; a hostile value only decides where a guide's cube sits.
            if b.iter().any(|v| v.is_nan()) {
                return bad(format!("guide bounds {b:?} are not numbers"));
            }
        }
        if self.adaptive().is_some() && !(self.variance_factor > 0.0 && self.variance_factor <= 1.0) {
            return bad(format!("variance factor {} is not in (0, 1]", self.variance_factor));
        }
        Ok(())
    }

    /// Whether `scene` (a worker's load of the job's files) is this job, field by field.
    pub fn check_loaded(&self, scene: &Scene) -> Result<(), JobError> {
        let loaded = JobSpec::resolve(scene, self.scene_path.clone(), self.options.clone(), self.schedule.clone());
        let bits = |b: Option<[f32; 6]>| format!("{:?}", b.map(|b| b.map(f32::to_bits)));
        let fields: [(&'static str, String, String); 10] = [
            ("width", loaded.width.to_string(), self.width.to_string()),
            ("height", loaded.height.to_string(), self.height.to_string()),
            ("filter margin", loaded.filter_margin.to_string(), self.filter_margin.to_string()),
            ("spp", loaded.spp.to_string(), self.spp.to_string()),
            ("seed", loaded.seed.to_string(), self.seed.to_string()),
            ("sampler", format!("{:?}", loaded.sampler), format!("{:?}", self.sampler)),
            // Bit for bit: the factor is computed, never typed in.
            ("variance factor", format!("{:e}", loaded.variance_factor), format!("{:e}", self.variance_factor)),
            ("alpha", loaded.alpha.to_string(), self.alpha.to_string()),
            ("channels", loaded.channels.name().into(), self.channels.name().into()),
            // Bit for bit: both sides build the same first guide from them.
            ("guide bounds", bits(loaded.guide_bounds), bits(self.guide_bounds)),
        ];
        match fields.into_iter().find(|(_, s, j)| s != j) {
            Some((field, scene, job)) => Err(JobError::Mismatch { field, scene, job }),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    const SCENE: &str = r#"<scene version="3.0.0">
        <default name="res" value="16"/>
        <sensor type="perspective">
            <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="8"/>
                <rfilter type="gaussian"/></film>
            <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
        </sensor>
        <shape type="sphere"/>
    </scene>"#;

    fn load(opts: &JobOptions) -> Scene {
        crate::load_str(SCENE, Path::new("s.xml"), &opts.load_options().unwrap()).unwrap()
    }

    #[test]
    fn a_job_resolves_from_its_scene_and_checks_every_field_of_a_load() {
        let opts = JobOptions { seed: Some(7), sampler: Some("sobol".into()), ..Default::default() };
        let job = JobSpec::resolve(&load(&opts), "s.xml".into(), opts.clone(), Schedule::default());
        assert_eq!((job.width, job.height, job.spp, job.seed, job.filter_margin), (16, 8, 4, 7, 2));
        assert_eq!(job.sampler, SamplerKind::Sobol);
        assert_eq!(job.validate(), Ok(()));
        let lo = job.load_options().unwrap();
        assert_eq!((lo.spp, lo.seed), (Some(4), Some(7)));
        assert_eq!(job.check_loaded(&crate::load_str(SCENE, Path::new("s.xml"), &lo).unwrap()), Ok(()));
        // Each resolved field is checked against what a worker loads.
        let wider = JobOptions { defines: vec![("res".into(), "17".into())], ..opts.clone() };
        let err = job.check_loaded(&load(&wider)).unwrap_err();
        assert_eq!(err, JobError::Mismatch { field: "width", scene: "17".into(), job: "16".into() });
        for (field, other) in [
            ("spp", JobSpec { spp: 5, ..job.clone() }),
            ("seed", JobSpec { seed: 8, ..job.clone() }),
            ("sampler", JobSpec { sampler: SamplerKind::Independent, ..job.clone() }),
            ("variance factor", JobSpec { variance_factor: job.variance_factor * (1.0 + 1e-15), ..job.clone() }),
            ("alpha", JobSpec { alpha: true, ..job.clone() }),
            ("filter margin", JobSpec { filter_margin: 1, ..job.clone() }),
            ("height", JobSpec { height: 9, ..job.clone() }),
        ] {
            match other.check_loaded(&load(&opts)) {
                Err(JobError::Mismatch { field: f, .. }) => assert_eq!(f, field),
                r => panic!("{field}: {r:?}"),
            }
        }
    }

    #[test]
    fn impossible_jobs_are_refused() {
        let opts = JobOptions::default();
        let job = JobSpec::resolve(&load(&opts), "s.xml".into(), opts, Schedule::default());
        let adaptive =
            |c: Controls| JobSpec { options: JobOptions { adaptive: Some(c), ..job.options.clone() }, ..job.clone() };
        let c = Controls { target_error: Some(0.1), time_budget: None, max_spp: 64 };
        for (bad, why) in [
            (JobSpec { width: 0, ..job.clone() }, "no image size"),
            (JobSpec { spp: 0, ..job.clone() }, "no image size"),
            (JobSpec { height: MAX_EDGE + 1, ..job.clone() }, "out of range"),
            (JobSpec { filter_margin: 9, ..job.clone() }, "out of range"),
            (JobSpec { scene_path: String::new(), ..job.clone() }, "no scene"),
            (adaptive(Controls { target_error: Some(f64::NAN), ..c.clone() }), "target error"),
            (adaptive(Controls { time_budget: Some(-5.0), ..c.clone() }), "time budget"),
            (JobSpec { variance_factor: 0.0, ..adaptive(c.clone()) }, "variance factor"),
            (JobSpec { variance_factor: f64::NAN, ..adaptive(c.clone()) }, "variance factor"),
            (
                JobSpec { options: JobOptions { sampler: Some("halton".into()), ..Default::default() }, ..job.clone() },
                "sampler",
            ),
            (JobSpec { spp: u32::MAX, ..job.clone() }, "exact sums can hold"),
            (adaptive(Controls { max_spp: u64::MAX, ..c.clone() }), "exact sums can hold"),
        ] {
            let err = bad.validate().unwrap_err().to_string();
            assert!(err.contains(why), "{why}: {err}");
        }
        let huge = JobSpec { width: MAX_EDGE, height: MAX_EDGE, ..adaptive(Controls { max_spp: u64::MAX, ..c }) };
        assert_eq!(huge.max_samples(), None, "checked, never wrapped");
        assert_eq!(job.max_samples(), Some(16 * 8 * 4));
    }
}
