//! What a job may ask of this coordinator, and the units it starts with.

use super::{FarmState, Job, Reject};
use crate::model::BundleFile;
use crate::plan::{plan, UnitSpec};
use kestrel_core::job::JobSpec;

/// Coordinator memory per planned unit: its spec, state, attempt count and failure list.
pub(super) const UNIT_BYTES: u64 = 128;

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
        // A job without a unit size of its own takes the coordinator's target, which
        // decides how it is planned (and sized below).
        let s = &mut spec.schedule;
        if s.target_unit_seconds.is_none() && s.spp_per_unit == 0 {
            s.target_unit_seconds = self.config.target_unit_seconds;
        }
        self.check_size(&spec)?;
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
        let (units, adaptive, sizing, guiding) = self.initial_units(&spec);
        let n = units.len();
        let seq = self.next_seq;
        let id = format!("job-{seq}-{}", self.site);
        let mut job = Job::new(id.clone(), seq, spec, files, units, adaptive, self.clock.now());
        job.sizing = sizing;
        job.guiding = guiding;
        self.insert_job(job);
        tracing::info!(job = %id, units = n, samples, "job accepted");
        Ok((id, n as u32))
    }

    /// Refuse a job whose plan or memory would be over this coordinator's limits,
    /// computed (with checked arithmetic) before anything is allocated. Its unit-size
    /// target is already the one it will be planned with.
    fn check_size(&self, spec: &JobSpec) -> Result<(), Reject> {
        let c = &self.config;
        let tiles_of = |edge: u64| {
            let along = |n: u32| (n as u64).div_ceil(edge);
            along(spec.width).checked_mul(along(spec.height))
        };
        // A sized job's units are kept within the limits when they are sized; at least
        // one unit per tile (plus the pilot) is what it asks for here.
        let sized = spec.schedule.target_unit_seconds.is_some();
        let per_unit = match spec.schedule.spp_per_unit {
            _ if sized => spec.adaptive().map_or(spec.spp as u64, |a| a.max_spp),
            0 => c.default_spp_per_unit as u64,
            n => n as u64,
        };
        let (units, sums) = match spec.adaptive() {
            None if spec.guide_bounds.is_some() => {
                let tile = if spec.schedule.tile_size == 0 { c.default_tile } else { spec.schedule.tile_size };
                let units = tiles_of(tile as u64).and_then(|t| super::guiding::max_units(spec, t, per_unit));
                (units, Some(super::guiding::GUIDE_BYTES))
            }
            None => {
                let tile = if spec.schedule.tile_size == 0 { c.default_tile } else { spec.schedule.tile_size };
                let pilot = if sized { super::PILOT_TILES as u64 } else { 0 };
                let units = tiles_of(tile as u64).and_then(|t| t.checked_mul((spec.spp as u64).div_ceil(per_unit)));
                (units.and_then(|u| u.checked_add(pilot)), Some(0))
            }
            // Every tile at max spp; the sums are held in memory for the rounds' planning.
            Some(a) => (
                tiles_of(kestrel_core::adaptive::ADAPTIVE_TILE as u64)
                    .and_then(|t| t.checked_mul(a.max_spp.div_ceil(per_unit))),
                // The sums if held in memory for planning (else planned from disk),
                // and a guided job's guide.
                Some(
                    self.adaptive_sums_bytes(spec).unwrap_or(0)
                        + spec.guide_bounds.map_or(0, |_| super::guiding::GUIDE_BYTES),
                ),
            ),
        };
        let units = units.filter(|&u| u <= c.max_units).ok_or_else(|| {
            Reject::BadJob(format!(
                "the job plans into more than {} work units (this coordinator's limit): use larger tiles or more samples per unit",
                c.max_units
            ))
        })?;
        let bytes = sums.and_then(|s| s.checked_add(units * UNIT_BYTES));
        if bytes.is_none_or(|b| b > c.max_job_bytes) {
            return Err(Reject::BadJob(format!(
                "the job needs {} bytes of coordinator memory ({} x {} pixels{}), over its limit of {}",
                bytes.map_or("more than 2^64".to_string(), |b| b.to_string()),
                spec.width,
                spec.height,
                if self.adaptive_sums_bytes(spec).is_some_and(|b| b > 0) && spec.adaptive().is_some() {
                    ", adaptive: its sums are kept for planning"
                } else {
                    ""
                },
                c.max_job_bytes
            )));
        }
        Ok(())
    }

    /// The memory an adaptive job's sums take if it keeps them, None if it plans from
    /// its stored partials instead (they would take more than the configured bound).
    pub(super) fn adaptive_sums_bytes(&self, spec: &JobSpec) -> Option<u64> {
        let bytes = kestrel_core::film::wire::payload_bytes(spec.width as u64 * spec.height as u64, spec.alpha)?;
        (bytes <= self.config.max_adaptive_sums_bytes).then_some(bytes)
    }

    /// A job's units as first planned (all of them, a sized job's pilot, an adaptive
    /// or guided job's first round), a pure function of its spec.
    pub(super) fn initial_units(
        &self,
        spec: &JobSpec,
    ) -> (Vec<UnitSpec>, Option<super::Adaptive>, Option<super::Sizing>, Option<super::Guiding>) {
        let mut guiding = super::Guiding::start(spec);
        let guided = guiding.is_some();
        // An adaptive or guided job sizes its rounds after the first: no pilot.
        let sizing = spec
            .schedule
            .target_unit_seconds
            .map(|t| super::Sizing { target_seconds: t, rest_planned: spec.adaptive().is_some() || guided });
        let (units, adaptive) = match spec.adaptive() {
            None if let Some(g) = &guiding => (g.first_units(spec), None),
            None if sizing.is_some() => {
                let s = &spec.schedule;
                (super::sizing::pilot(spec.width, spec.height, spec.spp as u64, s.tile_size), None)
            }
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
                let (mut a, units) = super::Adaptive::start(spec, self.clock.now());
                a.sums_in_memory = self.adaptive_sums_bytes(spec).is_some();
                (units, Some(a))
            }
        };
        if let Some(g) = guiding.as_mut() {
            g.assign_first(units.len());
        }
        (units, adaptive, sizing, guiding)
    }
}
