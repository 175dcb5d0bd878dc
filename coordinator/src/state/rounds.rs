//! An adaptive job's rounds: planned by kestrel-core's `RoundPlanner` from the job's
//! merged sums (the same planner `kestrel` runs), persisted and leased here.

use super::{Advance, FarmState, JobState, UnitState};
use crate::plan::UnitSpec;
use kestrel_core::adaptive::{Budget, Round, RoundPlanner, StopReason};
use kestrel_core::job::JobSpec;
use std::time::Instant;

/// An adaptive job's round being planned, outside the state's lock.
pub struct Planning {
    pub job: String,
    planner: RoundPlanner,
    /// The job's sums, or None for a job that keeps none in memory (planned from its
    /// stored partials: `stored` lists them).
    sums: Option<kestrel_core::film::Block>,
    budget: Budget,
    /// Committed units: (index, tile, block), for planning from stored partials.
    pub stored: Vec<(u32, kestrel_core::film::Rect, kestrel_core::film::Rect)>,
    pub width: u32,
    pub height: u32,
    pub variance_factor: f64,
}

impl Planning {
    /// The next round from the sums in memory (None: the job keeps none, use
    /// [`Self::plan_from`] with estimates from its stored partials).
    pub fn plan(&mut self) -> Option<Result<Round, StopReason>> {
        let sums = self.sums.as_ref()?;
        Some(self.planner.next_round(sums, self.budget))
    }

    /// The next round from each tile's estimated relative MSE.
    pub fn plan_from(&mut self, tile_mse: &[f64]) -> Result<Round, StopReason> {
        self.planner.next_round_from(tile_mse, self.budget)
    }

    /// The tiles whose estimates [`Self::plan_from`] takes, in order.
    pub fn rects(&self) -> &[kestrel_core::film::Rect] {
        self.planner.rects()
    }
}

pub struct Adaptive {
    pub planner: RoundPlanner,
    /// Its next round is being planned outside the lock (its sums are out).
    pub planning: bool,
    /// It keeps its sums in memory (else it plans from its stored partials).
    pub sums_in_memory: bool,
    /// Units of the first round, which always complete, even past the deadline.
    pub first_round_units: usize,
    pub deadline_unix_ms: Option<u64>,
    /// For the throughput that sizes budgeted rounds: since when, and from how many samples.
    pub started: Instant,
    pub samples_at_start: u64,
    /// The deadline passed: no more rounds.
    pub expired: bool,
    /// (seconds since submission, estimated relative error) after each settled round.
    pub history: Vec<(f64, f64)>,
}

/// A round's work as units numbered from `first_index` (neighbouring tiles with the same
/// range sharing a unit, `Round::shared_units`).
pub(super) fn round_units(round: &Round, per_unit: u32, first_index: usize) -> Vec<UnitSpec> {
    round
        .shared_units(per_unit as u64)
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
            planning: false,
            sums_in_memory: true,
            history: Vec::new(),
        };
        (a, units)
    }
}

impl FarmState {
    /// A job whose units are all settled: finish it, or, for an adaptive job, have its
    /// next round planned ([`Advance::Plan`]; the planning reads the whole image, so it
    /// runs outside the state's lock: [`Self::begin_planning`], then
    /// [`Self::finish_planning`]).
    pub(super) fn advance(&mut self, seq: u64) -> Advance {
        if let Some(g) = self.jobs[&seq].guiding.as_ref() {
            if g.learning {
                return Advance::Plan(String::new()); // that learning decides
            }
            if self.jobs[&seq].adaptive.is_none() {
                return self.advance_guided(seq);
            }
        }
        if self.jobs[&seq].awaits_rest() {
            return self.plan_rest(seq);
        }
        let job = self.jobs.get_mut(&seq).expect("a known job");
        match job.adaptive.as_mut() {
            Some(a) if !a.planning => {
                a.planning = true;
                Advance::Plan(job.id.clone())
            }
            // Being planned already (a deadline passed meanwhile): that planning decides.
            Some(_) => Advance::Plan(String::new()),
            None => {
                job.state = JobState::Finishing;
                Advance::Complete(job.id.clone())
            }
        }
    }

    /// What planning an adaptive job's next round needs, taken out of the state: its
    /// planner, its sums and the time left. None if the job is not waiting for a plan.
    pub fn begin_planning(&mut self, id: &str) -> Option<Planning> {
        let (now, now_ms) = (self.clock.now(), self.clock.unix_ms());
        let job = self.job_mut(id)?;
        let a = job.adaptive.as_ref().filter(|a| a.planning)?;
        let budget = match a.deadline_unix_ms {
            None => Budget::Unlimited,
            Some(_) if a.expired => Budget::Spent,
            Some(deadline) => Budget::from_throughput(
                (deadline as f64 - now_ms as f64) / 1000.0,
                (job.samples_done - a.samples_at_start) as f64,
                (now - a.started).as_secs_f64(),
            ),
        };
        let planner = a.planner.clone();
        // Taken, not copied (it can be a gigabyte); nothing reads it until it is back.
        let sums = job.accum.take();
        let stored = if sums.is_some() { Vec::new() } else { job.committed_blocks() };
        let (width, height, variance_factor) = (job.spec.width, job.spec.height, job.spec.variance_factor);
        Some(Planning { job: id.to_string(), planner, sums, budget, stored, width, height, variance_factor })
    }

    /// Put a planned round into its job: its units (not leasable until the round is
    /// durable), or the job's end.
    pub fn finish_planning(&mut self, p: Planning, round: Result<Round, StopReason>) -> Advance {
        let (max_units, now) = (self.config.max_units, self.clock.now());
        let Some(job) = self.job_mut(&p.job) else { return Advance::Plan(String::new()) };
        job.accum = p.sums;
        let since = (now - job.submitted).as_secs_f64();
        let a = job.adaptive.as_mut().expect("adaptive");
        a.planning = false;
        a.planner = p.planner;
        a.history.push((since, a.planner.estimated_error()));
        if !job.state.is_live() {
            // Cancelled or failed while it was being planned.
            return Advance::Plan(String::new());
        }
        let estimated_error = a.planner.estimated_error();
        let round = match round {
            Ok(r) => r,
            Err(why) => {
                tracing::info!(job = %job.id, rounds = a.planner.rounds(), estimated_error, why = why.describe(), "adaptive job done");
                job.state = JobState::Finishing;
                return Advance::Complete(job.id.clone());
            }
        };
        let room = max_units.saturating_sub(job.units.len() as u64);
        let per_unit = super::sizing::round_spp_per_unit(
            job.sizing.as_ref(),
            job.measured,
            &round.ranges,
            kestrel_core::adaptive::ADAPTIVE_TILE,
            job.spec.schedule.spp_per_unit,
            room,
        );
        let units = round_units(&round, per_unit, job.units.len());
        if (job.units.len() + units.len()) as u64 > max_units {
            tracing::warn!(job = %job.id, units = job.units.len(), max_units, "adaptive job stopped at the unit limit");
            job.state = JobState::Finishing;
            return Advance::Complete(job.id.clone());
        }
        tracing::info!(job = %job.id, round = round.number, units = units.len(), estimated_error, "round planned");
        if let Some(g) = job.guiding.as_mut() {
            // A guided job's round follows a guide learned from the round before:
            // built first, then the round's units join the job.
            g.pending = Some((round.number, units));
            g.learning = true;
            return Advance::Learn(job.id.clone());
        }
        job.extend(&units);
        Advance::Round { job: job.id.clone(), round: round.number, units }
    }

    /// Plan a settled job's round here and now, under the caller's hold of the state
    /// (the rules' unit tests; the service plans outside its lock).
    pub fn plan_now(&mut self, advance: Advance) -> Advance {
        let Advance::Plan(id) = advance else { return advance };
        let Some(mut p) = self.begin_planning(&id) else { return Advance::Plan(id) };
        let round = p.plan().expect("the rules' tests keep sums in memory");
        self.finish_planning(p, round)
    }

    /// Restored adaptive or sized jobs whose planned units are all settled: plan what
    /// follows.
    pub fn resume_settled(&mut self) -> Vec<Advance> {
        let settled: Vec<u64> = self
            .jobs
            .values()
            .filter(|j| {
                (j.adaptive.is_some() || j.awaits_rest() || j.guiding.is_some()) && j.state.is_live() && j.settled()
            })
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
            let planning = a.planning;
            if job.settled() && job.unrecorded.is_empty() && !planning {
                due.push(job.seq);
            }
        }
        due.into_iter().map(|s| self.advance(s)).collect()
    }
}
