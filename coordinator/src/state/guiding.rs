//! A guided job's learning rounds (the `guided` integrator on the farm).
//!
//! The job renders in the rounds `kestrel -i guided` renders in
//! ([`kestrel_core::render::learning_rounds`]: 1, 2, 4, ... samples per pixel over the
//! whole image). Round k's units follow round k's guide; each returns, beside its sums,
//! what its samples recorded, as exact integer sums. Those are merged here exactly once
//! per committed unit (at the commit, under the state's lock); once the round settles,
//! the next guide is built from them ([`kestrel_core::guiding::Guide::next`], outside
//! the lock) and the merged statistics are stored as a content-addressed file that the
//! next round's leases name. A worker rebuilds the guide from the job's bounds and those
//! files, by the same arithmetic, so every round's guide, and the image, are the bits
//! one process makes.
//!
//! Durability: each unit's statistics are stored beside its partial before it counts;
//! after a restart the guides are rebuilt from them round by round (a round's guide is
//! a pure function of the rounds before), so a guided job resumes where it was.

use super::{Advance, FarmState, Job, JobState};
use crate::model::BundleFile;
use crate::plan::UnitSpec;
use kestrel_core::adaptive::Round;
use kestrel_core::film::Rect;
use kestrel_core::guiding::{wire, Guide, GuideStats};
use kestrel_core::job::JobSpec;
use kestrel_core::render::tiles;
use std::ops::Range;
use std::sync::Arc;

/// Coordinator memory a guided job's guide and statistics may take at most.
pub const GUIDE_BYTES: u64 = kestrel_core::guiding::MAX_SLOTS as u64 * 48;

pub struct Guiding {
    /// A fixed-spp job's rounds, as sample ranges (empty for an adaptive job: its
    /// planner makes its rounds, each of which also trains the guide).
    pub rounds: Vec<Range<u64>>,
    /// The round of each unit (the index of the guide it follows).
    pub unit_round: Vec<u32>,
    /// An adaptive job's next round, planned, waiting for its guide.
    pub pending: Option<(u32, Vec<UnitSpec>)>,
    /// The guide of every round planned so far (round k's at k).
    pub guides: Vec<Arc<Guide>>,
    /// The merged statistics of every finished round, as the files leases name.
    pub files: Vec<BundleFile>,
    /// What the last planned round's committed units recorded.
    pub current: GuideStats,
    /// Its next guide is being built outside the lock (its statistics are out).
    pub learning: bool,
}

/// A finished round's statistics, taken out of the state to build the next guide.
pub struct Learning {
    pub job: String,
    pub round: usize,
    pub guide: Arc<Guide>,
    pub stats: GuideStats,
}

/// What [`Learning`] produces: the next guide and the round's statistics encoded.
pub struct Learned {
    pub guide: Guide,
    pub file: BundleFile,
    pub bytes: Vec<u8>,
}

impl Learning {
    /// The next round's guide and the file workers rebuild it from (CPU work: call it
    /// off the async threads).
    pub fn learn(&self) -> Learned {
        let bytes = wire::encode(&self.stats);
        let file = BundleFile {
            path: format!("guide/round-{}.stats", self.round),
            sha256: kestrel_proto::sha256_hex(&bytes),
            size: bytes.len() as u64,
        };
        Learned { guide: self.guide.next(&self.stats), file, bytes }
    }
}

impl Guiding {
    /// A guided job's state before its first round (None for any other job); its units
    /// are put in with [`Guiding::assign_first`].
    pub fn start(spec: &JobSpec) -> Option<Guiding> {
        let guide = spec.initial_guide()?;
        let fixed = spec.adaptive().is_none();
        Some(Guiding {
            rounds: if fixed { kestrel_core::render::learning_rounds(spec.spp as u64) } else { Vec::new() },
            unit_round: Vec::new(),
            pending: None,
            current: GuideStats::empty(&guide),
            guides: vec![Arc::new(guide)],
            files: Vec::new(),
            learning: false,
        })
    }

    /// A fixed-spp guided job's first round's units (sized by the job's unit size).
    pub(super) fn first_units(&self, spec: &JobSpec) -> Vec<UnitSpec> {
        units_of(&self.round(spec, 0), spec.schedule.spp_per_unit.max(1) as u64, 0)
    }

    /// The job's first `units` units follow the first guide.
    pub(super) fn assign_first(&mut self, units: usize) {
        self.unit_round = vec![0; units];
    }

    /// The round being rendered (the last one planned).
    pub fn current_round(&self) -> usize {
        self.guides.len() - 1
    }

    /// Round `round` of the job: every tile over the round's samples.
    pub fn round(&self, spec: &JobSpec, round: usize) -> Round {
        let image = Rect { x0: 0, y0: 0, w: spec.width, h: spec.height };
        let range = self.rounds[round].clone();
        Round {
            number: round as u32,
            ranges: tiles(image, spec.schedule.tile_size.max(1)).into_iter().map(|t| (t, range.clone())).collect(),
        }
    }
}

/// Units of a round at `per_unit` samples per pixel, numbered from `first`.
fn units_of(round: &Round, per_unit: u64, first: usize) -> Vec<UnitSpec> {
    round
        .units(per_unit)
        .into_iter()
        .enumerate()
        .map(|(i, (tile, samples))| UnitSpec { index: (first + i) as u32, tile, samples })
        .collect()
}

/// The most units a guided job of `spec` can be planned into, at `per_unit` samples per
/// pixel a unit: each round's tiles times its pieces.
pub fn max_units(spec: &JobSpec, tiles: u64, per_unit: u64) -> Option<u64> {
    kestrel_core::render::learning_rounds(spec.spp as u64)
        .iter()
        .try_fold(0u64, |n, r| n.checked_add(tiles.checked_mul((r.end - r.start).div_ceil(per_unit.max(1)))?))
}

impl Job {
    /// The guide a guided job's unit follows, if the job is guided.
    pub fn unit_guide(&self, unit: usize) -> Option<Arc<Guide>> {
        let g = self.guiding.as_ref()?;
        g.guides.get(g.unit_round[unit] as usize).cloned()
    }

    /// The statistics files a guided unit's worker rebuilds its guide from.
    pub fn unit_guide_files(&self, unit: usize) -> Vec<BundleFile> {
        let Some(g) = self.guiding.as_ref() else { return Vec::new() };
        g.files[..(g.unit_round[unit] as usize).min(g.files.len())].to_vec()
    }
}

impl FarmState {
    /// A fixed-spp guided job's round settled: build its next guide
    /// ([`Advance::Learn`]), or, after its last round, write its image. (An adaptive one
    /// plans its round first, then learns its guide: `finish_planning`.)
    pub(super) fn advance_guided(&mut self, seq: u64) -> Advance {
        let job = self.jobs.get_mut(&seq).expect("a known job");
        let g = job.guiding.as_mut().expect("guided");
        if g.learning {
            return Advance::Plan(String::new());
        }
        if g.current_round() + 1 >= g.rounds.len() {
            job.state = JobState::Finishing;
            return Advance::Complete(job.id.clone());
        }
        g.learning = true;
        Advance::Learn(job.id.clone())
    }

    /// The statistics of a guided job's settled round, taken out of the state to build
    /// the next guide (None if it is not waiting for one).
    pub fn begin_learning(&mut self, id: &str) -> Option<Learning> {
        let job = self.job_mut(id)?;
        let g = job.guiding.as_mut().filter(|g| g.learning)?;
        let round = g.current_round();
        let guide = g.guides[round].clone();
        let stats = std::mem::replace(&mut g.current, GuideStats { counts: Vec::new(), sums: Vec::new() });
        Some(Learning { job: id.to_string(), round, guide, stats })
    }

    /// Put a built guide into its job and plan the round it guides (not leasable until
    /// the round is durable); `Err`: the guide could not be stored, the job fails.
    pub fn finish_learning(&mut self, l: Learning, learned: Result<Learned, String>) -> Advance {
        let max_units = self.config.max_units;
        let Some(job) = self.job_mut(&l.job) else { return Advance::Plan(String::new()) };
        let g = job.guiding.as_mut().expect("guided");
        g.learning = false;
        let learned = match learned {
            Ok(learned) if job.state.is_live() => learned,
            Ok(_) => return Advance::Plan(String::new()), // cancelled or failed meanwhile
            Err(e) => {
                g.current = l.stats;
                let why = format!("cannot store the guide of round {}: {e}", l.round + 1);
                self.failed_jobs.push((l.job.clone(), why.clone()));
                self.mark_done(&l.job, Err(why));
                return Advance::Plan(String::new());
            }
        };
        let records = l.stats.records();
        g.current = GuideStats::empty(&learned.guide);
        tracing::info!(job = %job.id, round = l.round + 1, records, leaves = learned.guide.leaves(), slots = learned.guide.slots(), "guide learned");
        g.guides.push(Arc::new(learned.guide));
        g.files.push(learned.file);
        if let Some((number, units)) = g.pending.take() {
            // An adaptive job's round, planned before its guide was built.
            job.extend(&units);
            return Advance::Round { job: job.id.clone(), round: number, units };
        }
        let round = g.round(&job.spec, g.current_round());
        let room = max_units.saturating_sub(job.units.len() as u64);
        let lengths: Vec<u64> = round.ranges.iter().map(|(_, r)| r.end - r.start).collect();
        let (sizing, measured, schedule) = (job.sizing.as_ref(), job.measured, &job.spec.schedule);
        let sized = super::sizing::round_spp_per_unit(
            sizing,
            measured,
            &round.ranges,
            schedule.tile_size,
            schedule.spp_per_unit,
            room,
        );
        // Unlike an adaptive round, a learning round cannot stop early: coarser units instead.
        let per_unit = super::sizing::within_limits(sized as u64, &lengths, room);
        let units = units_of(&round, per_unit, job.units.len());
        job.extend(&units);
        Advance::Round { job: job.id.clone(), round: round.number, units }
    }

    /// Every guided job's round files, for keeping them while the job lives.
    pub fn guide_files(&self) -> impl Iterator<Item = &BundleFile> {
        self.jobs.values().filter_map(|j| j.guiding.as_ref()).flat_map(|g| g.files.iter())
    }
}

/// A restored guided job's guides, rebuilt round by round from its committed units'
/// statistics (read by `stats`): every round before the last planned one must be whole
/// (its guide steered the rounds after it); in the last, a unit whose statistics are
/// unreadable is rendered again. Returns the files to put back in the store.
pub(super) fn restore_guides(
    job: &mut Job,
    stats: &dyn Fn(u32) -> Result<Vec<u8>, String>,
) -> Result<Vec<(BundleFile, Vec<u8>)>, String> {
    let mut g = job.guiding.take().expect("guided");
    let last = g.unit_round.iter().copied().max().unwrap_or(0) as usize;
    // A fixed-spp job's stored rounds are its learning rounds, in order.
    let fits = |u: usize| {
        g.rounds.get(g.unit_round[u] as usize).is_some_and(|r| {
            let s = &job.units[u].samples;
            r.start <= s.start && s.end <= r.end
        })
    };
    if let Some(u) = (0..job.units.len()).find(|&u| !g.rounds.is_empty() && !fits(u)) {
        return Err(format!("stored unit {u} is not within its learning round"));
    }
    let mut by_round = vec![Vec::new(); last + 1];
    for (u, &r) in g.unit_round.iter().enumerate() {
        by_round[r as usize].push(u);
    }
    let done = |u: usize| job.unit_state[u] == super::UnitState::Done;
    let mut blobs = Vec::new();
    let mut redo = Vec::new();
    for (round, units) in by_round.iter().enumerate() {
        let guide = g.guides[round].clone();
        let mut merged = GuideStats::empty(&guide);
        for &u in units.iter().filter(|&&u| done(u)) {
            let read = stats(u as u32).and_then(|b| wire::decode(&b, &guide).map_err(|e| e.to_string()));
            match read {
                Ok(s) => merged.merge(&s),
                Err(e) if round == last => {
                    tracing::warn!(job = %job.id, unit = u, error = %e, "committed unit's guide statistics are damaged; it will be rendered again");
                    redo.push(u);
                }
                Err(e) => return Err(format!("the guide statistics of unit {u} (round {round}) are unreadable: {e}")),
            }
        }
        if round == last {
            g.current = merged;
            break;
        }
        if let Some(&u) = units.iter().find(|&&u| !done(u)) {
            return Err(format!("unit {u} of round {round} is not committed, but a later round is planned"));
        }
        let learned = Learning { job: job.id.clone(), round, guide, stats: merged }.learn();
        blobs.push((learned.file.clone(), learned.bytes));
        g.guides.push(Arc::new(learned.guide));
        g.files.push(learned.file);
    }
    for u in redo {
        job.unit_state[u] = super::UnitState::Pending;
        job.units_done -= 1;
        job.samples_done -= job.unit_samples(u);
    }
    job.guiding = Some(g);
    Ok(blobs)
}
