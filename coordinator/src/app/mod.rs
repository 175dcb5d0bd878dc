//! The coordinator's application layer: plain synchronous methods (submit, lease,
//! complete, fail, heartbeat, cancel, status) over the in-memory state and the durable
//! store, with the orderings that keep every accepted job and committed unit:
//! - a job is durable before its first unit can be leased, and before its submitter
//!   hears it was accepted;
//! - a partial is durable (file and row) before its unit counts;
//! - an adaptive job's new round is durable before its units can be leased;
//! - a job's image is durable before the job is recorded as done, and only then are
//!   its partials dropped.
//!
//! Methods may block on disk: the gRPC layer calls them on blocking threads. CPU work
//! (writing images) runs on rayon.

use crate::bundle::BundleUpload;
use crate::clock::Clock;
use crate::db::Db;
use crate::model::{BundleFile, LeaseGrant, PartialMeta, Status};
use crate::plan::UnitSpec;
use crate::state::{Advance, Committed, FarmConfig, FarmState, JobState, Reject};
use crate::store::Store;
use kestrel_core::film::Rect;
use kestrel_core::job::JobSpec;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use tokio::sync::Notify;

#[derive(Debug, Clone)]
pub struct Limits {
    /// Largest scene bundle accepted, in bytes.
    pub max_bundle_bytes: u64,
    /// Submissions uploading at once; more wait (up to a minute) for a turn.
    pub max_uploads: usize,
    /// Finished jobs (done, failed, cancelled) are deleted this long after they ended
    /// (after a restart: after the restart). None: kept until deleted.
    pub retain_finished: Option<std::time::Duration>,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { max_bundle_bytes: 4 << 30, max_uploads: 4, retain_finished: None }
    }
}

/// The durable writes whose order matters, over the SQLite store. Tests wrap [`Db`] to
/// pause or fail them and watch what the farm does meanwhile.
pub trait Durable: Send + Sync + 'static {
    fn db(&self) -> &Db;
    fn insert_job(&self, id: &str, seq: u64, spec: &JobSpec, files: &[BundleFile]) -> Result<(), String> {
        self.db().insert_job(id, seq, spec, files)
    }
    fn insert_round(&self, job: &str, round: u32, units: &[UnitSpec]) -> Result<(), String> {
        self.db().insert_round(job, round, units)
    }
    fn commit_payload(&self, job: &str, unit: u32, rect: Rect, payload: &[u8]) -> Result<(), String> {
        self.db().commit_payload(job, unit, rect, payload)
    }
    fn write_guide_stats(&self, job: &str, unit: u32, bytes: &[u8]) -> Result<(), String> {
        self.db().write_guide_stats(job, unit, bytes)
    }
    fn set_state(&self, id: &str, state: &str, error: &str) -> Result<(), String> {
        self.db().set_state(id, state, error)
    }
    fn insert_split(&self, job: &str, unit: u32, at: u64, rest: u32) -> Result<(), String> {
        self.db().insert_split(job, unit, at, rest)
    }
    fn update_job(&self, id: &str, spec: &JobSpec, files: &[BundleFile]) -> Result<(), String> {
        self.db().update_job(id, spec, files)
    }
}

impl Durable for Db {
    fn db(&self) -> &Db {
        self
    }
}

pub struct Farm<D: Durable = Db> {
    state: Mutex<FarmState>,
    durable: D,
    store: Store,
    pub limits: Limits,
    /// Woken whenever units may have become leasable, for workers waiting in `lease`.
    pub work: Notify,
    /// Woken whenever a job ends, for clients waiting in `status`.
    pub job_ended: Notify,
    /// Held while a job's files are checked and the job admitted, and while unused
    /// files are collected, so no job is admitted with a file being removed.
    files: Mutex<()>,
    clock: Arc<dyn Clock>,
    /// The dashboard's previews, fed only once [`Farm::keep_previews`] was called.
    previews: Mutex<crate::preview::Previews>,
    previews_on: std::sync::atomic::AtomicBool,
    /// Bumped whenever a job or worker changes, for the dashboard's pushed updates.
    pub changed: tokio::sync::watch::Sender<u64>,
    /// What the state does not count: bytes of partials received, commit latencies,
    /// and the recent samples committed (for the farm's samples per second).
    observed: Mutex<Observed>,
}

struct Observed {
    partial_bytes: u64,
    commit_seconds: crate::metrics::Histogram,
    /// (when, samples committed by then), over the last [`THROUGHPUT_WINDOW`].
    recent: std::collections::VecDeque<(std::time::Instant, u64)>,
}

impl Observed {
    /// Remember the samples committed by `now`, forgetting what is older than the window
    /// (but for the last two points, so a rare look still has a span).
    fn note_samples(&mut self, now: std::time::Instant, samples: u64) {
        self.recent.push_back((now, samples));
        while self.recent.len() > 2 && self.recent.front().is_some_and(|&(t, _)| now - t > THROUGHPUT_WINDOW) {
            self.recent.pop_front();
        }
    }
}

/// The span the farm's samples per second are measured over.
const THROUGHPUT_WINDOW: std::time::Duration = std::time::Duration::from_secs(10);

impl Farm<Db> {
    /// Open the durable state in `data_dir` and restore every job it holds.
    pub fn open(
        config: FarmConfig,
        data_dir: &Path,
        limits: Limits,
        clock: Arc<dyn Clock>,
    ) -> Result<Arc<Self>, String> {
        let db = Db::open(data_dir)?;
        Farm::open_with(config, data_dir, limits, clock, db)
    }
}

impl<D: Durable> Farm<D> {
    /// [`Farm::open`] over a given durable store (tests wrap the database).
    pub fn open_with(
        config: FarmConfig,
        data_dir: &Path,
        limits: Limits,
        clock: Arc<dyn Clock>,
        durable: D,
    ) -> Result<Arc<Self>, String> {
        config.validate()?;
        let store = Store::open(data_dir).map_err(|e| format!("{}: {e}", data_dir.display()))?;
        let db = durable.db();
        let mut state = FarmState::new(config, clock.clone(), db.next_boot()?, &db.site()?);
        for j in db.load()? {
            let id = j.id.clone();
            let alpha = j.spec.alpha;
            state.restore_job(
                j,
                |u| db.read_partial(&id, u),
                |u, rect| db.partial_is_whole(&id, u, rect, alpha),
                |u| db.read_guide_stats(&id, u),
            );
        }
        // Guide files a restore rebuilt and the store lost (it never should).
        for (f, bytes) in std::mem::take(&mut state.restored_files) {
            if !store.has_blob(&f.sha256) {
                store.write_blob(&f.sha256, &bytes)?;
            }
        }
        let farm = Arc::new(Farm {
            state: Mutex::new(state),
            durable,
            store,
            limits,
            work: Notify::new(),
            job_ended: Notify::new(),
            files: Mutex::new(()),
            clock,
            previews: Default::default(),
            previews_on: Default::default(),
            changed: tokio::sync::watch::Sender::new(0),
            observed: Mutex::new(Observed {
                partial_bytes: 0,
                commit_seconds: crate::metrics::Histogram::new(crate::metrics::COMMIT_SECONDS_BOUNDS),
                recent: Default::default(),
            }),
        });
        farm.persist_failures();
        let finishing = farm.state().finishing_jobs();
        for j in finishing {
            farm.finish_job(j);
        }
        let resumed = farm.state().resume_settled();
        for a in resumed {
            farm.handle_advance(a);
        }
        Ok(farm)
    }

    /// The state, even after a panic elsewhere held its lock: every method leaves it
    /// consistent before anything that can panic, and one failed request must not
    /// take every later one down with it.
    fn state(&self) -> std::sync::MutexGuard<'_, FarmState> {
        self.state.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn observed(&self) -> std::sync::MutexGuard<'_, Observed> {
        self.observed.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Everything `/metrics` reports, at this moment.
    pub fn metrics(&self) -> crate::metrics::Snapshot {
        let (gauges, counters) = {
            let st = self.state();
            (st.gauges(), st.counters)
        };
        let now = self.clock.now();
        let mut o = self.observed();
        o.note_samples(now, counters.samples_committed);
        let (t0, s0) = o.recent[0];
        let span = (now - t0).as_secs_f64();
        crate::metrics::Snapshot {
            gauges,
            counters,
            samples_per_second: if span > 0.0 { (counters.samples_committed - s0) as f64 / span } else { 0.0 },
            partial_bytes_received: o.partial_bytes,
            commit_seconds: o.commit_seconds.clone(),
        }
    }

    pub fn store(&self) -> &Store {
        &self.store
    }

    pub fn heartbeat_seconds(&self) -> f64 {
        self.state().config.heartbeat_seconds
    }

    /// Start receiving a submission's files.
    pub fn begin_upload(&self, files: &[BundleFile]) -> Result<BundleUpload, crate::bundle::BundleError> {
        BundleUpload::new(files, self.limits.max_bundle_bytes, &self.store)
    }

    /// Accept a job whose files are stored: admitted, made durable, then leasable.
    /// Returns its id and unit count.
    pub fn submit(&self, spec: JobSpec, files: Vec<BundleFile>, upload: BundleUpload) -> Result<(String, u32), Reject> {
        upload.finish().map_err(|e| Reject::BadJob(e.to_string()))?;
        let (id, units) = {
            let _files = self.files.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            if let Some(f) = files.iter().find(|f| !self.store.has_blob(&f.sha256)) {
                return Err(Reject::BadJob(format!(
                    "file {} ({}) is not on the coordinator: submit it again",
                    f.path, f.sha256
                )));
            }
            self.state().submit(spec, files)?
        };
        let (seq, spec, files) = {
            let st = self.state();
            let j = st.job(&id).expect("just submitted");
            (j.seq, j.spec.clone(), j.files.clone())
        };
        // With the spec as the coordinator completed it (defaults, deadline).
        if let Err(e) = self.durable.insert_job(&id, seq, &spec, &files) {
            self.state().forget_job(&id);
            return Err(Reject::Storage(format!("cannot record the job: {e}")));
        }
        self.state().activate(&id);
        self.notify_work();
        Ok((id, units))
    }

    pub fn register(&self, name: &str, threads: u32) -> String {
        let id = self.state().register(name, threads);
        // A new worker may take units that failed on every other one.
        self.notify_work();
        id
    }

    pub fn knows_worker(&self, worker: &str) -> bool {
        self.state().workers.contains_key(worker)
    }

    pub fn lease(&self, worker: &str) -> Result<Option<LeaseGrant>, Reject> {
        let grant = self.state().lease(worker)?;
        if grant.is_some() {
            self.touch();
        }
        Ok(grant)
    }

    /// Check a partial's header before its payload is read; an invalid one is a failed
    /// attempt of its unit.
    pub fn check_partial(&self, h: &PartialMeta) -> Result<Rect, Reject> {
        let checked = self.state().check_header(h);
        if let Err(Reject::Invalid(why)) = &checked {
            self.state().counters.partials_rejected += 1;
            self.fail(&h.worker_id, h.lease_id, &format!("invalid partial: {why}"));
        }
        checked
    }

    /// Take a unit's partial: decode and check it, make it durable, then count it (and
    /// plan the next round or write the image if it was the last). `payload` is the
    /// sums, then a guided unit's statistics.
    pub fn complete(self: &Arc<Self>, h: &PartialMeta, payload: &[u8]) -> Result<(), Reject> {
        let arrived = self.clock.now();
        self.observed().partial_bytes += payload.len() as u64;
        let committed = self.commit(h, payload)?;
        let seconds = (self.clock.now() - arrived).as_secs_f64();
        self.observed().commit_seconds.observe(seconds);
        match committed {
            Committed::Unit => {}
            Committed::JobComplete(job) => self.finish_job(job),
            Committed::Round(advance) => self.handle_advance(advance),
        }
        Ok(())
    }

    /// [`Self::complete`] up to the unit counting.
    fn commit(self: &Arc<Self>, h: &PartialMeta, payload: &[u8]) -> Result<Committed, Reject> {
        let rect = self.check_partial(h)?;
        if Some(payload.len() as u64) != h.payload_bytes.checked_add(h.guide_stats_bytes) {
            let why = format!("{} bytes, its header says {} + {}", payload.len(), h.payload_bytes, h.guide_stats_bytes);
            self.fail(&h.worker_id, h.lease_id, &format!("invalid partial: {why}"));
            return Err(Reject::Invalid(why));
        }
        let (payload, guide_stats) = payload.split_at(h.payload_bytes as usize);
        let block = match kestrel_core::film::wire::decode(rect, payload) {
            Ok(b) => b,
            Err(e) => {
                self.state().counters.partials_rejected += 1;
                self.fail(&h.worker_id, h.lease_id, &format!("invalid partial: {e}"));
                return Err(Reject::Invalid(e.to_string()));
            }
        };
        let valid = self.state().validate_partial(h, &block, guide_stats);
        self.persist_failures();
        let stats = valid?;
        // A drained worker's partial: the cut is durable before the partial, so a crash
        // in between re-renders the shortened unit and never loses the rest.
        let split = self.state().split_unit(h)?;
        if let Some((unit, at, rest)) = split {
            if let Err(e) = self.durable.insert_split(&h.job_id, unit, at, rest) {
                let why = format!("cannot record a drained unit's cut: {e}");
                self.state().mark_done(&h.job_id, Err(why.clone()));
                self.notify_ended();
                let _ = self.durable.set_state(&h.job_id, "failed", &why);
                return Err(Reject::Storage(why));
            }
        }
        // If the lease lapses meanwhile, the unit's next render is the same bits, so a
        // partial recorded here is never wrong, only early.
        if stats.is_some() {
            self.durable
                .write_guide_stats(&h.job_id, h.unit_index, guide_stats)
                .map_err(|e| Reject::Storage(format!("cannot store the guide statistics: {e}")))?;
        }
        self.durable
            .commit_payload(&h.job_id, h.unit_index, rect, payload)
            .map_err(|e| Reject::Storage(format!("cannot store the partial: {e}")))?;
        let (committed, size) = {
            let mut st = self.state();
            if let Some((_, _, rest)) = split {
                st.activate_units(&h.job_id, rest as usize..rest as usize + 1);
                self.notify_work();
            }
            let committed = st.complete_validated(h, &block, stats.as_ref())?;
            (committed, st.job(&h.job_id).map(|j| (j.spec.width, j.spec.height)))
        };
        if let (true, Some((w, ht))) = (self.previews_on.load(std::sync::atomic::Ordering::Relaxed), size) {
            let ended = |id: &str| self.state().job(id).is_none_or(|j| j.state.is_final());
            self.previews().add(&h.job_id, w, ht, &block, ended);
        }
        self.touch();
        Ok(committed)
    }

    /// A job ended: wake clients waiting on it, and the dashboard.
    fn notify_ended(&self) {
        self.job_ended.notify_waiters();
        self.touch();
    }

    /// Units may have become leasable: wake waiting workers, and the dashboard.
    fn notify_work(&self) {
        self.work.notify_waiters();
        self.touch();
    }

    /// Tell the dashboard's pushed updates that something changed.
    pub fn touch(&self) {
        self.changed.send_modify(|v| *v += 1);
    }

    fn previews(&self) -> std::sync::MutexGuard<'_, crate::preview::Previews> {
        self.previews.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Keep a preview of every job as its partials arrive (the dashboard is on).
    pub fn keep_previews(&self) {
        self.previews_on.store(true, std::sync::atomic::Ordering::Relaxed);
    }

    /// A job's preview as a PNG at `exposure` stops (None: no partial of it arrived
    /// since previews are kept).
    pub fn preview_png(&self, id: &str, exposure: f32) -> Result<Option<Vec<u8>>, Reject> {
        self.job_state(id)?;
        // Developed under the lock, encoded outside it: commits keep merging meanwhile.
        let developed = self.previews().get(id).map(|p| (p.width, p.height, p.develop(exposure)));
        let Some((w, h, rgb)) = developed else { return Ok(None) };
        crate::preview::encode_png(w, h, &rgb).map(Some).map_err(Reject::Storage)
    }

    /// What the dashboard's job page shows besides the image.
    pub fn job_view(&self, id: &str) -> Result<crate::model::JobView, Reject> {
        let (status, tiles, history, size) = {
            let st = self.state();
            let status = st.status(id)?.jobs.remove(0);
            let job = st.job(id).expect("listed");
            let history = job.adaptive.as_ref().map_or(Vec::new(), |a| a.history.clone());
            (status, st.leased_tiles(id), history, (job.spec.width, job.spec.height))
        };
        let preview = self.previews().get(id).map(|p| (p.version, p.scale));
        Ok(crate::model::JobView {
            status,
            width: size.0,
            height: size.1,
            leased_tiles: tiles,
            error_history: history,
            preview_version: preview.map(|p| p.0),
            preview_scale: preview.map_or(1, |p| p.1),
        })
    }

    /// Change a job's priority (it decides which job's units are leased first).
    pub fn set_priority(&self, id: &str, priority: i32) -> Result<(), Reject> {
        let (spec, files) = self.state().set_priority(id, priority)?;
        self.durable.update_job(id, &spec, &files).map_err(Reject::Storage)?;
        self.touch();
        Ok(())
    }

    pub fn fail(&self, worker: &str, lease: u64, error: &str) {
        self.state().fail(worker, lease, error);
        self.notify_work();
        self.persist_failures();
    }

    /// Renew a worker's leases: the ones it should drop, and whether it should drain.
    pub fn heartbeat(&self, worker: &str, leases: &[u64]) -> Result<(Vec<u64>, bool), Reject> {
        self.state().heartbeat(worker, leases)
    }

    /// A draining worker gives a unit back unrendered.
    pub fn release(&self, worker: &str, lease: u64) {
        self.state().release(worker, lease);
        self.notify_work();
    }

    /// Ask a worker to drain (it learns so at its next heartbeat).
    pub fn drain(&self, worker: &str) -> Result<(), Reject> {
        self.state().drain(worker).then_some(()).ok_or_else(|| Reject::UnknownWorker(worker.into()))
    }

    /// A worker's connection broke: its units go back to the queue.
    pub fn drop_worker(&self, worker: &str) -> usize {
        let n = self.state().drop_worker_leases(worker);
        self.notify_work();
        n
    }

    pub fn cancel(&self, id: &str) -> Result<bool, Reject> {
        let cancelled = self.state().cancel(id)?;
        if cancelled {
            self.notify_ended();
            self.durable.set_state(id, "cancelled", "").map_err(Reject::Storage)?;
        }
        Ok(cancelled)
    }

    pub fn status(&self, id: &str) -> Result<Status, Reject> {
        self.state().status(id)
    }

    /// A page of jobs, newest first, and every worker.
    pub fn status_of(&self, q: &crate::model::JobQuery) -> Result<Status, Reject> {
        self.state().status_of(q)
    }

    /// Forget a job (cancelled first if it still runs): its records, partials, image,
    /// and the scene files no other job uses.
    pub fn delete(&self, id: &str) -> Result<(), Reject> {
        self.cancel(id)?;
        self.durable.db().delete_job(id).map_err(Reject::Storage)?;
        self.state().forget_job(id);
        self.previews().remove(id);
        self.touch();
        let _ = std::fs::remove_file(self.store.result_path(id));
        self.notify_ended();
        let _files = self.files.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let keep: std::collections::HashSet<String> = {
            let st = self.state();
            let files = st.jobs().flat_map(|j| j.files.iter()).chain(st.guide_files());
            files.map(|f| f.sha256.clone()).collect()
        };
        let removed = self.store.collect_garbage(&keep, std::time::Duration::from_secs(600));
        tracing::info!(job = id, files_removed = removed, "job deleted");
        Ok(())
    }

    /// Delete finished jobs past the retention time.
    fn apply_retention(&self) {
        let Some(keep) = self.limits.retain_finished else { return };
        let old = self.state().ended_before(keep);
        for id in old {
            if let Err(e) = self.delete(&id) {
                tracing::warn!(job = %id, error = %e, "cannot delete a job past its retention");
            }
        }
    }

    pub fn job_state(&self, id: &str) -> Result<JobState, Reject> {
        self.state().job(id).map(|j| j.state).ok_or_else(|| Reject::UnknownJob(id.into()))
    }

    /// The finished image of a done job.
    pub fn result_path(&self, id: &str) -> Result<PathBuf, Reject> {
        match self.job_state(id)? {
            JobState::Done => Ok(self.store.result_path(id)),
            s => Err(Reject::BadJob(format!("job {id} is {}", s.name()))),
        }
    }

    /// Re-queue expired leases and end the rounds of budgeted jobs whose deadline
    /// passed (the service calls this ten times a second).
    pub fn tick(self: &Arc<Self>) {
        let (expired, advances, samples) = {
            let mut st = self.state();
            (st.expire(), st.enforce_deadlines(), st.counters.samples_committed)
        };
        self.observed().note_samples(self.clock.now(), samples);
        if expired > 0 {
            self.notify_work();
        }
        for a in advances {
            self.handle_advance(a);
        }
        self.apply_retention();
    }

    /// Carry out what a settled job needs: make its new round durable and open it for
    /// leasing, or write its image.
    fn handle_advance(self: &Arc<Self>, advance: Advance) {
        match advance {
            Advance::Plan(job) if job.is_empty() => {}
            Advance::Plan(job) => {
                let Some(mut planning) = self.state().begin_planning(&job) else { return };
                // The whole-image estimate, with the lock released: from the sums in
                // memory, or band by band from the stored partials.
                let round = match planning.plan() {
                    Some(round) => round,
                    None => {
                        let bands = crate::develop::Bands::new(planning.width, planning.height, &planning.stored);
                        let db = self.durable.db();
                        match crate::develop::estimate_from_partials(
                            db,
                            &job,
                            &bands,
                            planning.rects(),
                            planning.variance_factor,
                        ) {
                            Ok(tile_mse) => planning.plan_from(&tile_mse),
                            Err(e) => {
                                let why = format!("cannot read its partials to plan a round: {e}");
                                // Its sums go back, then the job fails (no image, no round).
                                let mut st = self.state();
                                st.finish_planning(planning, Err(kestrel_core::adaptive::StopReason::MaxSpp));
                                st.mark_done(&job, Err(why.clone()));
                                drop(st);
                                self.notify_ended();
                                let _ = self.durable.set_state(&job, "failed", &why);
                                return;
                            }
                        }
                    }
                };
                let next = self.state().finish_planning(planning, round);
                self.handle_advance(next);
            }
            Advance::Complete(job) => self.finish_job(job),
            Advance::Learn(job) => {
                let Some(learning) = self.state().begin_learning(&job) else { return };
                // The next guide, with the lock released; its file is durable before
                // any lease can name it.
                let learned = learning.learn();
                let stored = self.store.write_blob(&learned.file.sha256, &learned.bytes).map(|()| learned);
                let next = self.state().finish_learning(learning, stored);
                self.persist_failures();
                self.handle_advance(next);
            }
            Advance::Round { job, round, units } => match self.durable.insert_round(&job, round, &units) {
                Ok(()) => {
                    let range =
                        units.first().map_or(0, |u| u.index as usize)..units.last().map_or(0, |u| u.index as usize + 1);
                    self.state().activate_units(&job, range);
                    self.notify_work();
                }
                Err(e) => {
                    tracing::error!(job = %job, round, error = %e, "cannot record a round");
                    self.state().mark_done(&job, Err(format!("cannot record round {round}: {e}")));
                    self.notify_ended();
                    let _ = self.durable.set_state(&job, "failed", &e);
                }
            },
        }
    }

    /// Record jobs that failed in the durable store.
    fn persist_failures(&self) {
        let failed: Vec<(String, String)> = std::mem::take(&mut self.state().failed_jobs);
        if !failed.is_empty() {
            self.notify_ended();
        }
        for (job, error) in failed {
            if let Err(e) = self.durable.set_state(&job, "failed", &error) {
                tracing::error!(job = %job, error = %e, "cannot record a failed job");
            }
        }
    }

    /// Develop a finished job's image and write it, on rayon: from the sums in memory
    /// for an adaptive job (which it then no longer holds), otherwise band by band from
    /// the stored partials.
    fn finish_job(self: &Arc<Self>, job_id: String) {
        let source = {
            let mut st = self.state();
            st.job_mut(&job_id).map(|j| {
                let units = j.committed_blocks();
                // Taken, not copied: nothing reads a finishing job's sums again, and an
                // adaptive job's can be gigabytes.
                (j.accum.take(), units, (j.spec.width, j.spec.height), j.spec.channels, j.spec.alpha)
            })
        };
        let Some((accum, units, size, channels, alpha)) = source else { return };
        let path = self.store.result_path(&job_id);
        let farm = self.clone();
        rayon::spawn(move || {
            let db = farm.durable.db();
            let res = match accum {
                Some(block) => {
                    kestrel_core::imageio::write_image_as(&path, &block.develop(), channels).map_err(|e| e.to_string())
                }
                None => crate::develop::write_from_partials(db, &job_id, size, &units, channels, alpha, &path),
            };
            // The image is durable before the job is recorded as done, then partials go.
            let recorded = match &res {
                Ok(()) => farm.durable.set_state(&job_id, "done", ""),
                Err(e) => farm.durable.set_state(&job_id, "failed", e),
            };
            if let Err(e) = &recorded {
                tracing::error!(job = %job_id, error = %e, "cannot record the finished job");
            } else if res.is_ok() {
                db.drop_partials(&job_id);
            }
            farm.state().mark_done(&job_id, res);
            farm.notify_ended();
        });
    }
}

#[cfg(test)]
mod tests;
