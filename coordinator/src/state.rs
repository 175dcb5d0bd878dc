//! The coordinator's job, lease and worker state: plain Rust, no network, so that
//! planning, leasing, expiry and merging are unit-tested directly.
//!
//! A unit is Pending, Leased (to one worker, under one lease id, until a deadline the
//! worker's heartbeats push back) or Done. A result is accepted only for the lease
//! that currently holds the unit: a late or duplicate result for a unit already
//! committed, or from a lease that expired and was handed to someone else, is
//! discarded, so no region is ever counted twice.

use crate::plan::{plan, UnitSpec};
use kestrel_core::adaptive::{self, Controls, ADAPTIVE_TILE};
use kestrel_core::film::wire::PartialBounds;
use kestrel_core::film::{Block, Rect};
use kestrel_proto::v1;
use std::collections::HashMap;
use std::time::{Duration, Instant};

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
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum UnitState {
    Pending,
    Leased {
        lease: u64,
        worker: String,
        deadline: Instant,
    },
    Done,
    /// Planned, but the job's time budget ran out before it was leased.
    Skipped,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JobState {
    Queued,
    Running,
    /// All units merged; the image is being written.
    Finishing,
    Done,
    Failed,
    Cancelled,
}

impl JobState {
    pub fn name(self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Running => "running",
            JobState::Finishing => "finishing",
            JobState::Done => "done",
            JobState::Failed => "failed",
            JobState::Cancelled => "cancelled",
        }
    }
    pub fn is_final(self) -> bool {
        matches!(self, JobState::Done | JobState::Failed | JobState::Cancelled)
    }
}

pub struct Job {
    pub id: String,
    pub seq: u64,
    pub spec: v1::JobSpec,
    pub files: Vec<v1::BundleFile>,
    pub units: Vec<UnitSpec>,
    pub unit_state: Vec<UnitState>,
    pub attempts: Vec<u32>,
    /// Workers a unit failed on: it is retried elsewhere while another worker can take it.
    pub failed_on: Vec<Vec<String>>,
    /// The merged sums, kept in memory only for adaptive jobs (their rounds are planned
    /// from them); other jobs' images are developed from the stored partials at the end.
    pub accum: Option<Block>,
    /// Every unit below this index has been leased at least once.
    cursor: usize,
    /// Units put back in the queue (expired, failed, dropped), lowest first.
    requeued: std::collections::BTreeSet<usize>,
    pub state: JobState,
    pub error: String,
    pub submitted: Instant,
    pub finished: Option<Instant>,
    pub units_done: u32,
    pub units_skipped: u32,
    pub samples_done: u64,
    /// Units below this index may be leased; a new round's units become leasable once
    /// the round is durable, so a committed unit is always one the store can name.
    pub leasable: usize,
    pub adaptive: Option<Adaptive>,
}

/// The rounds of an adaptive job (see kestrel-core's `adaptive` module).
pub struct Adaptive {
    pub controls: Controls,
    pub rects: Vec<Rect>,
    /// Samples per pixel of each tile once every planned round is done.
    pub counts: Vec<u64>,
    pub rounds: u32,
    /// Units of the first round, which always complete, even past the deadline.
    pub first_round_units: usize,
    pub deadline_unix_ms: Option<u64>,
    /// For the throughput that sizes budgeted rounds: since when, and from how many samples.
    pub started: Instant,
    pub samples_at_start: u64,
    /// The image's estimated relative standard error after the last settled round.
    pub estimated_error: f64,
    /// The deadline passed: no more rounds.
    pub expired: bool,
}

impl Job {
    /// A job with every unit pending. Only an adaptive job keeps its sums in memory.
    fn new(
        id: String,
        seq: u64,
        spec: v1::JobSpec,
        files: Vec<v1::BundleFile>,
        units: Vec<UnitSpec>,
        adaptive: Option<Adaptive>,
        now: Instant,
    ) -> Job {
        let n = units.len();
        Job {
            id,
            seq,
            accum: adaptive.is_some().then(|| Block::new(Rect { x0: 0, y0: 0, w: spec.width, h: spec.height })),
            cursor: 0,
            requeued: Default::default(),
            spec,
            files,
            units,
            unit_state: vec![UnitState::Pending; n],
            attempts: vec![0; n],
            failed_on: vec![Vec::new(); n],
            state: JobState::Queued,
            error: String::new(),
            submitted: now,
            finished: None,
            units_done: 0,
            units_skipped: 0,
            samples_done: 0,
            leasable: n,
            adaptive,
        }
    }

    fn settled(&self) -> bool {
        (self.units_done + self.units_skipped) as usize == self.units.len()
    }

    /// Put a unit back in the queue.
    fn requeue(&mut self, unit: usize) {
        self.unit_state[unit] = UnitState::Pending;
        self.requeued.insert(unit);
    }

    /// The lowest pending unit this worker may take (one that failed on it only if no
    /// other worker could take it instead), in O(log n) but for units that failed.
    fn next_pending(&mut self, worker: &str, others: &[&String]) -> Option<usize> {
        let acceptable = |failed_on: &[String]| {
            !failed_on.iter().any(|w| w == worker) || others.iter().all(|o| failed_on.contains(o))
        };
        let mut stale = Vec::new();
        let mut found = None;
        for &u in &self.requeued {
            if self.unit_state[u] != UnitState::Pending || u >= self.leasable {
                stale.push(u);
            } else if acceptable(&self.failed_on[u]) {
                found = Some(u);
                break;
            }
        }
        for u in stale {
            self.requeued.remove(&u);
        }
        if let Some(u) = found {
            self.requeued.remove(&u);
            return Some(u);
        }
        while self.cursor < self.leasable {
            let u = self.cursor;
            self.cursor += 1;
            if self.unit_state[u] == UnitState::Pending {
                return Some(u);
            }
        }
        None
    }
}

/// What a job needs after its units settled.
#[derive(Debug, PartialEq)]
pub enum Advance {
    /// A new round: make it durable, then call [`FarmState::activate`].
    Round { job: String, round: u32, units: Vec<UnitSpec> },
    /// Nothing more to render: the image is ready to be written.
    Complete(String),
}

/// Milliseconds since the Unix epoch.
pub fn unix_ms() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
}

/// The adaptive controls a job asks for, if any.
pub fn controls_of(spec: &v1::JobSpec) -> Option<Controls> {
    if spec.target_error.is_none() && spec.time_budget_seconds.is_none() {
        return None;
    }
    Some(Controls {
        target_error: spec.target_error,
        time_budget: spec.time_budget_seconds,
        max_spp: if spec.max_spp == 0 { adaptive::DEFAULT_MAX_SPP } else { spec.max_spp },
    })
}

/// Units that take each tile from `counts` to `next` samples, `per_unit` at a time.
fn round_units(rects: &[Rect], counts: &[u64], next: &[u64], per_unit: u64, first_index: usize) -> Vec<UnitSpec> {
    let mut out = Vec::new();
    for ((r, &n), &m) in rects.iter().zip(counts).zip(next) {
        let mut s = n;
        while s < m {
            let e = (s + per_unit.max(1)).min(m);
            out.push(UnitSpec { index: (first_index + out.len()) as u32, tile: *r, samples: s..e });
            s = e;
        }
    }
    out
}

/// A job's units as first planned (all of them, or an adaptive job's first round),
/// a pure function of its spec.
fn initial_units(spec: &v1::JobSpec, controls: Option<Controls>, now: Instant) -> (Vec<UnitSpec>, Option<Adaptive>) {
    match controls {
        None => {
            (plan(spec.width, spec.height, spec.resolved_spp as u64, spec.tile_size, spec.spp_per_unit as u64), None)
        }
        Some(c) => {
            let (a, u) = first_round(spec, c, now);
            (u, Some(a))
        }
    }
}

/// A fresh adaptive job's state and first round (a pure function of its spec).
fn first_round(spec: &v1::JobSpec, controls: Controls, now: Instant) -> (Adaptive, Vec<UnitSpec>) {
    let rects = kestrel_core::render::tiles(Rect { x0: 0, y0: 0, w: spec.width, h: spec.height }, ADAPTIVE_TILE);
    let zero = vec![0; rects.len()];
    let next = adaptive::next_counts(&zero, &rects, &vec![f64::INFINITY; rects.len()], f64::INFINITY, &controls)
        .expect("a first round always exists");
    let units = round_units(&rects, &zero, &next, spec.spp_per_unit as u64, 0);
    let a = Adaptive {
        controls,
        first_round_units: units.len(),
        rects,
        counts: next,
        rounds: 1,
        deadline_unix_ms: (spec.deadline_unix_ms > 0).then_some(spec.deadline_unix_ms),
        started: now,
        samples_at_start: 0,
        estimated_error: 0.0,
        expired: false,
    };
    (a, units)
}

pub struct Worker {
    pub id: String,
    pub name: String,
    pub threads: u32,
    pub last_heartbeat: Instant,
    pub units_done: u32,
    pub samples_done: u64,
    pub busy_seconds: f64,
    pub failures: u32,
    pub quarantined: bool,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Reject {
    #[error("unknown worker {0}")]
    UnknownWorker(String),
    #[error("lease {0} is not current (expired, reassigned or already committed)")]
    StaleLease(u64),
    #[error("invalid partial: {0}")]
    Invalid(String),
    #[error("{0}")]
    BadJob(String),
}

pub struct FarmState {
    pub config: FarmConfig,
    pub jobs: Vec<Job>,
    pub workers: HashMap<String, Worker>,
    /// Current leases: lease id -> (job index, unit index).
    leases: HashMap<u64, (usize, usize)>,
    next_lease: u64,
    next_seq: u64,
    next_worker: u64,
    /// This run's boot number: worker and lease ids carry it, so ids handed out before
    /// a restart can never be mistaken for new ones.
    boot: u64,
    /// Jobs that failed since the last drain, for the durable store: (job, error).
    pub failed_jobs: Vec<(String, String)>,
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

impl FarmState {
    pub fn new(config: FarmConfig) -> Self {
        Self::with_boot(config, 0)
    }

    pub fn with_boot(config: FarmConfig, boot: u64) -> Self {
        FarmState {
            config,
            jobs: Vec::new(),
            workers: HashMap::new(),
            leases: HashMap::new(),
            next_lease: (boot << 32) | 1,
            next_seq: 1,
            next_worker: 1,
            boot,
            failed_jobs: Vec::new(),
        }
    }

    /// Bring back a job from the durable store: its committed units are done and their
    /// partials merged (by `partial`), the rest will be leased again.
    #[allow(clippy::too_many_arguments)]
    pub fn restore_job(
        &mut self,
        id: &str,
        seq: u64,
        header: v1::SubmitHeader,
        state: &str,
        error: &str,
        committed: &[u32],
        rounds: &[Vec<UnitSpec>],
        partial: impl Fn(u32) -> Result<Block, String>,
        present: impl Fn(u32, Rect) -> bool,
    ) -> Result<(), String> {
        let spec = header.job.ok_or("stored job without a spec")?;
        let now = Instant::now();
        let (mut units, mut adaptive) = initial_units(&spec, controls_of(&spec), now);
        // Later rounds exactly as they were planned.
        if let Some(a) = adaptive.as_mut() {
            for round in rounds {
                for u in round {
                    if u.index as usize != units.len() {
                        return Err(format!("job {id}: stored round out of order at unit {}", u.index));
                    }
                    let t = a.rects.iter().position(|r| *r == u.tile).ok_or("stored unit on an unknown tile")?;
                    a.counts[t] = a.counts[t].max(u.samples.end);
                    units.push(u.clone());
                }
                a.rounds += 1;
            }
        }
        let n = units.len();
        let state = match state {
            "done" => JobState::Done,
            "failed" => JobState::Failed,
            "cancelled" => JobState::Cancelled,
            _ => JobState::Queued,
        };
        // A job that ended needs neither its rounds nor its sums again.
        let adaptive = if state.is_final() { None } else { adaptive };
        let mut job = Job::new(id.to_string(), seq, spec, header.files, units, adaptive, now);
        job.state = state;
        job.error = error.to_string();
        if !job.state.is_final() {
            for &u in committed {
                let u = u as usize;
                if u >= n || job.unit_state[u] == UnitState::Done {
                    continue;
                }
                match job.accum.as_mut() {
                    Some(accum) => accum.merge(&partial(u as u32)?),
                    None => {
                        // Only its presence matters now; it is read when the image is made.
                        if !present(u as u32, Self::expected_block(&job, u)) {
                            tracing::warn!(
                                job = id,
                                unit = u,
                                "committed unit's partial is missing or damaged; it will be rendered again"
                            );
                            continue;
                        }
                    }
                }
                job.unit_state[u] = UnitState::Done;
                job.units_done += 1;
                job.samples_done += job.units[u].tile.area() * (job.units[u].samples.end - job.units[u].samples.start);
            }
            if let Some(a) = job.adaptive.as_mut() {
                a.samples_at_start = job.samples_done;
            }
            job.requeued = (0..n).filter(|&u| job.unit_state[u] == UnitState::Pending).collect();
            job.cursor = n;
            if job.settled() && job.adaptive.is_none() {
                job.state = JobState::Finishing;
            } else if job.units_done > 0 {
                job.state = JobState::Running;
            }
        }
        tracing::info!(job = id, state = job.state.name(), units = n, committed = job.units_done, "job restored");
        self.next_seq = self.next_seq.max(seq + 1);
        self.jobs.push(job);
        Ok(())
    }

    /// Restored adaptive jobs whose planned units are all settled: plan what follows.
    pub fn resume_settled(&mut self) -> Vec<Advance> {
        let settled: Vec<usize> = (0..self.jobs.len())
            .filter(|&i| {
                let j = &self.jobs[i];
                j.adaptive.is_some() && matches!(j.state, JobState::Queued | JobState::Running) && j.settled()
            })
            .collect();
        settled.into_iter().map(|ji| self.advance(ji)).collect()
    }

    /// A job whose units are all settled: plan its next round, or finish it.
    fn advance(&mut self, ji: usize) -> Advance {
        let job = &mut self.jobs[ji];
        let Some(a) = job.adaptive.as_mut() else {
            job.state = JobState::Finishing;
            return Advance::Complete(job.id.clone());
        };
        let factor = job.spec.variance_factor.clamp(1e-6, 1.0);
        let accum = job.accum.as_ref().expect("adaptive jobs keep their sums");
        let eps = adaptive::block_eps(accum);
        let tile_mse = adaptive::estimated_rel_mse(accum, &a.rects, factor, eps);
        let image_mse = adaptive::area_mean(&a.rects, &tile_mse);
        a.estimated_error = image_mse.sqrt();
        let mut next = adaptive::next_counts(&a.counts, &a.rects, &tile_mse, image_mse, &a.controls);
        if let (Some(n), Some(deadline)) = (&next, a.deadline_unix_ms) {
            let now = unix_ms();
            let elapsed = a.started.elapsed().as_secs_f64();
            let samples = (job.samples_done - a.samples_at_start) as f64;
            next = if now >= deadline || a.expired {
                None
            } else if samples > 0.0 && elapsed > 0.0 {
                let affordable = 0.95 * (deadline - now) as f64 / 1000.0 * samples / elapsed;
                adaptive::fit_to_budget(&a.counts, n, &a.rects, affordable)
            } else {
                Some(n.clone())
            };
        }
        let Some(next) = next else {
            tracing::info!(job = %job.id, rounds = a.rounds, estimated_error = a.estimated_error, "adaptive job converged or out of time");
            job.state = JobState::Finishing;
            return Advance::Complete(job.id.clone());
        };
        let units = round_units(&a.rects, &a.counts, &next, job.spec.spp_per_unit as u64, job.units.len());
        a.counts = next;
        a.rounds += 1;
        let k = units.len();
        job.units.extend(units.iter().cloned());
        job.unit_state.extend(std::iter::repeat_n(UnitState::Pending, k));
        job.attempts.extend(std::iter::repeat_n(0, k));
        job.failed_on.extend(std::iter::repeat_n(Vec::new(), k));
        tracing::info!(job = %job.id, round = a.rounds, units = k, estimated_error = a.estimated_error, "round planned");
        Advance::Round { job: job.id.clone(), round: a.rounds, units }
    }

    /// A round is durable: its units may be leased.
    pub fn activate(&mut self, job: &str) {
        if let Some(ji) = self.job_index(job) {
            self.jobs[ji].leasable = self.jobs[ji].units.len();
        }
    }

    /// Past a budgeted job's deadline, units not yet leased (beyond the first round)
    /// are skipped; a job left with nothing in flight finishes.
    pub fn enforce_deadlines(&mut self, now_unix_ms: u64) -> Vec<Advance> {
        let mut out = Vec::new();
        for ji in 0..self.jobs.len() {
            let job = &mut self.jobs[ji];
            if !matches!(job.state, JobState::Queued | JobState::Running) {
                continue;
            }
            let Some(a) = job.adaptive.as_mut() else { continue };
            if a.deadline_unix_ms.is_none_or(|d| now_unix_ms < d) {
                continue;
            }
            a.expired = true;
            let from = a.first_round_units;
            let mut skipped = 0;
            for s in job.unit_state.iter_mut().skip(from) {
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
                out.push(self.advance(ji));
            }
        }
        out
    }

    /// Jobs whose units are all committed but whose image is not written yet.
    pub fn finishing_jobs(&self) -> Vec<String> {
        self.jobs.iter().filter(|j| j.state == JobState::Finishing).map(|j| j.id.clone()).collect()
    }

    /// A job that could not be made durable is taken back.
    pub fn forget_job(&mut self, id: &str) {
        if let Some(ji) = self.job_index(id) {
            self.jobs.remove(ji);
            // Lease entries point into `jobs` by index; rebuild them.
            let mut leases = HashMap::new();
            for (ji, j) in self.jobs.iter().enumerate() {
                for (ui, st) in j.unit_state.iter().enumerate() {
                    if let UnitState::Leased { lease, .. } = st {
                        leases.insert(*lease, (ji, ui));
                    }
                }
            }
            self.leases = leases;
        }
    }

    fn job_index(&self, id: &str) -> Option<usize> {
        self.jobs.iter().position(|j| j.id == id)
    }

    pub fn job(&self, id: &str) -> Option<&Job> {
        self.jobs.iter().find(|j| j.id == id)
    }

    /// Accept a job whose files are already stored. Returns its id and unit count.
    pub fn submit(
        &mut self,
        mut spec: v1::JobSpec,
        files: Vec<v1::BundleFile>,
        now: Instant,
    ) -> Result<(String, u32), Reject> {
        if spec.width == 0 || spec.height == 0 || spec.resolved_spp == 0 {
            return Err(Reject::BadJob("the job has no image size or sample count".into()));
        }
        if spec.width > 1 << 16 || spec.height > 1 << 16 || spec.filter_margin > 8 {
            return Err(Reject::BadJob(format!(
                "image {}x{} (margin {}) is out of range",
                spec.width, spec.height, spec.filter_margin
            )));
        }
        let controls = controls_of(&spec);
        if let Some(c) = &controls {
            c.validate().map_err(Reject::BadJob)?;
            if !(spec.variance_factor > 0.0 && spec.variance_factor <= 1.0) {
                return Err(Reject::BadJob(format!("variance factor {} is not in (0, 1]", spec.variance_factor)));
            }
        }
        let max_spp = controls.as_ref().map_or(spec.resolved_spp as u64, |c| c.max_spp);
        let samples = spec.width as u64 * spec.height as u64 * max_spp;
        if samples > self.config.max_samples {
            return Err(Reject::BadJob(format!(
                "{}x{} at {} spp is {samples} samples, over this coordinator's limit of {}",
                spec.width, spec.height, max_spp, self.config.max_samples
            )));
        }
        if !files.iter().any(|f| f.path == spec.scene_path) {
            return Err(Reject::BadJob(format!("the bundle does not contain the scene file {}", spec.scene_path)));
        }
        if spec.tile_size == 0 {
            spec.tile_size = self.config.default_tile;
        }
        if spec.spp_per_unit == 0 {
            spec.spp_per_unit = self.config.default_spp_per_unit;
        }
        if let Some(budget) = controls.as_ref().and_then(|c| c.time_budget) {
            spec.deadline_unix_ms = unix_ms() + (budget * 1000.0).ceil() as u64;
        }
        let (units, adaptive) = initial_units(&spec, controls, now);
        let n = units.len();
        let seq = self.next_seq;
        self.next_seq += 1;
        let id = format!("job-{seq}");
        self.jobs.push(Job::new(id.clone(), seq, spec, files, units, adaptive, now));
        tracing::info!(job = %id, units = n, "job accepted");
        Ok((id, n as u32))
    }

    pub fn register(&mut self, name: &str, threads: u32, now: Instant) -> String {
        let id = format!("worker-{}-{}", self.boot, self.next_worker);
        self.next_worker += 1;
        self.workers.insert(
            id.clone(),
            Worker {
                id: id.clone(),
                name: name.to_string(),
                threads,
                last_heartbeat: now,
                units_done: 0,
                samples_done: 0,
                busy_seconds: 0.0,
                failures: 0,
                quarantined: false,
            },
        );
        tracing::info!(worker = %id, name, threads, "worker registered");
        id
    }

    /// The next unit for this worker: highest priority first, then first submitted.
    pub fn lease(&mut self, worker: &str, now: Instant) -> Result<Option<v1::Lease>, Reject> {
        let w = self.workers.get_mut(worker).ok_or_else(|| Reject::UnknownWorker(worker.into()))?;
        w.last_heartbeat = now;
        if w.quarantined {
            return Ok(None);
        }
        let mut order: Vec<usize> = (0..self.jobs.len())
            .filter(|&i| matches!(self.jobs[i].state, JobState::Queued | JobState::Running))
            .collect();
        order.sort_by_key(|&i| (-self.jobs[i].spec.priority, self.jobs[i].seq));
        // Workers that could take a unit instead of this one.
        let others: Vec<&String> =
            self.workers.values().filter(|w| !w.quarantined && w.id != worker).map(|w| &w.id).collect();
        for ji in order {
            let job = &mut self.jobs[ji];
            let Some(ui) = job.next_pending(worker, &others) else { continue };
            let lease = self.next_lease;
            self.next_lease += 1;
            let deadline = now + Duration::from_secs_f64(self.config.lease_seconds);
            job.unit_state[ui] = UnitState::Leased { lease, worker: worker.to_string(), deadline };
            job.attempts[ui] += 1;
            job.state = JobState::Running;
            self.leases.insert(lease, (ji, ui));
            let u = &job.units[ui];
            tracing::info!(job = %job.id, unit = ui, lease, worker, attempt = job.attempts[ui], "unit leased");
            return Ok(Some(v1::Lease {
                lease_id: lease,
                unit: Some(v1::WorkUnit {
                    job_id: job.id.clone(),
                    unit_index: ui as u32,
                    tile: Some(u.tile.into()),
                    sample_start: u.samples.start,
                    sample_end: u.samples.end,
                }),
                job: Some(job.spec.clone()),
                files: job.files.clone(),
                deadline_seconds: self.config.lease_seconds,
            }));
        }
        Ok(None)
    }

    /// The block a unit's partial must cover.
    pub fn expected_block(job: &Job, unit: usize) -> Rect {
        job.units[unit].tile.expand_clip(job.spec.filter_margin, job.spec.width, job.spec.height)
    }

    /// Check a partial against its lease before its payload is decoded.
    pub fn check_header(&self, h: &v1::PartialHeader) -> Result<Rect, Reject> {
        let &(ji, ui) = self.leases.get(&h.lease_id).ok_or(Reject::StaleLease(h.lease_id))?;
        let job = &self.jobs[ji];
        match &job.unit_state[ui] {
            UnitState::Leased { lease, worker, .. } if *lease == h.lease_id && *worker == h.worker_id => {}
            _ => return Err(Reject::StaleLease(h.lease_id)),
        }
        if job.id != h.job_id || ui as u32 != h.unit_index {
            return Err(Reject::Invalid(format!(
                "lease {} is for {} unit {}, not {} unit {}",
                h.lease_id, job.id, ui, h.job_id, h.unit_index
            )));
        }
        let expect = Self::expected_block(job, ui);
        let got: Rect = h.block.ok_or_else(|| Reject::Invalid("no block rectangle".into()))?.into();
        if got != expect {
            return Err(Reject::Invalid(format!("block {got:?}, expected {expect:?}")));
        }
        let u = &job.units[ui];
        let samples = u.tile.area() * (u.samples.end - u.samples.start);
        if h.samples != samples {
            return Err(Reject::Invalid(format!("{} samples, expected {samples}", h.samples)));
        }
        if Some(h.payload_bytes) != kestrel_core::film::wire::payload_bytes(expect.area(), job.spec.alpha) {
            return Err(Reject::Invalid(format!(
                "payload of {} bytes for a {}x{} block",
                h.payload_bytes, expect.w, expect.h
            )));
        }
        Ok(expect)
    }

    /// Check a decoded partial's sums before it is made durable. An invalid one sends its
    /// unit back to be rendered again (a failed attempt).
    pub fn validate_partial(&mut self, h: &v1::PartialHeader, block: &Block) -> Result<(), Reject> {
        let checked = self.check_header(h).and_then(|_| {
            let &(ji, ui) = self.leases.get(&h.lease_id).unwrap();
            validate_sums(block, &self.jobs[ji], ui)
        });
        if let Err(Reject::Invalid(why)) = &checked {
            self.fail(&h.worker_id, h.lease_id, &format!("invalid partial: {why}"));
        }
        checked
    }

    /// Commit a unit's partial: validate, merge exactly, mark done. A stale result is
    /// dropped; an invalid one sends its unit back to be rendered again (a failed attempt).
    pub fn complete(&mut self, h: &v1::PartialHeader, block: &Block, now: Instant) -> Result<Committed, Reject> {
        self.validate_partial(h, block)?;
        self.complete_validated(h, block, now)
    }

    /// `complete` for a partial that passed `validate_partial` (its sums cannot have
    /// changed; the lease is checked again, it may have lapsed meanwhile).
    pub fn complete_validated(
        &mut self,
        h: &v1::PartialHeader,
        block: &Block,
        now: Instant,
    ) -> Result<Committed, Reject> {
        self.check_header(h)?;
        let &(ji, ui) = self.leases.get(&h.lease_id).unwrap();
        self.leases.remove(&h.lease_id);
        let job = &mut self.jobs[ji];
        if let Some(accum) = job.accum.as_mut() {
            accum.merge(block);
        }
        job.unit_state[ui] = UnitState::Done;
        job.units_done += 1;
        job.samples_done += h.samples;
        if let Some(w) = self.workers.get_mut(&h.worker_id) {
            w.units_done += 1;
            w.samples_done += h.samples;
            w.busy_seconds += h.render_seconds;
            w.last_heartbeat = now;
        }
        tracing::info!(job = %job.id, unit = ui, lease = h.lease_id, worker = %h.worker_id, "unit committed");
        if job.settled() {
            return Ok(match self.advance(ji) {
                Advance::Complete(id) => Committed::JobComplete(id),
                round => Committed::Round(round),
            });
        }
        Ok(Committed::Unit)
    }

    /// A worker reports that it could not render a unit.
    pub fn fail(&mut self, worker: &str, lease: u64, error: &str) {
        let Some(&(ji, ui)) = self.leases.get(&lease) else { return };
        if !matches!(&self.jobs[ji].unit_state[ui], UnitState::Leased { lease: l, worker: w, .. } if *l == lease && w == worker)
        {
            return;
        }
        self.leases.remove(&lease);
        if let Some(w) = self.workers.get_mut(worker) {
            w.failures += 1;
            if w.failures >= self.config.quarantine_after && !w.quarantined {
                w.quarantined = true;
                tracing::warn!(worker, failures = w.failures, "worker quarantined");
            }
        }
        let max = self.config.max_attempts;
        let job = &mut self.jobs[ji];
        if !job.failed_on[ui].iter().any(|w| w == worker) {
            job.failed_on[ui].push(worker.to_string());
        }
        tracing::warn!(job = %job.id, unit = ui, lease, worker, error, attempt = job.attempts[ui], "unit failed");
        if job.attempts[ui] >= max {
            job.state = JobState::Failed;
            job.error = format!("unit {ui} failed {} times; last error (from {worker}): {error}", job.attempts[ui]);
            job.finished = Some(Instant::now());
            self.failed_jobs.push((job.id.clone(), job.error.clone()));
            self.release_job(ji);
        } else {
            job.requeue(ui);
        }
    }

    /// Renew the deadlines of a worker's leases; returns the leases it should drop.
    pub fn heartbeat(&mut self, worker: &str, leases: &[u64], now: Instant) -> Result<Vec<u64>, Reject> {
        let w = self.workers.get_mut(worker).ok_or_else(|| Reject::UnknownWorker(worker.into()))?;
        w.last_heartbeat = now;
        let deadline = now + Duration::from_secs_f64(self.config.lease_seconds);
        let mut revoked = Vec::new();
        for &l in leases {
            match self.leases.get(&l) {
                Some(&(ji, ui)) => {
                    if let UnitState::Leased { deadline: d, worker: w, .. } = &mut self.jobs[ji].unit_state[ui] {
                        if w == worker {
                            *d = deadline;
                            continue;
                        }
                    }
                    revoked.push(l);
                }
                None => revoked.push(l),
            }
        }
        Ok(revoked)
    }

    /// Hand back units whose lease deadline passed. Returns how many.
    pub fn expire(&mut self, now: Instant) -> usize {
        let mut expired = Vec::new();
        for (&l, &(ji, ui)) in &self.leases {
            if let UnitState::Leased { deadline, .. } = &self.jobs[ji].unit_state[ui] {
                if *deadline <= now {
                    expired.push((l, ji, ui));
                }
            }
        }
        for &(l, ji, ui) in &expired {
            self.leases.remove(&l);
            let job = &mut self.jobs[ji];
            if let UnitState::Leased { worker, .. } = &job.unit_state[ui] {
                tracing::warn!(job = %job.id, unit = ui, lease = l, worker = %worker, "lease expired, unit re-queued");
            }
            job.requeue(ui);
        }
        expired.len()
    }

    /// Every lease held by a worker goes back to the queue (its connection broke).
    pub fn drop_worker_leases(&mut self, worker: &str) -> usize {
        let ls: Vec<u64> = self
            .leases
            .iter()
            .filter(|(_, &(ji, ui))| matches!(&self.jobs[ji].unit_state[ui], UnitState::Leased { worker: w, .. } if w == worker))
            .map(|(&l, _)| l)
            .collect();
        for l in &ls {
            let (ji, ui) = self.leases.remove(l).unwrap();
            self.jobs[ji].requeue(ui);
            tracing::warn!(job = %self.jobs[ji].id, unit = ui, lease = l, worker, "lease dropped with its worker, unit re-queued");
        }
        ls.len()
    }

    fn release_job(&mut self, ji: usize) {
        self.leases.retain(|_, v| v.0 != ji);
        let job = &mut self.jobs[ji];
        for u in 0..job.unit_state.len() {
            if matches!(job.unit_state[u], UnitState::Leased { .. }) {
                job.requeue(u);
            }
        }
    }

    pub fn cancel(&mut self, id: &str) -> bool {
        let Some(ji) = self.job_index(id) else { return false };
        if self.jobs[ji].state.is_final() {
            return false;
        }
        self.jobs[ji].state = JobState::Cancelled;
        self.jobs[ji].finished = Some(Instant::now());
        self.release_job(ji);
        tracing::info!(job = id, "job cancelled");
        true
    }

    pub fn mark_done(&mut self, id: &str, ok: Result<(), String>) {
        if let Some(ji) = self.job_index(id) {
            let job = &mut self.jobs[ji];
            job.finished = Some(Instant::now());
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

    pub fn status(&self, id: &str, now: Instant) -> v1::StatusResponse {
        let jobs = self
            .jobs
            .iter()
            .filter(|j| id.is_empty() || j.id == id)
            .map(|j| v1::JobStatus {
                job_id: j.id.clone(),
                state: j.state.name().into(),
                units_total: j.units.len() as u32,
                units_done: j.units_done,
                samples_done: j.samples_done,
                samples_total: match &j.adaptive {
                    Some(_) => j.units.iter().map(|u| u.tile.area() * (u.samples.end - u.samples.start)).sum(),
                    None => j.spec.width as u64 * j.spec.height as u64 * j.spec.resolved_spp as u64,
                },
                error: j.error.clone(),
                elapsed_seconds: (j.finished.unwrap_or(now) - j.submitted).as_secs_f64(),
                scene_path: j.spec.scene_path.clone(),
                priority: j.spec.priority,
                rounds: j.adaptive.as_ref().map_or(0, |a| a.rounds),
                estimated_error: j.adaptive.as_ref().map_or(0.0, |a| a.estimated_error),
            })
            .collect();
        let mut workers: Vec<v1::WorkerStatus> = self
            .workers
            .values()
            .map(|w| {
                let since = (now - w.last_heartbeat).as_secs_f64();
                let busy = self.leases.values().any(|&(ji, ui)| matches!(&self.jobs[ji].unit_state[ui], UnitState::Leased { worker, .. } if *worker == w.id));
                let state = if w.quarantined {
                    "quarantined"
                } else if since > self.config.lease_seconds {
                    "lost"
                } else if busy {
                    "busy"
                } else {
                    "idle"
                };
                v1::WorkerStatus {
                    worker_id: w.id.clone(),
                    name: w.name.clone(),
                    threads: w.threads,
                    units_done: w.units_done,
                    samples_per_second: if w.busy_seconds > 0.0 { w.samples_done as f64 / w.busy_seconds } else { 0.0 },
                    seconds_since_heartbeat: since,
                    state: state.into(),
                }
            })
            .collect();
        workers.sort_by(|a, b| a.worker_id.cmp(&b.worker_id));
        v1::StatusResponse { jobs, workers }
    }
}

/// A partial's sums against what its unit can bring (the film's bounds).
fn validate_sums(block: &Block, job: &Job, unit: usize) -> Result<(), Reject> {
    let u = &job.units[unit];
    let bounds = PartialBounds {
        samples: u.samples.end - u.samples.start,
        filter_margin: job.spec.filter_margin,
        alpha: job.spec.alpha,
    };
    block.check_plausible(&bounds).map_err(|e| Reject::Invalid(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(w: u32, h: u32, spp: u32, tile: u32, per: u32) -> v1::JobSpec {
        v1::JobSpec {
            scene_path: "s.xml".into(),
            width: w,
            height: h,
            resolved_spp: spp,
            tile_size: tile,
            spp_per_unit: per,
            filter_margin: 1,
            ..Default::default()
        }
    }

    fn files() -> Vec<v1::BundleFile> {
        vec![v1::BundleFile { path: "s.xml".into(), sha256: "00".into(), size: 1 }]
    }

    fn header(state: &FarmState, worker: &str, l: &v1::Lease) -> (v1::PartialHeader, Block) {
        let u = l.unit.as_ref().unwrap();
        let job = state.job(&u.job_id).unwrap();
        let rect = FarmState::expected_block(job, u.unit_index as usize);
        let mut b = Block::new(rect);
        for px in b.data.iter_mut() {
            *px = [10, 20, 30, kestrel_core::film::to_fixed(0.5), 0, 0, 0];
        }
        let tile: Rect = u.tile.unwrap().into();
        let h = v1::PartialHeader {
            worker_id: worker.into(),
            lease_id: l.lease_id,
            job_id: u.job_id.clone(),
            unit_index: u.unit_index,
            block: Some(rect.into()),
            samples: tile.area() * (u.sample_end - u.sample_start),
            payload_bytes: kestrel_core::film::wire::payload_bytes(rect.area(), false).unwrap(),
            ..Default::default()
        };
        (h, b)
    }

    /// A partial whose tile pixels have luminance of this mean and per-sample variance.
    fn noisy_partial(
        state: &FarmState,
        worker: &str,
        l: &v1::Lease,
        mean: f64,
        var: f64,
    ) -> (v1::PartialHeader, Block) {
        let (h, mut b) = header(state, worker, l);
        let u = l.unit.as_ref().unwrap();
        let tile: Rect = u.tile.unwrap().into();
        let n = (u.sample_end - u.sample_start) as f64;
        let r = b.rect;
        for y in tile.y0..tile.y0 + tile.h {
            for x in tile.x0..tile.x0 + tile.w {
                let px = &mut b.data[((y - r.y0) * r.w + (x - r.x0)) as usize];
                let w = kestrel_core::film::to_fixed(n);
                *px = [w, w, w, w, n as i128, kestrel_core::film::to_fixed(mean * n), 0];
                px[kestrel_core::film::SUM_YY] =
                    (((mean * mean + var) * n) * (1u64 << kestrel_core::film::SQUARE_SHIFT) as f64) as i128;
            }
        }
        (h, b)
    }

    fn adaptive_spec(w: u32, h: u32, per: u32, target: Option<f64>, budget: Option<f64>) -> v1::JobSpec {
        v1::JobSpec {
            target_error: target,
            time_budget_seconds: budget,
            max_spp: 4096,
            variance_factor: 1.0,
            ..spec(w, h, 1, 0, per)
        }
    }

    /// Lease and complete every leasable unit; the partial's noise depends on its tile.
    fn drain(
        s: &mut FarmState,
        w: &str,
        now: Instant,
        var_of: impl Fn(Rect) -> f64,
    ) -> (Vec<Committed>, Vec<(Rect, std::ops::Range<u64>)>) {
        let (mut out, mut rendered) = (Vec::new(), Vec::new());
        while let Some(l) = s.lease(w, now).unwrap() {
            let u = l.unit.clone().unwrap();
            let tile: Rect = u.tile.unwrap().into();
            rendered.push((tile, u.sample_start..u.sample_end));
            let (h, b) = noisy_partial(s, w, &l, 1.0, var_of(tile));
            out.push(s.complete(&h, &b, now).unwrap());
        }
        (out, rendered)
    }

    #[test]
    fn adaptive_rounds_give_noisy_tiles_more_until_the_target_holds() {
        let now = Instant::now();
        let mut s = FarmState::new(FarmConfig::default());
        // Two 32-pixel tiles; 8 spp in units of 4 for the first round.
        let (job, n) = s.submit(adaptive_spec(64, 32, 4, Some(0.1), None), files(), now).unwrap();
        assert_eq!(n, 4);
        let w = s.register("a", 1, now);
        let left = |r: Rect| r.x0 == 0;
        // Left tile: no noise. Right tile: per-sample variance 1 (relMSE 1/(8 x 1.01) at 8 spp).
        let (done, _) = drain(&mut s, &w, now, |r| if left(r) { 0.0 } else { 1.0 });
        let Some(Committed::Round(Advance::Round { round: 2, units, .. })) = done.last() else {
            panic!("expected a second round, got {done:?}")
        };
        assert!(units.iter().all(|u| !left(u.tile) && u.samples.start >= 8), "{units:?}");
        // Not leasable until the round is durable.
        assert!(s.lease(&w, now).unwrap().is_none());
        s.activate(&job);
        // The image needs relMSE 0.01: the right tile must reach 0.02, i.e. ~50 spp (x margin).
        let (done, rendered) = drain(&mut s, &w, now, |r| if left(r) { 0.0 } else { 1.0 });
        let end = rendered.iter().map(|(_, r)| r.end).max().unwrap();
        assert!((50..=64).contains(&end), "{rendered:?}");
        assert_eq!(done.last(), Some(&Committed::JobComplete(job.clone())));
        let st = s.status(&job, now).jobs.remove(0);
        assert_eq!(st.rounds, 2);
        assert!(st.estimated_error > 0.0 && st.estimated_error <= 0.1, "{st:?}");
        assert_eq!(st.samples_total, 32 * 32 * (8 + end));
    }

    #[test]
    fn past_the_deadline_unleased_units_are_skipped() {
        let now = Instant::now();
        let mut s = FarmState::new(FarmConfig::default());
        let w = s.register("a", 1, now);
        // Deadline during the first round (1 spp): that round still completes, then the
        // job is done.
        let (job, _) = s.submit(adaptive_spec(64, 32, 1, None, Some(3600.0)), files(), now).unwrap();
        assert!(s.job(&job).unwrap().spec.deadline_unix_ms >= unix_ms() + 3_599_000);
        let l = s.lease(&w, now).unwrap().unwrap();
        assert!(s.enforce_deadlines(u64::MAX).is_empty());
        let (h, b) = noisy_partial(&s, &w, &l, 1.0, 1.0);
        s.complete(&h, &b, now).unwrap();
        let (done, _) = drain(&mut s, &w, now, |_| 1.0);
        assert_eq!(done, vec![Committed::JobComplete(job.clone())]);
        assert!(s.job(&job).unwrap().unit_state.iter().all(|u| *u == UnitState::Done));
        // Deadline during the second round: the unleased unit is skipped, the leased one
        // still counts, and then the job is done.
        let (job, _) = s.submit(adaptive_spec(64, 32, 1, None, Some(3600.0)), files(), now).unwrap();
        let (done, _) = drain(&mut s, &w, now, |_| 1.0);
        let Some(Committed::Round(Advance::Round { units, .. })) = done.last() else { panic!("{done:?}") };
        assert_eq!(units.len(), 2, "both tiles double to 2 spp, one unit each");
        s.activate(&job);
        let held = s.lease(&w, now).unwrap().unwrap();
        assert!(s.enforce_deadlines(u64::MAX).is_empty());
        assert!(s.lease(&w, now).unwrap().is_none());
        let (h, b) = noisy_partial(&s, &w, &held, 1.0, 1.0);
        assert_eq!(s.complete(&h, &b, now).unwrap(), Committed::JobComplete(job.clone()));
        assert_eq!(s.job(&job).unwrap().units_skipped, 1);
    }

    #[test]
    fn restored_adaptive_jobs_keep_their_rounds_and_their_sums() {
        let now = Instant::now();
        let mut s = FarmState::new(FarmConfig::default());
        let spec = adaptive_spec(64, 32, 4, Some(0.1), None);
        let (job, _) = s.submit(spec.clone(), files(), now).unwrap();
        let w = s.register("a", 1, now);
        // The first round, keeping every committed partial as the database would.
        let mut partials = std::collections::HashMap::new();
        let mut last = None;
        while let Some(l) = s.lease(&w, now).unwrap() {
            let tile: Rect = l.unit.as_ref().unwrap().tile.unwrap().into();
            let (h, b) = noisy_partial(&s, &w, &l, 1.0, if tile.x0 == 0 { 0.0 } else { 1.0 });
            partials.insert(h.unit_index, b.clone());
            last = Some(s.complete(&h, &b, now).unwrap());
        }
        let Some(Committed::Round(Advance::Round { units, .. })) = last else { panic!() };
        s.activate(&job);
        let before: Vec<UnitSpec> = s.job(&job).unwrap().units.clone();
        let accum = s.job(&job).unwrap().accum.clone().unwrap();
        let committed: Vec<u32> = partials.keys().copied().collect();
        let mut r = FarmState::with_boot(FarmConfig::default(), 1);
        let header = v1::SubmitHeader { job: Some(s.job(&job).unwrap().spec.clone()), files: files() };
        r.restore_job(
            &job,
            1,
            header,
            "running",
            "",
            &committed,
            std::slice::from_ref(&units),
            |u| partials.get(&u).cloned().ok_or_else(|| format!("no partial for unit {u}")),
            |_, _| true,
        )
        .unwrap();
        let restored = r.job(&job).unwrap();
        assert_eq!(restored.units, before);
        assert_eq!(restored.adaptive.as_ref().unwrap().rounds, 2);
        assert_eq!(restored.units_done as usize, committed.len());
        // The sums are rebuilt from the stored partials to the very bits they had.
        assert_eq!(restored.accum.as_ref().unwrap(), &accum);
        assert!(r.resume_settled().is_empty());
    }

    #[test]
    fn lease_complete_and_finish() {
        let now = Instant::now();
        let mut s = FarmState::new(FarmConfig::default());
        let (job, n) = s.submit(spec(10, 6, 4, 5, 2), files(), now).unwrap();
        assert_eq!(n, 2 * 2 * 2);
        let w = s.register("a", 1, now);
        let mut last = None;
        for _ in 0..n {
            let l = s.lease(&w, now).unwrap().unwrap();
            let (h, b) = header(&s, &w, &l);
            last = Some(s.complete(&h, &b, now).unwrap());
            // The same result again is stale: never counted twice.
            assert_eq!(s.complete(&h, &b, now), Err(Reject::StaleLease(l.lease_id)));
        }
        assert_eq!(last, Some(Committed::JobComplete(job.clone())));
        assert!(s.lease(&w, now).unwrap().is_none());
        assert_eq!(s.job(&job).unwrap().units_done, n);
    }

    #[test]
    fn expired_leases_are_reissued_and_late_results_discarded() {
        let now = Instant::now();
        let mut s = FarmState::new(FarmConfig { lease_seconds: 10.0, ..Default::default() });
        s.submit(spec(4, 4, 1, 4, 1), files(), now).unwrap();
        let a = s.register("a", 1, now);
        let b = s.register("b", 1, now);
        let la = s.lease(&a, now).unwrap().unwrap();
        assert!(s.lease(&b, now).unwrap().is_none(), "one unit only");
        assert_eq!(s.expire(now + Duration::from_secs(11)), 1);
        let lb = s.lease(&b, now).unwrap().unwrap();
        assert_ne!(la.lease_id, lb.lease_id);
        let (ha, blk) = header(&s, &a, &la);
        assert_eq!(s.complete(&ha, &blk, now), Err(Reject::StaleLease(la.lease_id)));
        let (hb, blk) = header(&s, &b, &lb);
        assert!(s.complete(&hb, &blk, now).is_ok());
    }

    #[test]
    fn a_lost_worker_gives_its_units_back_at_once() {
        let now = Instant::now();
        let mut s = FarmState::new(FarmConfig { lease_seconds: 1000.0, ..Default::default() });
        s.submit(spec(8, 4, 1, 4, 1), files(), now).unwrap();
        let (a, b) = (s.register("a", 1, now), s.register("b", 1, now));
        let la = s.lease(&a, now).unwrap().unwrap();
        let _lb = s.lease(&b, now).unwrap().unwrap();
        assert!(s.lease(&b, now).unwrap().is_none());
        assert_eq!(s.drop_worker_leases(&a), 1);
        let again = s.lease(&b, now).unwrap().unwrap();
        assert_eq!(again.unit.unwrap().unit_index, la.unit.as_ref().unwrap().unit_index);
        let (h, blk) = header(&s, &a, &la);
        assert_eq!(s.complete(&h, &blk, now), Err(Reject::StaleLease(la.lease_id)));
    }

    #[test]
    fn heartbeats_keep_leases_alive() {
        let now = Instant::now();
        let mut s = FarmState::new(FarmConfig { lease_seconds: 10.0, ..Default::default() });
        s.submit(spec(4, 4, 1, 4, 1), files(), now).unwrap();
        let a = s.register("a", 1, now);
        let l = s.lease(&a, now).unwrap().unwrap();
        assert!(s.heartbeat(&a, &[l.lease_id], now + Duration::from_secs(8)).unwrap().is_empty());
        assert_eq!(s.expire(now + Duration::from_secs(12)), 0);
        assert_eq!(s.expire(now + Duration::from_secs(19)), 1);
        assert_eq!(s.heartbeat(&a, &[l.lease_id], now + Duration::from_secs(20)).unwrap(), vec![l.lease_id]);
    }

    #[test]
    fn bad_partials_are_rejected() {
        let now = Instant::now();
        let mut s = FarmState::new(FarmConfig { max_attempts: 10, quarantine_after: 10, ..Default::default() });
        s.submit(spec(8, 8, 2, 4, 2), files(), now).unwrap();
        let a = s.register("a", 1, now);
        let l = s.lease(&a, now).unwrap().unwrap();
        let (h, b) = header(&s, &a, &l);
        let mut wrong = h.clone();
        wrong.samples += 1;
        assert!(matches!(s.complete(&wrong, &b, now), Err(Reject::Invalid(m)) if m.contains("samples")));
        let l = s.lease(&a, now).unwrap().unwrap();
        let (h, b) = header(&s, &a, &l);
        let mut wrong = h.clone();
        wrong.block = Some(Rect { x0: 0, y0: 0, w: 1, h: 1 }.into());
        assert!(matches!(s.complete(&wrong, &b, now), Err(Reject::Invalid(m)) if m.contains("block")));
        // Each rejection re-queues the unit under a new lease, and counts as an attempt.
        let l = s.lease(&a, now).unwrap().unwrap();
        let (h, b) = header(&s, &a, &l);
        let mut bad = b.clone();
        // Negative weights are genuine with negative-lobe filters, but not beyond what
        // the unit's samples can bring.
        bad.data[0][3] = -(1i128 << 100);
        assert!(matches!(s.complete(&h, &bad, now), Err(Reject::Invalid(m)) if m.contains("impossible")));
        assert_eq!(s.complete(&h, &b, now), Err(Reject::StaleLease(h.lease_id)), "the rejected lease is gone");
        // A coverage plane the job did not ask for.
        let l = s.lease(&a, now).unwrap().unwrap();
        let (h, b) = header(&s, &a, &l);
        let mut with_alpha = b.clone();
        with_alpha.alpha = Some(vec![0; b.data.len()]);
        assert!(matches!(s.complete(&h, &with_alpha, now), Err(Reject::Invalid(m)) if m.contains("alpha")));
        let l = s.lease(&a, now).unwrap().unwrap();
        let (h, b) = header(&s, &a, &l);
        assert!(s.complete(&h, &b, now).is_ok());
    }

    #[test]
    fn failures_retry_then_fail_the_job_and_quarantine() {
        let now = Instant::now();
        let mut s = FarmState::new(FarmConfig { max_attempts: 2, quarantine_after: 2, ..Default::default() });
        let (job, _) = s.submit(spec(4, 4, 1, 4, 1), files(), now).unwrap();
        let a = s.register("a", 1, now);
        let l = s.lease(&a, now).unwrap().unwrap();
        s.fail(&a, l.lease_id, "out of memory");
        assert_eq!(s.job(&job).unwrap().state, JobState::Running);
        let l = s.lease(&a, now).unwrap().unwrap();
        s.fail(&a, l.lease_id, "out of memory");
        let j = s.job(&job).unwrap();
        assert_eq!(j.state, JobState::Failed);
        assert!(j.error.contains("out of memory") && j.error.contains("from worker-0-1"), "{}", j.error);
        assert!(s.workers[&a].quarantined);
    }

    #[test]
    fn a_failed_unit_goes_to_another_worker() {
        let now = Instant::now();
        let mut s = FarmState::new(FarmConfig { max_attempts: 5, quarantine_after: 5, ..Default::default() });
        s.submit(spec(4, 4, 1, 4, 1), files(), now).unwrap();
        let (a, b) = (s.register("a", 1, now), s.register("b", 1, now));
        let l = s.lease(&a, now).unwrap().unwrap();
        s.fail(&a, l.lease_id, "driver crash");
        assert!(s.lease(&a, now).unwrap().is_none(), "not back to the worker it failed on");
        let l = s.lease(&b, now).unwrap().unwrap();
        s.fail(&b, l.lease_id, "driver crash");
        // Every worker has failed it: any of them may try again.
        assert!(s.lease(&a, now).unwrap().is_some());
    }

    #[test]
    fn priorities_then_fifo() {
        let now = Instant::now();
        let mut s = FarmState::new(FarmConfig::default());
        let (j1, _) = s.submit(spec(4, 4, 1, 4, 1), files(), now).unwrap();
        let mut hi = spec(4, 4, 1, 4, 1);
        hi.priority = 5;
        let (j2, _) = s.submit(hi, files(), now).unwrap();
        let (j3, _) = s.submit(spec(4, 4, 1, 4, 1), files(), now).unwrap();
        let a = s.register("a", 1, now);
        let order: Vec<String> = (0..3).map(|_| s.lease(&a, now).unwrap().unwrap().unit.unwrap().job_id).collect();
        assert_eq!(order, vec![j2, j1, j3]);
    }

    #[test]
    fn oversized_jobs_are_refused() {
        let mut s = FarmState::new(FarmConfig { max_samples: 1000, ..Default::default() });
        let err = s.submit(spec(100, 100, 1, 4, 1), files(), Instant::now()).unwrap_err().to_string();
        assert!(err.contains("limit of 1000"), "{err}");
        // An adaptive job is judged by its max spp, and its controls must make sense.
        let mut s = FarmState::new(FarmConfig::default());
        let huge = v1::JobSpec { max_spp: 1 << 40, ..adaptive_spec(64, 64, 4, Some(0.1), None) };
        assert!(s.submit(huge, files(), Instant::now()).unwrap_err().to_string().contains("limit"));
        for (bad, why) in [
            (adaptive_spec(64, 64, 4, Some(f64::NAN), None), "target error"),
            (adaptive_spec(64, 64, 4, None, Some(-5.0)), "time budget"),
            (v1::JobSpec { variance_factor: 0.0, ..adaptive_spec(64, 64, 4, Some(0.1), None) }, "variance factor"),
            (v1::JobSpec { variance_factor: f64::NAN, ..adaptive_spec(64, 64, 4, Some(0.1), None) }, "variance factor"),
        ] {
            let err = s.submit(bad, files(), Instant::now()).unwrap_err().to_string();
            assert!(err.contains(why), "{err}");
        }
        assert!(s.jobs.is_empty());
    }
}
