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
use crate::state::{Advance, Committed, FarmConfig, FarmState, JobState, Reject, UnitState};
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
}

impl Default for Limits {
    fn default() -> Self {
        Limits { max_bundle_bytes: 4 << 30, max_uploads: 4 }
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
    fn set_state(&self, id: &str, state: &str, error: &str) -> Result<(), String> {
        self.db().set_state(id, state, error)
    }
    fn insert_split(&self, job: &str, unit: u32, at: u64, rest: u32) -> Result<(), String> {
        self.db().insert_split(job, unit, at, rest)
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
}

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
        let mut state = FarmState::new(config, clock, db.next_boot()?, &db.site()?);
        for j in db.load()? {
            let id = j.id.clone();
            let alpha = j.spec.alpha;
            state.restore_job(j, |u| db.read_partial(&id, u), |u, rect| db.partial_is_whole(&id, u, rect, alpha));
        }
        let farm = Arc::new(Farm {
            state: Mutex::new(state),
            durable,
            store,
            limits,
            work: Notify::new(),
            job_ended: Notify::new(),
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
        let (id, units) = self.state().submit(spec, files)?;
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
        self.work.notify_waiters();
        Ok((id, units))
    }

    pub fn register(&self, name: &str, threads: u32) -> String {
        let id = self.state().register(name, threads);
        // A new worker may take units that failed on every other one.
        self.work.notify_waiters();
        id
    }

    pub fn knows_worker(&self, worker: &str) -> bool {
        self.state().workers.contains_key(worker)
    }

    pub fn lease(&self, worker: &str) -> Result<Option<LeaseGrant>, Reject> {
        self.state().lease(worker)
    }

    /// Check a partial's header before its payload is read; an invalid one is a failed
    /// attempt of its unit.
    pub fn check_partial(&self, h: &PartialMeta) -> Result<Rect, Reject> {
        let checked = self.state().check_header(h);
        if let Err(Reject::Invalid(why)) = &checked {
            self.fail(&h.worker_id, h.lease_id, &format!("invalid partial: {why}"));
        }
        checked
    }

    /// Take a unit's partial: decode and check it, make it durable, then count it (and
    /// plan the next round or write the image if it was the last).
    pub fn complete(self: &Arc<Self>, h: &PartialMeta, payload: &[u8]) -> Result<(), Reject> {
        let rect = self.check_partial(h)?;
        let block = match kestrel_core::film::wire::decode(rect, payload) {
            Ok(b) => b,
            Err(e) => {
                self.fail(&h.worker_id, h.lease_id, &format!("invalid partial: {e}"));
                return Err(Reject::Invalid(e.to_string()));
            }
        };
        let valid = self.state().validate_partial(h, &block);
        self.persist_failures();
        valid?;
        // A drained worker's partial: the cut is durable before the partial, so a crash
        // in between re-renders the shortened unit and never loses the rest.
        let split = self.state().split_unit(h)?;
        if let Some((unit, at, rest)) = split {
            if let Err(e) = self.durable.insert_split(&h.job_id, unit, at, rest) {
                let why = format!("cannot record a drained unit's cut: {e}");
                self.state().mark_done(&h.job_id, Err(why.clone()));
                self.job_ended.notify_waiters();
                let _ = self.durable.set_state(&h.job_id, "failed", &why);
                return Err(Reject::Storage(why));
            }
        }
        // If the lease lapses meanwhile, the unit's next render is the same bits, so a
        // partial recorded here is never wrong, only early.
        self.durable
            .commit_payload(&h.job_id, h.unit_index, rect, payload)
            .map_err(|e| Reject::Storage(format!("cannot store the partial: {e}")))?;
        let committed = {
            let mut st = self.state();
            if let Some((_, _, rest)) = split {
                st.activate_units(&h.job_id, rest as usize..rest as usize + 1);
                self.work.notify_waiters();
            }
            st.complete_validated(h, &block)?
        };
        match committed {
            Committed::Unit => {}
            Committed::JobComplete(job) => self.finish_job(job),
            Committed::Round(advance) => self.handle_advance(advance),
        }
        Ok(())
    }

    pub fn fail(&self, worker: &str, lease: u64, error: &str) {
        self.state().fail(worker, lease, error);
        self.work.notify_waiters();
        self.persist_failures();
    }

    /// Renew a worker's leases: the ones it should drop, and whether it should drain.
    pub fn heartbeat(&self, worker: &str, leases: &[u64]) -> Result<(Vec<u64>, bool), Reject> {
        self.state().heartbeat(worker, leases)
    }

    /// A draining worker gives a unit back unrendered.
    pub fn release(&self, worker: &str, lease: u64) {
        self.state().release(worker, lease);
        self.work.notify_waiters();
    }

    /// Ask a worker to drain (it learns so at its next heartbeat).
    pub fn drain(&self, worker: &str) -> Result<(), Reject> {
        self.state().drain(worker).then_some(()).ok_or_else(|| Reject::UnknownWorker(worker.into()))
    }

    /// A worker's connection broke: its units go back to the queue.
    pub fn drop_worker(&self, worker: &str) -> usize {
        let n = self.state().drop_worker_leases(worker);
        self.work.notify_waiters();
        n
    }

    pub fn cancel(&self, id: &str) -> Result<bool, Reject> {
        let cancelled = self.state().cancel(id)?;
        if cancelled {
            self.job_ended.notify_waiters();
            self.durable.set_state(id, "cancelled", "").map_err(Reject::Storage)?;
        }
        Ok(cancelled)
    }

    pub fn status(&self, id: &str) -> Result<Status, Reject> {
        self.state().status(id)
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
        let (expired, advances) = {
            let mut st = self.state();
            (st.expire(), st.enforce_deadlines())
        };
        if expired > 0 {
            self.work.notify_waiters();
        }
        for a in advances {
            self.handle_advance(a);
        }
    }

    /// Carry out what a settled job needs: make its new round durable and open it for
    /// leasing, or write its image.
    fn handle_advance(self: &Arc<Self>, advance: Advance) {
        match advance {
            Advance::Plan(job) if job.is_empty() => {}
            Advance::Plan(job) => {
                let Some(mut planning) = self.state().begin_planning(&job) else { return };
                // The whole-image estimate, with the lock released.
                let round = planning.plan();
                let next = self.state().finish_planning(planning, round);
                self.handle_advance(next);
            }
            Advance::Complete(job) => self.finish_job(job),
            Advance::Round { job, round, units } => match self.durable.insert_round(&job, round, &units) {
                Ok(()) => {
                    let range =
                        units.first().map_or(0, |u| u.index as usize)..units.last().map_or(0, |u| u.index as usize + 1);
                    self.state().activate_units(&job, range);
                    self.work.notify_waiters();
                }
                Err(e) => {
                    tracing::error!(job = %job, round, error = %e, "cannot record a round");
                    self.state().mark_done(&job, Err(format!("cannot record round {round}: {e}")));
                    self.job_ended.notify_waiters();
                    let _ = self.durable.set_state(&job, "failed", &e);
                }
            },
        }
    }

    /// Record jobs that failed in the durable store.
    fn persist_failures(&self) {
        let failed: Vec<(String, String)> = std::mem::take(&mut self.state().failed_jobs);
        if !failed.is_empty() {
            self.job_ended.notify_waiters();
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
                let units: Vec<(u32, Rect, Rect)> = (0..j.units.len())
                    .filter(|&u| j.unit_state[u] == UnitState::Done)
                    .map(|u| (u as u32, j.units[u].tile, j.expected_block(u)))
                    .collect();
                // Taken, not copied: nothing reads a finishing job's sums again, and an
                // adaptive job's can be gigabytes.
                (j.accum.take(), units, j.spec.width, j.spec.height, j.spec.alpha)
            })
        };
        let Some((accum, units, width, height, alpha)) = source else { return };
        let path = self.store.result_path(&job_id);
        let farm = self.clone();
        rayon::spawn(move || {
            let db = farm.durable.db();
            let res = match accum {
                Some(block) => kestrel_core::imageio::write_exr(&path, &block.develop()).map_err(|e| e.to_string()),
                None => crate::develop::write_from_partials(db, &job_id, width, height, &units, alpha, &path),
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
            farm.job_ended.notify_waiters();
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::ManualClock;
    use crate::state::tests::{adaptive_spec, noisy_partial, spec};
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::mpsc;
    use std::time::Duration;

    /// The real database, with writes that can be held (to look at the farm while
    /// one is in progress) or made to fail.
    struct Gated {
        db: Db,
        hold: AtomicBool,
        fail: AtomicBool,
        entered: Mutex<mpsc::Sender<&'static str>>,
        release: Mutex<mpsc::Receiver<()>>,
    }

    impl Gated {
        fn pass(&self, what: &'static str) -> Result<(), String> {
            if self.hold.load(Ordering::SeqCst) {
                self.entered.lock().unwrap().send(what).unwrap();
                self.release.lock().unwrap().recv().unwrap();
            }
            if self.fail.load(Ordering::SeqCst) {
                return Err(format!("{what}: disk full"));
            }
            Ok(())
        }
    }

    impl Durable for Gated {
        fn db(&self) -> &Db {
            &self.db
        }
        fn insert_job(&self, id: &str, seq: u64, spec: &JobSpec, files: &[BundleFile]) -> Result<(), String> {
            self.pass("insert_job")?;
            self.db.insert_job(id, seq, spec, files)
        }
        fn commit_payload(&self, job: &str, unit: u32, rect: Rect, payload: &[u8]) -> Result<(), String> {
            self.pass("commit_payload")?;
            self.db.commit_payload(job, unit, rect, payload)
        }
    }

    struct Harness {
        farm: Arc<Farm<Gated>>,
        clock: Arc<ManualClock>,
        entered: mpsc::Receiver<&'static str>,
        release: mpsc::Sender<()>,
        dir: tempfile::TempDir,
    }

    fn harness() -> Harness {
        let dir = tempfile::tempdir().unwrap();
        let (entered_tx, entered) = mpsc::channel();
        let (release, release_rx) = mpsc::channel();
        let gated = Gated {
            db: Db::open(dir.path()).unwrap(),
            hold: AtomicBool::new(false),
            fail: AtomicBool::new(false),
            entered: Mutex::new(entered_tx),
            release: Mutex::new(release_rx),
        };
        let clock = Arc::new(ManualClock::default());
        let config = FarmConfig { lease_seconds: 10.0, ..Default::default() };
        let farm = Farm::open_with(config, dir.path(), Limits::default(), clock.clone(), gated).unwrap();
        Harness { farm, clock, entered, release, dir }
    }

    /// A one-unit job (4 x 4 pixels, 2 spp) with a real scene file in its bundle.
    fn submit<D: Durable>(farm: &Farm<D>) -> Result<(String, u32), Reject> {
        let scene = b"<scene version=\"3.0.0\"/>";
        let files = vec![BundleFile {
            path: "s.xml".into(),
            sha256: kestrel_proto::sha256_hex(scene),
            size: scene.len() as u64,
        }];
        let mut upload = farm.begin_upload(&files).unwrap();
        upload.chunk(&files[0].sha256, scene).unwrap();
        farm.submit(spec(4, 4, 2, 4, 2), files, upload)
    }

    fn partial_for(farm: &Farm<Gated>, worker: &str, l: &LeaseGrant) -> (PartialMeta, Vec<u8>) {
        let (h, b) = noisy_partial(&farm.state(), worker, l, 0.5, 0.0);
        (h, kestrel_core::film::wire::encode(&b))
    }

    fn wait_for(farm: &Farm<Gated>, id: &str, state: JobState) {
        let t = std::time::Instant::now();
        while farm.job_state(id).unwrap() != state {
            assert!(t.elapsed() < Duration::from_secs(10), "job {id} never became {}", state.name());
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    #[test]
    fn a_job_is_durable_before_its_first_lease() {
        let h = harness();
        let w = h.farm.register("w", 1);
        h.farm.durable.hold.store(true, Ordering::SeqCst);
        let farm = h.farm.clone();
        let submitting = std::thread::spawn(move || submit(&farm));
        assert_eq!(h.entered.recv().unwrap(), "insert_job");
        // Admitted, being recorded: nothing of it may be handed out yet.
        assert!(h.farm.lease(&w).unwrap().is_none());
        h.release.send(()).unwrap();
        let (id, units) = submitting.join().unwrap().unwrap();
        assert_eq!(units, 1);
        assert!(Db::open(h.dir.path()).unwrap().load().unwrap().iter().any(|j| j.id == id), "in the database");
        assert!(h.farm.lease(&w).unwrap().is_some());
        // A job that cannot be recorded is refused, and nothing of it remains.
        h.farm.durable.hold.store(false, Ordering::SeqCst);
        h.farm.durable.fail.store(true, Ordering::SeqCst);
        let err = submit(&h.farm).unwrap_err();
        assert!(matches!(&err, Reject::Storage(m) if m.contains("disk full")), "{err}");
        assert_eq!(h.farm.status("").unwrap().jobs.len(), 1, "only the first job");
        assert!(h.farm.lease(&w).unwrap().is_none());
    }

    #[test]
    fn a_commit_is_durable_before_it_counts() {
        let h = harness();
        let w = h.farm.register("w", 1);
        let (id, _) = submit(&h.farm).unwrap();
        let l = h.farm.lease(&w).unwrap().unwrap();
        let (meta, payload) = partial_for(&h.farm, &w, &l);
        // A partial that cannot be stored does not count, and its unit is rendered again.
        h.farm.durable.fail.store(true, Ordering::SeqCst);
        assert!(matches!(h.farm.complete(&meta, &payload), Err(Reject::Storage(_))));
        assert_eq!(h.farm.status(&id).unwrap().jobs[0].units_done, 0);
        h.farm.durable.fail.store(false, Ordering::SeqCst);
        h.clock.advance(Duration::from_secs(11));
        h.farm.tick();
        let l = h.farm.lease(&w).unwrap().expect("the unit is leased again after its lease lapsed");
        let (meta, payload) = partial_for(&h.farm, &w, &l);
        // While the partial is being recorded it does not count yet.
        h.farm.durable.hold.store(true, Ordering::SeqCst);
        let farm = h.farm.clone();
        let completing = std::thread::spawn(move || farm.complete(&meta, &payload));
        assert_eq!(h.entered.recv().unwrap(), "commit_payload");
        assert_eq!(h.farm.status(&id).unwrap().jobs[0].units_done, 0);
        h.release.send(()).unwrap();
        completing.join().unwrap().unwrap();
        assert_eq!(h.farm.status(&id).unwrap().jobs[0].units_done, 1);
        // The last unit: the image is written, then the job is recorded as done.
        wait_for(&h.farm, &id, JobState::Done);
        let stored = Db::open(h.dir.path()).unwrap().load().unwrap();
        assert_eq!(stored.iter().find(|j| j.id == id).unwrap().state, "done");
        let image = kestrel_core::imageio::read_exr(&h.farm.result_path(&id).unwrap()).unwrap();
        assert_eq!((image.width, image.height), (4, 4));
    }

    #[test]
    fn job_ids_are_unique_across_data_dirs_and_lifetimes() {
        let (a, b) = (harness(), harness());
        let (ja, jb) = (submit(&a.farm).unwrap().0, submit(&b.farm).unwrap().0);
        assert_ne!(ja, jb, "two fresh data dirs");
        assert!(ja.starts_with("job-1-"), "{ja}");
        let dir = a.dir;
        drop(a.farm);
        let again = Farm::open(FarmConfig::default(), dir.path(), Limits::default(), Arc::new(ManualClock::default()));
        let (jc, _) = submit(&again.unwrap()).unwrap();
        assert!(jc != ja && jc != jb && jc.ends_with(&ja[6..]), "the same data dir, a later job: {jc} after {ja}");
    }

    #[test]
    fn settings_that_mean_nothing_are_refused_and_a_panic_poisons_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let clock = Arc::new(ManualClock::default());
        for (bad, why) in [
            (FarmConfig { lease_seconds: f64::INFINITY, ..Default::default() }, "lease seconds inf"),
            (FarmConfig { lease_seconds: f64::NAN, ..Default::default() }, "lease seconds NaN"),
            (FarmConfig { heartbeat_seconds: 100.0, ..Default::default() }, "shorter than the lease"),
            (FarmConfig { max_attempts: 0, ..Default::default() }, "max attempts 0"),
            (FarmConfig { default_tile: 0, ..Default::default() }, "default tile 0"),
        ] {
            let err = Farm::open(bad, dir.path(), Limits::default(), clock.clone()).err().unwrap();
            assert!(err.contains(why), "{why}: {err}");
        }
        let h = harness();
        let w = h.farm.register("w", 1);
        let farm = h.farm.clone();
        let panicked = std::thread::spawn(move || {
            let _held = farm.state();
            panic!("a bug in one request");
        })
        .join();
        assert!(panicked.is_err());
        submit(&h.farm).unwrap();
        assert!(h.farm.lease(&w).unwrap().is_some(), "the farm goes on after a panic under its lock");
    }

    /// Submit an adaptive 64 x 32 job and commit `units` of its first round (noise 1
    /// per sample, so it needs a second round).
    fn adaptive_job_with_commits(farm: &Arc<Farm<Gated>>, worker: &str, units: usize, priority: i32) -> String {
        let scene = b"<scene version=\"3.0.0\"/>";
        let files = vec![BundleFile {
            path: "s.xml".into(),
            sha256: kestrel_proto::sha256_hex(scene),
            size: scene.len() as u64,
        }];
        let mut upload = farm.begin_upload(&files).unwrap();
        upload.chunk(&files[0].sha256, scene).unwrap();
        let mut spec = adaptive_spec(64, 32, 4, Some(0.01), None);
        spec.schedule.priority = priority;
        let (id, _) = farm.submit(spec, files, upload).unwrap();
        for _ in 0..units {
            let l = farm.lease(worker).unwrap().unwrap();
            let (h, b) = noisy_partial(&farm.state(), worker, &l, 1.0, 1.0);
            farm.complete(&h, &kestrel_core::film::wire::encode(&b)).unwrap();
        }
        id
    }

    #[test]
    fn damaged_state_on_disk_costs_a_unit_or_a_job_never_the_coordinator() {
        let h = harness();
        let w = h.farm.register("w", 1);
        // A: two units of its first round committed. B: its first round done (4 units),
        // so a second round is stored.
        let b = adaptive_job_with_commits(&h.farm, &w, 4, 0);
        let a = adaptive_job_with_commits(&h.farm, &w, 2, 1);
        assert_eq!(h.farm.status(&b).unwrap().jobs[0].rounds, 2);
        let dir = h.dir;
        drop(h.farm);
        // A's first partial is cut short; B's stored round is garbage.
        let part = dir.path().join("partials").join(&a).join("0.bin");
        let bytes = std::fs::read(&part).unwrap();
        std::fs::write(&part, &bytes[..bytes.len() / 2]).unwrap();
        let conn = rusqlite::Connection::open(dir.path().join("state.sqlite")).unwrap();
        conn.execute("UPDATE rounds SET units = x'00' WHERE job = ?1", [&b]).unwrap();
        drop(conn);
        let farm = Farm::open(FarmConfig::default(), dir.path(), Limits::default(), Arc::new(ManualClock::default()))
            .expect("the coordinator comes up");
        let st = farm.status("").unwrap();
        let find = |id: &str| st.jobs.iter().find(|j| j.job_id == id).unwrap();
        let (ja, jb) = (find(&a), find(&b));
        assert_eq!((ja.state, ja.units_done), ("running", 1), "A lost only its damaged unit: {ja:?}");
        assert_eq!(jb.state, "failed");
        assert!(jb.error.contains("cannot be restored") && jb.error.contains("whole units"), "{}", jb.error);
        // The damaged unit is rendered again; the failure is recorded.
        let w = farm.register("w", 1);
        let l = farm.lease(&w).unwrap().unwrap();
        assert_eq!((l.job_id.as_str(), l.unit.index), (a.as_str(), 0));
        let stored = Db::open(dir.path()).unwrap().load().unwrap();
        assert_eq!(stored.iter().find(|j| j.id == b).unwrap().state, "failed");
    }
}
