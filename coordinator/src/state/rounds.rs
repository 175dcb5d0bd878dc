//! An adaptive job's rounds: planned by kestrel-core's `RoundPlanner` from the job's
//! merged sums (the same planner `kestrel` runs), persisted and leased here.

use super::{Advance, FarmState, JobState, UnitState};
use crate::plan::UnitSpec;
use kestrel_core::adaptive::{Budget, Round, RoundPlanner};
use kestrel_core::job::JobSpec;
use std::time::Instant;

pub struct Adaptive {
    pub planner: RoundPlanner,
    /// Units of the first round, which always complete, even past the deadline.
    pub first_round_units: usize,
    pub deadline_unix_ms: Option<u64>,
    /// For the throughput that sizes budgeted rounds: since when, and from how many samples.
    pub started: Instant,
    pub samples_at_start: u64,
    /// The deadline passed: no more rounds.
    pub expired: bool,
}

/// A round's work as units numbered from `first_index`.
pub(super) fn round_units(round: &Round, per_unit: u32, first_index: usize) -> Vec<UnitSpec> {
    round
        .units(per_unit as u64)
        .into_iter()
        .enumerate()
        .map(|(i, (tile, samples))| UnitSpec { index: (first_index + i) as u32, tile, samples })
        .collect()
}

impl Adaptive {
    /// A fresh adaptive job's state and first round (a pure function of its spec).
    pub(super) fn start(spec: &JobSpec, now: Instant) -> (Adaptive, Vec<UnitSpec>) {
        let controls = spec.adaptive().expect("an adaptive job").clone();
        let mut planner = RoundPlanner::new(spec.width, spec.height, controls, spec.variance_factor);
        let units = round_units(&planner.first_round(), spec.schedule.spp_per_unit, 0);
        let a = Adaptive {
            planner,
            first_round_units: units.len(),
            deadline_unix_ms: spec.schedule.deadline_unix_ms,
            started: now,
            samples_at_start: 0,
            expired: false,
        };
        (a, units)
    }
}

impl FarmState {
    /// A job whose units are all settled: plan its next round, or finish it.
    pub(super) fn advance(&mut self, seq: u64) -> Advance {
        let (now, now_ms, max_units) = (self.clock.now(), self.clock.unix_ms(), self.config.max_units);
        let job = self.jobs.get_mut(&seq).expect("a known job");
        let Some(a) = job.adaptive.as_mut() else {
            job.state = JobState::Finishing;
            return Advance::Complete(job.id.clone());
        };
        let budget = match a.deadline_unix_ms {
            None => Budget::Unlimited,
            Some(_) if a.expired => Budget::Spent,
            Some(deadline) => Budget::from_throughput(
                (deadline as f64 - now_ms as f64) / 1000.0,
                (job.samples_done - a.samples_at_start) as f64,
                (now - a.started).as_secs_f64(),
            ),
        };
        let accum = job.accum.as_ref().expect("adaptive jobs keep their sums");
        let round = match a.planner.next_round(accum, budget) {
            Ok(r) => r,
            Err(why) => {
                let error = a.planner.estimated_error();
                tracing::info!(job = %job.id, rounds = a.planner.rounds(), estimated_error = error, why = why.describe(), "adaptive job done");
                job.state = JobState::Finishing;
                return Advance::Complete(job.id.clone());
            }
        };
        let estimated_error = a.planner.estimated_error();
        let units = round_units(&round, job.spec.schedule.spp_per_unit, job.units.len());
        if (job.units.len() + units.len()) as u64 > max_units {
            tracing::warn!(job = %job.id, units = job.units.len(), max_units, "adaptive job stopped at the unit limit");
            job.state = JobState::Finishing;
            return Advance::Complete(job.id.clone());
        }
        job.extend(&units);
        tracing::info!(job = %job.id, round = round.number, units = units.len(), estimated_error, "round planned");
        Advance::Round { job: job.id.clone(), round: round.number, units }
    }

    /// Restored adaptive jobs whose planned units are all settled: plan what follows.
    pub fn resume_settled(&mut self) -> Vec<Advance> {
        let settled: Vec<u64> = self
            .jobs
            .values()
            .filter(|j| j.adaptive.is_some() && j.state.is_live() && j.settled())
            .map(|j| j.seq)
            .collect();
        settled.into_iter().map(|s| self.advance(s)).collect()
    }

    /// Past a budgeted job's deadline, units not yet leased (beyond the first round)
    /// are skipped; a job left with nothing in flight finishes.
    pub fn enforce_deadlines(&mut self) -> Vec<Advance> {
        let now_ms = self.clock.unix_ms();
        let mut due = Vec::new();
        for job in self.jobs.values_mut() {
            if !job.state.is_live() {
                continue;
            }
            let Some(a) = job.adaptive.as_mut() else { continue };
            if a.deadline_unix_ms.is_none_or(|d| now_ms < d) {
                continue;
            }
            a.expired = true;
            let mut skipped = 0;
            for s in job.unit_state.iter_mut().skip(a.first_round_units) {
                if *s == UnitState::Pending {
                    *s = UnitState::Skipped;
                    skipped += 1;
                }
            }
            job.units_skipped += skipped;
            if skipped > 0 {
                tracing::info!(job = %job.id, skipped, "time budget spent, unleased units skipped");
            }
            if job.settled() && job.leasable == job.units.len() {
                due.push(job.seq);
            }
        }
        due.into_iter().map(|s| self.advance(s)).collect()
    }
}
