//! What a job may ask of this coordinator, and the units it starts with.

use super::{FarmState, Job, Reject};
use crate::model::BundleFile;
use crate::plan::{plan, UnitSpec};
use kestrel_core::job::JobSpec;

impl FarmState {
    /// Accept a job whose files are already stored: checked against the job contract
    /// and this coordinator's limits, its defaults and deadline filled in. Its units
    /// are not leasable until [`FarmState::activate`] (once the job is durable).
    /// Returns its id and unit count.
    pub fn submit(&mut self, mut spec: JobSpec, files: Vec<BundleFile>) -> Result<(String, u32), Reject> {
        spec.validate().map_err(|e| Reject::BadJob(e.to_string()))?;
        let samples = spec.max_samples().filter(|&s| s <= self.config.max_samples).ok_or_else(|| {
            let spp = spec.adaptive().map_or(spec.spp as u64, |c| c.max_spp);
            Reject::BadJob(format!(
                "{}x{} at {spp} spp is over this coordinator's limit of {} samples",
                spec.width, spec.height, self.config.max_samples
            ))
        })?;
        if !files.iter().any(|f| f.path == spec.scene_path) {
            return Err(Reject::BadJob(format!("the bundle does not contain the scene file {}", spec.scene_path)));
        }
        let s = &mut spec.schedule;
        if s.tile_size == 0 {
            s.tile_size = self.config.default_tile;
        }
        if s.spp_per_unit == 0 {
            s.spp_per_unit = self.config.default_spp_per_unit;
        }
        s.deadline_unix_ms = spec
            .options
            .adaptive
            .as_ref()
            .and_then(|c| c.time_budget)
            .map(|budget| self.clock.unix_ms() + (budget * 1000.0).ceil() as u64);
        let (units, adaptive) = self.initial_units(&spec);
        let n = units.len();
        let seq = self.next_seq;
        let id = format!("job-{seq}");
        self.insert_job(Job::new(id.clone(), seq, spec, files, units, adaptive, self.clock.now()));
        tracing::info!(job = %id, units = n, samples, "job accepted");
        Ok((id, n as u32))
    }

    /// A job's units as first planned (all of them, or an adaptive job's first round),
    /// a pure function of its spec.
    pub(super) fn initial_units(&self, spec: &JobSpec) -> (Vec<UnitSpec>, Option<super::Adaptive>) {
        match spec.adaptive() {
            None => (
                plan(
                    spec.width,
                    spec.height,
                    spec.spp as u64,
                    spec.schedule.tile_size,
                    spec.schedule.spp_per_unit as u64,
                ),
                None,
            ),
            Some(_) => {
                let (a, units) = super::Adaptive::start(spec, self.clock.now());
                (units, Some(a))
            }
        }
    }
}
