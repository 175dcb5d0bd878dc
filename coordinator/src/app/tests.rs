//! The application layer's orderings and lifecycle, over the real database with writes
//! that can be held or made to fail.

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
    harness_with(Limits::default())
}

fn harness_with(limits: Limits) -> Harness {
    harness_on(limits, FarmConfig { lease_seconds: 10.0, ..Default::default() })
}

fn harness_on(limits: Limits, config: FarmConfig) -> Harness {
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
    let farm = Farm::open_with(config, dir.path(), limits, clock.clone(), gated).unwrap();
    Harness { farm, clock, entered, release, dir }
}

/// A one-unit job (4 x 4 pixels, 2 spp) with a real scene file in its bundle.
fn submit<D: Durable>(farm: &Farm<D>) -> Result<(String, u32), Reject> {
    let scene = b"<scene version=\"3.0.0\"/>";
    let files =
        vec![BundleFile { path: "s.xml".into(), sha256: kestrel_proto::sha256_hex(scene), size: scene.len() as u64 }];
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
        (FarmConfig { target_unit_seconds: Some(f64::NAN), ..Default::default() }, "target unit seconds NaN"),
        (FarmConfig { target_unit_seconds: Some(0.0), ..Default::default() }, "target unit seconds 0"),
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
    let files =
        vec![BundleFile { path: "s.xml".into(), sha256: kestrel_proto::sha256_hex(scene), size: scene.len() as u64 }];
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

#[test]
fn deleted_and_expired_jobs_leave_nothing_but_what_others_share() {
    let h = harness_with(Limits { retain_finished: Some(Duration::from_secs(3600)), ..Default::default() });
    let (farm, clock, dir) = (h.farm, h.clock, h.dir);
    let w = farm.register("w", 1);
    // Three jobs on the same scene file; the first two finish.
    let ids: Vec<String> = (0..3).map(|_| submit(&farm).unwrap().0).collect();
    for _ in 0..2 {
        let l = farm.lease(&w).unwrap().unwrap();
        let (meta, payload) = partial_for(&farm, &w, &l);
        farm.complete(&meta, &payload).unwrap();
    }
    wait_for(&farm, &ids[0], JobState::Done);
    wait_for(&farm, &ids[1], JobState::Done);
    // Paging: newest first, filtered by state.
    let page = farm.status_of(&crate::model::JobQuery { limit: 1, ..Default::default() }).unwrap();
    assert_eq!((page.jobs.len(), page.jobs_total, page.jobs[0].job_id.as_str()), (1, 3, ids[2].as_str()));
    let done = farm.status_of(&crate::model::JobQuery { state: Some("done".into()), ..Default::default() }).unwrap();
    assert_eq!(done.jobs.iter().map(|j| j.job_id.clone()).collect::<Vec<_>>(), vec![ids[1].clone(), ids[0].clone()]);
    assert!(farm.status_of(&crate::model::JobQuery { state: Some("lost".into()), ..Default::default() }).is_err());
    // Deleting a finished job removes its image and records; the scene file stays,
    // the third job uses it.
    let image = farm.result_path(&ids[0]).unwrap();
    assert!(image.exists());
    farm.delete(&ids[0]).unwrap();
    assert!(!image.exists());
    assert_eq!(farm.status(&ids[0]), Err(Reject::UnknownJob(ids[0].clone())));
    assert!(Db::open(dir.path()).unwrap().load().unwrap().iter().all(|j| j.id != ids[0]));
    let scene = kestrel_proto::sha256_hex(b"<scene version=\"3.0.0\"/>");
    assert!(farm.store().has_blob(&scene));
    // The second is past retention an hour after it ended; the running third is not.
    clock.advance(Duration::from_secs(3601));
    farm.tick();
    assert_eq!(farm.status(&ids[1]), Err(Reject::UnknownJob(ids[1].clone())));
    assert_eq!(farm.job_state(&ids[2]), Ok(JobState::Queued));
    // Deleting the last job that uses the file removes it (once it is old enough
    // that no upload in progress can be relying on it).
    let blob = farm.store().blob_path(&scene);
    let old = std::time::SystemTime::now() - Duration::from_secs(3600);
    std::fs::File::options().write(true).open(&blob).unwrap().set_modified(old).unwrap();
    farm.delete(&ids[2]).unwrap();
    assert!(!farm.store().has_blob(&scene));
    assert!(farm.lease(&w).unwrap().is_none(), "a deleted running job hands out nothing");
}

/// An adaptive job too large to keep its sums in memory plans its rounds band by band
/// from its stored partials: the same rounds and the same image, bit for bit.
#[test]
fn an_adaptive_job_planned_from_disk_makes_the_same_rounds_and_image() {
    let run = |config: FarmConfig| {
        let h = harness_on(Limits::default(), config);
        let w = h.farm.register("w", 1);
        let id = adaptive_job_with_commits(&h.farm, &w, 0, 0);
        let mut units = Vec::new();
        while h.farm.job_state(&id).unwrap().is_live() {
            let Some(l) = h.farm.lease(&w).unwrap() else { continue };
            // Noise that differs by tile, so the rounds differ by tile.
            let noise = if l.unit.tile.x0 == 0 { 0.2 } else { 2.0 };
            let (meta, b) = noisy_partial(&h.farm.state(), &w, &l, 1.0, noise);
            h.farm.complete(&meta, &kestrel_core::film::wire::encode(&b)).unwrap();
            units.push((l.unit.tile, l.unit.samples.clone()));
        }
        wait_for(&h.farm, &id, JobState::Done);
        let st = h.farm.status(&id).unwrap().jobs.remove(0);
        let image = std::fs::read(h.farm.result_path(&id).unwrap()).unwrap();
        (units, st.rounds, st.estimated_error.to_bits(), image)
    };
    let in_memory = run(FarmConfig { lease_seconds: 10.0, ..Default::default() });
    let from_disk = run(FarmConfig { lease_seconds: 10.0, max_adaptive_sums_bytes: 1, ..Default::default() });
    assert!(from_disk.1 >= 2, "several rounds: {}", from_disk.1);
    assert_eq!((&in_memory.0, in_memory.1, in_memory.2), (&from_disk.0, from_disk.1, from_disk.2));
    assert!(in_memory.3 == from_disk.3, "the images differ");
}
