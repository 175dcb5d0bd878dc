//! One job's units, their states and the queue it leases them from.

use super::rounds::Adaptive;
use super::sizing::{Measured, Sizing};
use crate::model::BundleFile;
use crate::plan::UnitSpec;
use kestrel_core::film::{Block, Rect};
use kestrel_core::job::JobSpec;
use std::collections::BTreeSet;
use std::sync::Arc;
use std::time::Instant;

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
    /// The state a stored job was recorded in (anything unfinished resumes as queued).
    pub fn from_stored(s: &str) -> Self {
        match s {
            "done" => JobState::Done,
            "failed" => JobState::Failed,
            "cancelled" => JobState::Cancelled,
            _ => JobState::Queued,
        }
    }
    pub fn is_final(self) -> bool {
        matches!(self, JobState::Done | JobState::Failed | JobState::Cancelled)
    }
    /// Whether units of the job may be handed out.
    pub fn is_live(self) -> bool {
        matches!(self, JobState::Queued | JobState::Running)
    }
}

pub struct Job {
    pub id: String,
    pub seq: u64,
    pub spec: Arc<JobSpec>,
    pub files: Arc<[BundleFile]>,
    pub units: Vec<UnitSpec>,
    pub unit_state: Vec<UnitState>,
    pub attempts: Vec<u32>,
    /// Workers a unit failed on: it is retried elsewhere while another worker can take it.
    pub failed_on: Vec<Vec<String>>,
    /// The merged sums, kept in memory only for adaptive jobs (their rounds are planned
    /// from them); other jobs' images are developed from the stored partials at the end.
    pub accum: Option<Block>,
    /// Every unit below this index has been leased at least once.
    pub(super) cursor: usize,
    /// Units put back in the queue (expired, failed, dropped), lowest first.
    pub(super) requeued: BTreeSet<usize>,
    pub state: JobState,
    pub error: String,
    pub submitted: Instant,
    pub finished: Option<Instant>,
    pub units_done: u32,
    pub units_skipped: u32,
    pub samples_done: u64,
    /// Units not yet durable (a new job, a new round, the rest of a drained unit), as
    /// index ranges: they become leasable once recorded, so a committed unit is always
    /// one the store can name.
    pub unrecorded: Vec<std::ops::Range<usize>>,
    /// Samples of every partial that passed its checks (see `JobStatus`).
    pub samples_received: u64,
    pub adaptive: Option<Adaptive>,
    /// Units sized to a target time (see `sizing`).
    pub sizing: Option<Sizing>,
    /// The samples this job's committed units rendered and the seconds they took.
    pub measured: Measured,
    /// A guided job's rounds and guides (see `guiding`).
    pub guiding: Option<super::Guiding>,
}

impl Job {
    /// A job with every unit pending, none leasable yet. Only an adaptive job keeps its
    /// sums in memory, if its `sums_in_memory` says so (else its rounds are planned from
    /// its stored partials).
    pub(super) fn new(
        id: String,
        seq: u64,
        spec: JobSpec,
        files: Vec<BundleFile>,
        units: Vec<UnitSpec>,
        adaptive: Option<Adaptive>,
        now: Instant,
    ) -> Job {
        let n = units.len();
        Job {
            id,
            seq,
            accum: adaptive
                .as_ref()
                .is_some_and(|a| a.sums_in_memory)
                .then(|| Block::new(Rect { x0: 0, y0: 0, w: spec.width, h: spec.height })),
            cursor: 0,
            requeued: Default::default(),
            spec: Arc::new(spec),
            files: files.into(),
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
            unrecorded: std::iter::once(0..n).collect(),
            samples_received: 0,
            adaptive,
            sizing: None,
            measured: Measured::default(),
            guiding: None,
        }
    }

    /// A sized fixed-spp job whose pilot is in but whose rest is not planned yet.
    pub fn awaits_rest(&self) -> bool {
        self.adaptive.is_none() && self.sizing.as_ref().is_some_and(|s| !s.rest_planned)
    }

    /// Every planned unit is done or skipped.
    pub fn settled(&self) -> bool {
        (self.units_done + self.units_skipped) as usize == self.units.len()
    }

    /// Samples a unit adds: its tile's pixels times its sample range.
    pub fn unit_samples(&self, unit: usize) -> u64 {
        let u = &self.units[unit];
        u.tile.area() * (u.samples.end - u.samples.start)
    }

    /// The bounds a partial of `unit` covering its samples up to `end` stays within.
    pub fn partial_bounds(&self, unit: usize, end: u64) -> kestrel_core::film::wire::PartialBounds {
        kestrel_core::film::wire::PartialBounds {
            samples: end - self.units[unit].samples.start,
            filter_margin: self.spec.filter_margin,
            alpha: self.spec.alpha,
        }
    }

    /// Every committed unit: (index, tile, the block its partial covers).
    pub fn committed_blocks(&self) -> Vec<(u32, Rect, Rect)> {
        (0..self.units.len())
            .filter(|&u| self.unit_state[u] == UnitState::Done)
            .map(|u| (u as u32, self.units[u].tile, self.expected_block(u)))
            .collect()
    }

    /// The block a unit's partial must cover.
    pub fn expected_block(&self, unit: usize) -> Rect {
        self.units[unit].tile.expand_clip(self.spec.filter_margin, self.spec.width, self.spec.height)
    }

    pub fn is_unrecorded(&self, unit: usize) -> bool {
        self.unrecorded.iter().any(|r| r.contains(&unit))
    }

    /// Units made durable: they may be leased.
    pub(super) fn record(&mut self, units: std::ops::Range<usize>) {
        self.unrecorded.retain(|r| !(r.start >= units.start && r.end <= units.end));
        // Units the cursor has passed (it skips none unrecorded, but a restored job's
        // cursor starts past all) are looked at first; the cursor reaches the rest.
        let cursor = self.cursor;
        self.requeued.extend(units.filter(|&u| u < cursor && self.unit_state[u] == UnitState::Pending));
    }

    /// Add units (a new round, the rest of a drained unit), pending and not yet leasable.
    pub(super) fn extend(&mut self, units: &[UnitSpec]) {
        let k = units.len();
        let n = self.units.len();
        self.unrecorded.push(n..n + k);
        self.units.extend(units.iter().cloned());
        self.unit_state.extend(std::iter::repeat_n(UnitState::Pending, k));
        self.attempts.extend(std::iter::repeat_n(0, k));
        self.failed_on.extend(std::iter::repeat_n(Vec::new(), k));
        // A guided job's new units follow its latest guide (a round's once it is
        // built, or the rest of a unit of the round being rendered).
        if let Some(g) = self.guiding.as_mut() {
            let round = g.current_round() as u32;
            g.unit_round.extend(std::iter::repeat_n(round, k));
        }
    }

    /// Put a unit back in the queue.
    pub(super) fn requeue(&mut self, unit: usize) {
        self.unit_state[unit] = UnitState::Pending;
        self.requeued.insert(unit);
    }

    /// The lowest pending unit this worker may take (one that failed on it only if no
    /// other worker could take it instead), in O(log n) but for units that failed.
    pub(super) fn next_pending(&mut self, worker: &str, others: &[&String]) -> Option<usize> {
        let acceptable = |failed_on: &[String]| {
            !failed_on.iter().any(|w| w == worker) || others.iter().all(|o| failed_on.contains(o))
        };
        let mut stale = Vec::new();
        let mut found = None;
        for &u in &self.requeued {
            if self.unit_state[u] != UnitState::Pending || self.is_unrecorded(u) {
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
        while self.cursor < self.units.len() && !self.is_unrecorded(self.cursor) {
            let u = self.cursor;
            self.cursor += 1;
            if self.unit_state[u] == UnitState::Pending {
                return Some(u);
            }
        }
        None
    }
}
