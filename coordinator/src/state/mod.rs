//! The coordinator's job, lease and worker state: plain Rust, no network, no disk, so
//! that planning, leasing, expiry and merging are unit-tested directly. The
//! application layer (`app.rs`) puts it together with the durable store.
//!
//! One `FarmState` behind one lock, its methods split by responsibility:
//! - `admission`: what a job may ask for, and its first units;
//! - `job`: one job's units and their queue;
//! - `leases`: handing units out, heartbeats, expiry, results, failures, cancelling;
//! - `workers`: the worker registry and quarantine;
//! - `rounds`: an adaptive job's rounds (planned by kestrel-core's `RoundPlanner`);
//! - `guiding`: a guided job's learning rounds and their guides;
//! - `sizing`: units sized to a target time from the job's measured speed;
//! - `restore`: bringing jobs back from the durable store;
//! - `status`: what `status` reports.
//!
//! A unit is Pending, Leased (to one worker, under one lease id, until a deadline the
//! worker's heartbeats push back) or Done. A result is accepted only for the lease
//! that currently holds the unit: a late or duplicate result for a unit already
//! committed, or from a lease that expired and was handed to someone else, is
//! discarded, so no region is ever counted twice.

mod admission;
mod guiding;
mod job;
mod leases;
mod restore;
mod rounds;
mod sizing;
mod status;
mod workers;

#[cfg(test)]
mod guiding_tests;
#[cfg(test)]
pub(crate) mod tests;

pub use guiding::{Guiding, Learned, Learning};
pub use job::{Job, JobState, UnitState};
pub use rounds::{Adaptive, Planning};
pub use sizing::{Measured, Sizing, PILOT_SPP, PILOT_TILES};
pub use workers::Worker;

use crate::clock::Clock;
use crate::plan::UnitSpec;
use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

#[derive(Debug, Clone)]
pub struct FarmConfig {
    pub lease_seconds: f64,
    pub heartbeat_seconds: f64,
    pub default_tile: u32,
    pub default_spp_per_unit: u32,
    /// Attempts per unit before the job fails.
    pub max_attempts: u32,
    /// Failures before a worker is quarantined (no more leases).
    pub quarantine_after: u32,
    /// Largest resolution x spp a job may ask for.
    pub max_samples: u64,
    /// Most work units one job may be planned into (each costs ~100 bytes of state).
    pub max_units: u64,
    /// Most memory one job's state may take (its units, and an adaptive job's sums).
    pub max_job_bytes: u64,
    /// An adaptive job whose sums would take more keeps none in memory: its rounds are
    /// planned, band by band, from its stored partials.
    pub max_adaptive_sums_bytes: u64,
    /// Jobs that set neither a unit size nor a target of their own have their units
    /// sized to take about this many seconds (None: `default_spp_per_unit`).
    pub target_unit_seconds: Option<f64>,
}

impl FarmConfig {
    /// Refuse settings that cannot mean anything (NaN, infinite, zero, absurd).
    pub fn validate(&self) -> Result<(), String> {
        let seconds = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 && v <= 7.0 * 86400.0 {
                Ok(())
            } else {
                Err(format!("{name} {v} is not a number of seconds in (0, one week]"))
            }
        };
        seconds("lease seconds", self.lease_seconds)?;
        seconds("heartbeat seconds", self.heartbeat_seconds)?;
        if let Some(t) = self.target_unit_seconds {
            if !(t.is_finite() && t > 0.0 && t <= kestrel_core::job::MAX_UNIT_SECONDS) {
                return Err(format!("target unit seconds {t} is not in (0, {}]", kestrel_core::job::MAX_UNIT_SECONDS));
            }
        }
        if self.heartbeat_seconds >= self.lease_seconds {
            return Err(format!(
                "heartbeat seconds {} must be shorter than the lease ({} s)",
                self.heartbeat_seconds, self.lease_seconds
            ));
        }
        for (name, v, max) in [
            ("default tile", self.default_tile as u64, kestrel_core::job::MAX_EDGE as u64),
            ("default spp per unit", self.default_spp_per_unit as u64, u32::MAX as u64),
            ("max attempts", self.max_attempts as u64, 1000),
            ("quarantine after", self.quarantine_after as u64, u32::MAX as u64),
            ("max samples", self.max_samples, u64::MAX),
            ("max units", self.max_units, u32::MAX as u64),
            ("max job bytes", self.max_job_bytes, u64::MAX),
        ] {
            if v == 0 || v > max {
                return Err(format!("{name} {v} is not in 1..={max}"));
            }
        }
        Ok(())
    }
}

impl Default for FarmConfig {
    fn default() -> Self {
        FarmConfig {
            lease_seconds: 60.0,
            heartbeat_seconds: 2.0,
            default_tile: 64,
            default_spp_per_unit: 64,
            max_attempts: 3,
            quarantine_after: 3,
            max_samples: 1 << 40,
            max_units: 1 << 22,
            max_job_bytes: 8 << 30,
            max_adaptive_sums_bytes: 1 << 30,
            target_unit_seconds: None,
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Reject {
    #[error("unknown worker {0}")]
    UnknownWorker(String),
    #[error("no job {0}")]
    UnknownJob(String),
    #[error("lease {0} is not current (expired, reassigned or already committed)")]
    StaleLease(u64),
    #[error("invalid partial: {0}")]
    Invalid(String),
    #[error("{0}")]
    BadJob(String),
    /// The durable store failed: nothing was accepted.
    #[error("{0}")]
    Storage(String),
}

/// What a job needs after its units settled.
#[derive(Debug, PartialEq)]
pub enum Advance {
    /// An adaptive job's next round needs planning (an empty id: nothing to do).
    Plan(String),
    /// A new round: make it durable, then call [`FarmState::activate`].
    Round { job: String, round: u32, units: Vec<UnitSpec> },
    /// Nothing more to render: the image is ready to be written.
    Complete(String),
    /// A guided job's round settled: its next guide needs building
    /// ([`FarmState::begin_learning`], then [`FarmState::finish_learning`]).
    Learn(String),
}

/// What a completed unit did to its job.
#[derive(Debug, PartialEq)]
pub enum Committed {
    Unit,
    /// The last unit: the job's image is ready to be written.
    JobComplete(String),
    /// The last unit of an adaptive job's round: the next round needs making durable.
    Round(Advance),
}

/// A unit of a job, as leases name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct UnitRef {
    job: u64,
    unit: usize,
}

pub struct FarmState {
    pub config: FarmConfig,
    clock: Arc<dyn Clock>,
    /// By sequence number, which orders submissions.
    jobs: BTreeMap<u64, Job>,
    ids: HashMap<String, u64>,
    pub workers: HashMap<String, Worker>,
    /// Current leases.
    leases: HashMap<u64, UnitRef>,
    next_lease: u64,
    next_seq: u64,
    next_worker: u64,
    /// This run's boot number: worker and lease ids carry it, so ids handed out before
    /// a restart can never be mistaken for new ones.
    boot: u64,
    /// This data dir's random name, in every job id: ids are unique across data dirs
    /// and (with the sequence number the store keeps) across lifetimes, so no worker's
    /// cache or client can mistake a new job for an old one.
    site: String,
    /// Jobs that failed since the last drain, for the durable store: (job, error).
    pub failed_jobs: Vec<(String, String)>,
    /// Guide files rebuilt by a restore, for the store (it may have lost them).
    pub restored_files: Vec<(crate::model::BundleFile, Vec<u8>)>,
    /// Events since start, for `/metrics`.
    pub counters: crate::metrics::Counters,
}

impl FarmState {
    pub fn new(config: FarmConfig, clock: Arc<dyn Clock>, boot: u64, site: &str) -> Self {
        FarmState {
            config,
            clock,
            jobs: BTreeMap::new(),
            ids: HashMap::new(),
            workers: HashMap::new(),
            leases: HashMap::new(),
            next_lease: (boot << 32) | 1,
            next_seq: 1,
            next_worker: 1,
            boot,
            site: site.to_string(),
            failed_jobs: Vec::new(),
            restored_files: Vec::new(),
            counters: Default::default(),
        }
    }

    pub fn job(&self, id: &str) -> Option<&Job> {
        self.ids.get(id).and_then(|s| self.jobs.get(s))
    }

    pub(crate) fn job_mut(&mut self, id: &str) -> Option<&mut Job> {
        self.ids.get(id).and_then(|s| self.jobs.get_mut(s))
    }

    pub fn jobs(&self) -> impl Iterator<Item = &Job> {
        self.jobs.values()
    }

    fn insert_job(&mut self, job: Job) {
        self.next_seq = self.next_seq.max(job.seq + 1);
        self.ids.insert(job.id.clone(), job.seq);
        self.jobs.insert(job.seq, job);
    }

    /// A job that could not be made durable is taken back (it was never leasable).
    pub fn forget_job(&mut self, id: &str) {
        if let Some(seq) = self.ids.remove(id) {
            self.jobs.remove(&seq);
            self.leases.retain(|_, r| r.job != seq);
        }
    }

    /// A job's units planned so far are durable: they may be leased.
    pub fn activate(&mut self, job: &str) {
        if let Some(j) = self.job_mut(job) {
            j.record(0..j.units.len());
        }
    }

    /// Some of a job's units are durable (a round, the rest of a drained unit).
    pub fn activate_units(&mut self, job: &str, units: std::ops::Range<usize>) {
        if let Some(j) = self.job_mut(job) {
            j.record(units);
        }
    }

    /// Jobs that ended at least `age` ago.
    pub fn ended_before(&self, age: std::time::Duration) -> Vec<String> {
        let now = self.clock.now();
        self.jobs
            .values()
            .filter(|j| j.state.is_final() && j.finished.is_some_and(|t| now.saturating_duration_since(t) >= age))
            .map(|j| j.id.clone())
            .collect()
    }

    /// Jobs whose units are all committed but whose image is not written yet.
    pub fn finishing_jobs(&self) -> Vec<String> {
        self.jobs.values().filter(|j| j.state == JobState::Finishing).map(|j| j.id.clone()).collect()
    }

    pub fn mark_done(&mut self, id: &str, ok: Result<(), String>) {
        let now = self.clock.now();
        if let Some(job) = self.job_mut(id) {
            job.finished = Some(now);
            match ok {
                Ok(()) => job.state = JobState::Done,
                Err(e) => {
                    job.state = JobState::Failed;
                    job.error = e;
                }
            }
            tracing::info!(job = id, state = job.state.name(), "job finished");
        }
    }
}
