//! The state's rules, on a manual clock: leasing, expiry, retries, quarantine,
//! priorities, limits, adaptive rounds and restore.

use super::*;
use crate::clock::{Clock, ManualClock};
use crate::db::StoredJob;
use crate::model::{BundleFile, LeaseGrant, PartialMeta};
use crate::plan::UnitSpec;
use kestrel_core::adaptive::Controls;
use kestrel_core::film::{Block, Filter, Rect};
use kestrel_core::job::{JobOptions, JobSpec, Schedule};
use kestrel_core::math::{Spectrum, Vec2};
use kestrel_core::sampler::SamplerKind;
use std::sync::Arc;
use std::time::Duration;

pub(crate) fn spec(w: u32, h: u32, spp: u32, tile: u32, per: u32) -> JobSpec {
    JobSpec {
        scene_path: "s.xml".into(),
        options: JobOptions::default(),
        schedule: Schedule { tile_size: tile, spp_per_unit: per, ..Default::default() },
        width: w,
        height: h,
        filter_margin: 1,
        spp,
        seed: 0,
        sampler: SamplerKind::Independent,
        variance_factor: 1.0,
        alpha: false,
        channels: kestrel_core::imageio::Channels::Rgb,
        guide_bounds: None,
    }
}

pub(crate) fn adaptive_spec(w: u32, h: u32, per: u32, target: Option<f64>, budget: Option<f64>) -> JobSpec {
    let controls = Controls { target_error: target, time_budget: budget, max_spp: 4096 };
    JobSpec { options: JobOptions { adaptive: Some(controls), ..Default::default() }, ..spec(w, h, 1, 0, per) }
}

pub(crate) fn files() -> Vec<BundleFile> {
    vec![BundleFile { path: "s.xml".into(), sha256: "00".into(), size: 1 }]
}

/// A farm on a clock that moves only when told.
pub(crate) fn farm(config: FarmConfig) -> (FarmState, Arc<ManualClock>) {
    let clock = Arc::new(ManualClock::default());
    (FarmState::new(config, clock.clone(), 0, "test"), clock)
}

/// Submit as the application layer does once the job is durable: admitted, then
/// activated.
pub(crate) fn submit(s: &mut FarmState, spec: JobSpec) -> Result<(String, u32), Reject> {
    let (id, n) = s.submit(spec, files())?;
    s.activate(&id);
    Ok((id, n))
}

/// A partial for a lease whose tile pixels each take the unit's samples, at
/// luminance `mean +- sqrt(var)` alternately (so the moments hold exactly that mean
/// and, for an even count, that per-sample variance), through the film's own API.
pub(crate) fn noisy_partial(s: &FarmState, worker: &str, l: &LeaseGrant, mean: f64, var: f64) -> (PartialMeta, Block) {
    noisy_partial_by(s, worker, l, mean, |_| var)
}

/// [`noisy_partial`] with a per-sample variance that depends on the pixel's column (a
/// unit of an adaptive round can span tiles of different noise).
pub(crate) fn noisy_partial_by(
    s: &FarmState,
    worker: &str,
    l: &LeaseGrant,
    mean: f64,
    var_at: impl Fn(u32) -> f64,
) -> (PartialMeta, Block) {
    let job = s.job(&l.job_id).unwrap();
    let rect = job.expected_block(l.unit.index as usize);
    let mut b = Block::new(rect);
    let tile = l.unit.tile;
    let n = l.unit.samples.end - l.unit.samples.start;
    let box_filter = Filter::box_filter();
    for y in tile.y0..tile.y0 + tile.h {
        for x in tile.x0..tile.x0 + tile.w {
            let sd = var_at(x).sqrt();
            for i in 0..n {
                let v = if i % 2 == 0 { mean + sd } else { mean - sd };
                let v = Spectrum::splat(v as f32);
                b.splat(&box_filter, Vec2::new(x as f32 + 0.5, y as f32 + 0.5), v);
                b.add_moment(x, y, v);
            }
        }
    }
    let h = PartialMeta {
        worker_id: worker.into(),
        lease_id: l.lease_id,
        job_id: l.job_id.clone(),
        unit_index: l.unit.index,
        block: rect,
        samples: tile.area() * n,
        render_seconds: 0.0,
        payload_bytes: kestrel_core::film::wire::payload_bytes(rect.area(), false).unwrap(),
        sample_end: None,
        guide_stats_bytes: 0,
    };
    (h, b)
}

pub(crate) fn header(s: &FarmState, worker: &str, l: &LeaseGrant) -> (PartialMeta, Block) {
    noisy_partial(s, worker, l, 0.5, 0.0)
}

/// A running job as the durable store would give it back after a restart.
pub(crate) fn stored_running(
    s: &FarmState,
    job: &str,
    committed: Vec<u32>,
    rounds: Vec<Vec<UnitSpec>>,
    splits: Vec<(u32, u64, u32)>,
) -> StoredJob {
    StoredJob {
        id: job.to_string(),
        seq: 1,
        spec: s.job(job).unwrap().spec.as_ref().clone(),
        files: files(),
        state: "running".into(),
        error: String::new(),
        committed,
        rounds: Ok(rounds),
        splits,
    }
}

/// Complete a unit as the application layer does, planning a settled adaptive job's
/// next round at once.
fn commit(s: &mut FarmState, h: &PartialMeta, b: &Block) -> Result<Committed, Reject> {
    Ok(match s.complete(h, b, &[])? {
        Committed::Round(a) => match s.plan_now(a) {
            Advance::Complete(id) => Committed::JobComplete(id),
            round => Committed::Round(round),
        },
        c => c,
    })
}

/// Lease and complete every leasable unit; the partial's noise depends on the column.
fn drain(
    s: &mut FarmState,
    w: &str,
    var_at: impl Fn(u32) -> f64,
) -> (Vec<Committed>, Vec<(Rect, std::ops::Range<u64>)>) {
    let (mut out, mut rendered) = (Vec::new(), Vec::new());
    while let Some(l) = s.lease(w).unwrap() {
        rendered.push((l.unit.tile, l.unit.samples.clone()));
        let (h, b) = noisy_partial_by(s, w, &l, 1.0, &var_at);
        out.push(commit(s, &h, &b).unwrap());
    }
    (out, rendered)
}

#[test]
fn adaptive_rounds_give_noisy_tiles_more_until_the_target_holds() {
    let (mut s, _clock) = farm(FarmConfig::default());
    // Two 32-pixel tiles; 8 spp in units of 4 for the first round, both tiles in each
    // (the same range: they share units).
    let (job, n) = submit(&mut s, adaptive_spec(64, 32, 4, Some(0.1), None)).unwrap();
    assert_eq!(n, 2);
    let w = s.register("a", 1);
    // Left tile: no noise. Right tile: per-sample variance 1 (relMSE 1/(8 x 1.01) at 8 spp).
    let noise = |x: u32| if x < 32 { 0.0 } else { 1.0 };
    let (done, _) = drain(&mut s, &w, noise);
    let Some(Committed::Round(Advance::Round { round: 2, units, .. })) = done.last() else {
        panic!("expected a second round, got {done:?}")
    };
    assert!(units.iter().all(|u| u.tile.x0 == 32 && u.samples.start >= 8), "{units:?}");
    // Not leasable until the round is durable.
    assert!(s.lease(&w).unwrap().is_none());
    s.activate(&job);
    // The image needs relMSE 0.01: the right tile must reach 0.02, i.e. ~50 spp (x margin).
    let (done, rendered) = drain(&mut s, &w, noise);
    let end = rendered.iter().map(|(_, r)| r.end).max().unwrap();
    assert!((50..=64).contains(&end), "{rendered:?}");
    assert_eq!(done.last(), Some(&Committed::JobComplete(job.clone())));
    let st = s.status(&job).unwrap().jobs.remove(0);
    assert_eq!(st.rounds, 2);
    assert!(st.estimated_error > 0.0 && st.estimated_error <= 0.1, "{st:?}");
    assert_eq!(st.samples_total, 32 * 32 * (8 + end));
}

#[test]
fn past_the_deadline_unleased_units_are_skipped() {
    let (mut s, clock) = farm(FarmConfig::default());
    let w = s.register("a", 1);
    // Deadline during the first round (1 spp; 17 tiles, two units): that round still
    // completes, then the job is done.
    let (job, n) = submit(&mut s, adaptive_spec(17 * 32, 32, 1, None, Some(3600.0))).unwrap();
    assert_eq!(n, 2);
    assert!(s.job(&job).unwrap().spec.schedule.deadline_unix_ms.unwrap() >= clock.unix_ms() + 3_599_000);
    let l = s.lease(&w).unwrap().unwrap();
    assert!({
        clock.advance(Duration::from_secs(7200));
        s.enforce_deadlines()
    }
    .is_empty());
    let (h, b) = noisy_partial(&s, &w, &l, 1.0, 1.0);
    commit(&mut s, &h, &b).unwrap();
    let (done, _) = drain(&mut s, &w, |_| 1.0);
    assert_eq!(done, vec![Committed::JobComplete(job.clone())]);
    assert!(s.job(&job).unwrap().unit_state.iter().all(|u| *u == UnitState::Done));
    // Deadline during the second round: the unleased unit is skipped, the leased one
    // still counts, and then the job is done.
    // 17 tiles in a row: a unit spans at most 16.
    let (job, _) = submit(&mut s, adaptive_spec(17 * 32, 32, 1, None, Some(3600.0))).unwrap();
    let (done, _) = drain(&mut s, &w, |_| 1.0);
    let Some(Committed::Round(Advance::Round { units, .. })) = done.last() else { panic!("{done:?}") };
    assert_eq!(units.len(), 2, "every tile doubles to 2 spp: 16 tiles in one unit, 1 in the other");
    s.activate(&job);
    let held = s.lease(&w).unwrap().unwrap();
    assert!({
        clock.advance(Duration::from_secs(7200));
        s.enforce_deadlines()
    }
    .is_empty());
    assert!(s.lease(&w).unwrap().is_none());
    let (h, b) = noisy_partial(&s, &w, &held, 1.0, 1.0);
    assert_eq!(commit(&mut s, &h, &b).unwrap(), Committed::JobComplete(job.clone()));
    assert_eq!(s.job(&job).unwrap().units_skipped, 1);
}

#[test]
fn restored_adaptive_jobs_keep_their_rounds_and_their_sums() {
    let (mut s, _clock) = farm(FarmConfig::default());
    let spec = adaptive_spec(64, 32, 4, Some(0.1), None);
    let (job, _) = submit(&mut s, spec.clone()).unwrap();
    let w = s.register("a", 1);
    // The first round, keeping every committed partial as the database would.
    let mut partials = std::collections::HashMap::new();
    let mut last = None;
    while let Some(l) = s.lease(&w).unwrap() {
        let (h, b) = noisy_partial_by(&s, &w, &l, 1.0, |x| if x < 32 { 0.0 } else { 1.0 });
        partials.insert(h.unit_index, b.clone());
        last = Some(commit(&mut s, &h, &b).unwrap());
    }
    let Some(Committed::Round(Advance::Round { units, .. })) = last else { panic!() };
    s.activate(&job);
    let before: Vec<UnitSpec> = s.job(&job).unwrap().units.clone();
    let accum = s.job(&job).unwrap().accum.clone().unwrap();
    let committed: Vec<u32> = partials.keys().copied().collect();
    let mut r = FarmState::new(FarmConfig::default(), Arc::new(ManualClock::default()), 1, "test");
    let stored = stored_running(&s, &job, committed.clone(), vec![units.clone()], Vec::new());
    r.restore_job(
        stored,
        |u| partials.get(&u).cloned().ok_or_else(|| format!("no partial for unit {u}")),
        |_, _| true,
        |_| unreachable!(),
    );
    let restored = r.job(&job).unwrap();
    assert_eq!(restored.units, before);
    assert_eq!(restored.adaptive.as_ref().unwrap().planner.rounds(), 2);
    assert_eq!(restored.units_done as usize, committed.len());
    // The sums are rebuilt from the stored partials to the very bits they had.
    assert_eq!(restored.accum.as_ref().unwrap(), &accum);
    assert!(r.resume_settled().is_empty());
}

#[test]
fn lease_complete_and_finish() {
    let (mut s, _clock) = farm(FarmConfig::default());
    let (job, n) = submit(&mut s, spec(10, 6, 4, 5, 2)).unwrap();
    assert_eq!(n, 2 * 2 * 2);
    let w = s.register("a", 1);
    let mut last = None;
    for _ in 0..n {
        let l = s.lease(&w).unwrap().unwrap();
        let (h, b) = header(&s, &w, &l);
        last = Some(commit(&mut s, &h, &b).unwrap());
        // The same result again is stale: never counted twice.
        assert_eq!(commit(&mut s, &h, &b), Err(Reject::StaleLease(l.lease_id)));
    }
    assert_eq!(last, Some(Committed::JobComplete(job.clone())));
    assert!(s.lease(&w).unwrap().is_none());
    assert_eq!(s.job(&job).unwrap().units_done, n);
}

#[test]
fn expired_leases_are_reissued_and_late_results_discarded() {
    let (mut s, clock) = farm(FarmConfig { lease_seconds: 10.0, ..Default::default() });
    submit(&mut s, spec(4, 4, 1, 4, 1)).unwrap();
    let a = s.register("a", 1);
    let b = s.register("b", 1);
    let la = s.lease(&a).unwrap().unwrap();
    assert!(s.lease(&b).unwrap().is_none(), "one unit only");
    clock.advance(Duration::from_secs(11));
    assert_eq!(s.expire(), 1);
    let lb = s.lease(&b).unwrap().unwrap();
    assert_ne!(la.lease_id, lb.lease_id);
    let (ha, blk) = header(&s, &a, &la);
    assert_eq!(commit(&mut s, &ha, &blk), Err(Reject::StaleLease(la.lease_id)));
    let (hb, blk) = header(&s, &b, &lb);
    assert!(commit(&mut s, &hb, &blk).is_ok());
}

#[test]
fn a_lost_worker_gives_its_units_back_at_once() {
    let (mut s, _clock) = farm(FarmConfig { lease_seconds: 1000.0, ..Default::default() });
    submit(&mut s, spec(8, 4, 1, 4, 1)).unwrap();
    let (a, b) = (s.register("a", 1), s.register("b", 1));
    let la = s.lease(&a).unwrap().unwrap();
    let _lb = s.lease(&b).unwrap().unwrap();
    assert!(s.lease(&b).unwrap().is_none());
    assert_eq!(s.drop_worker_leases(&a), 1);
    let again = s.lease(&b).unwrap().unwrap();
    assert_eq!(again.unit.index, la.unit.index);
    let (h, blk) = header(&s, &a, &la);
    assert_eq!(commit(&mut s, &h, &blk), Err(Reject::StaleLease(la.lease_id)));
}

#[test]
fn heartbeats_keep_leases_alive() {
    let (mut s, clock) = farm(FarmConfig { lease_seconds: 10.0, ..Default::default() });
    submit(&mut s, spec(4, 4, 1, 4, 1)).unwrap();
    let a = s.register("a", 1);
    let l = s.lease(&a).unwrap().unwrap();
    clock.advance(Duration::from_secs(8));
    assert!(s.heartbeat(&a, &[l.lease_id]).unwrap().0.is_empty());
    clock.advance(Duration::from_secs(4));
    assert_eq!(s.expire(), 0, "12 s after the lease, 4 s after the heartbeat");
    clock.advance(Duration::from_secs(7));
    assert_eq!(s.expire(), 1, "19 s after the lease, 11 s after the heartbeat");
    clock.advance(Duration::from_secs(1));
    assert_eq!(s.heartbeat(&a, &[l.lease_id]).unwrap().0, vec![l.lease_id]);
}

#[test]
fn bad_partials_are_rejected() {
    let (mut s, _clock) = farm(FarmConfig { max_attempts: 10, quarantine_after: 10, ..Default::default() });
    submit(&mut s, spec(8, 8, 2, 4, 2)).unwrap();
    let a = s.register("a", 1);
    let l = s.lease(&a).unwrap().unwrap();
    let (h, b) = header(&s, &a, &l);
    let mut wrong = h.clone();
    wrong.samples += 1;
    assert!(matches!(commit(&mut s, &wrong, &b), Err(Reject::Invalid(m)) if m.contains("samples")));
    let l = s.lease(&a).unwrap().unwrap();
    let (h, b) = header(&s, &a, &l);
    let mut wrong = h.clone();
    wrong.block = Rect { x0: 0, y0: 0, w: 1, h: 1 };
    assert!(matches!(commit(&mut s, &wrong, &b), Err(Reject::Invalid(m)) if m.contains("block")));
    // Each rejection re-queues the unit under a new lease, and counts as an attempt.
    let l = s.lease(&a).unwrap().unwrap();
    let (h, b) = header(&s, &a, &l);
    let mut bad = b.clone();
    // Negative weights are genuine with negative-lobe filters, but not beyond what
    // the unit's samples can bring.
    bad.data[0][3] = -(1i128 << 100);
    assert!(matches!(commit(&mut s, &h, &bad), Err(Reject::Invalid(m)) if m.contains("impossible")));
    assert_eq!(commit(&mut s, &h, &b), Err(Reject::StaleLease(h.lease_id)), "the rejected lease is gone");
    // A coverage plane the job did not ask for.
    let l = s.lease(&a).unwrap().unwrap();
    let (h, b) = header(&s, &a, &l);
    let mut with_alpha = b.clone();
    with_alpha.alpha = Some(vec![0; b.data.len()]);
    assert!(matches!(commit(&mut s, &h, &with_alpha), Err(Reject::Invalid(m)) if m.contains("alpha")));
    let l = s.lease(&a).unwrap().unwrap();
    let (h, b) = header(&s, &a, &l);
    assert!(commit(&mut s, &h, &b).is_ok());
}

#[test]
fn failures_retry_then_fail_the_job_and_quarantine() {
    let (mut s, _clock) = farm(FarmConfig { max_attempts: 2, quarantine_after: 2, ..Default::default() });
    let (job, _) = submit(&mut s, spec(4, 4, 1, 4, 1)).unwrap();
    let a = s.register("a", 1);
    let l = s.lease(&a).unwrap().unwrap();
    s.fail(&a, l.lease_id, "out of memory");
    assert_eq!(s.job(&job).unwrap().state, JobState::Running);
    let l = s.lease(&a).unwrap().unwrap();
    s.fail(&a, l.lease_id, "out of memory");
    let j = s.job(&job).unwrap();
    assert_eq!(j.state, JobState::Failed);
    assert!(j.error.contains("out of memory") && j.error.contains("from worker-0-1"), "{}", j.error);
    assert!(s.workers[&a].quarantined);
}

#[test]
fn a_failed_unit_goes_to_another_worker() {
    let (mut s, _clock) = farm(FarmConfig { max_attempts: 5, quarantine_after: 5, ..Default::default() });
    submit(&mut s, spec(4, 4, 1, 4, 1)).unwrap();
    let (a, b) = (s.register("a", 1), s.register("b", 1));
    let l = s.lease(&a).unwrap().unwrap();
    s.fail(&a, l.lease_id, "driver crash");
    assert!(s.lease(&a).unwrap().is_none(), "not back to the worker it failed on");
    let l = s.lease(&b).unwrap().unwrap();
    s.fail(&b, l.lease_id, "driver crash");
    // Every worker has failed it: any of them may try again.
    assert!(s.lease(&a).unwrap().is_some());
}

#[test]
fn priorities_then_fifo() {
    let (mut s, _clock) = farm(FarmConfig::default());
    let (j1, _) = submit(&mut s, spec(4, 4, 1, 4, 1)).unwrap();
    let mut hi = spec(4, 4, 1, 4, 1);
    hi.schedule.priority = 5;
    let (j2, _) = submit(&mut s, hi).unwrap();
    let (j3, _) = submit(&mut s, spec(4, 4, 1, 4, 1)).unwrap();
    let a = s.register("a", 1);
    let order: Vec<String> = (0..3).map(|_| s.lease(&a).unwrap().unwrap().job_id).collect();
    assert_eq!(order, vec![j2, j1, j3]);
}

#[test]
fn oversized_jobs_are_refused() {
    let (mut s, _clock) = farm(FarmConfig { max_samples: 1000, ..Default::default() });
    let err = submit(&mut s, spec(100, 100, 1, 4, 1)).unwrap_err().to_string();
    assert!(err.contains("limit of 1000"), "{err}");
    // An adaptive job is judged by its max spp, and its controls must make sense.
    let (mut s, _clock) = farm(FarmConfig { max_samples: 1 << 20, ..Default::default() });
    let mut huge = adaptive_spec(64, 64, 4, Some(0.1), None);
    huge.options.adaptive.as_mut().unwrap().max_spp = 1 << 10;
    assert!(submit(&mut s, huge).unwrap_err().to_string().contains("limit"));
    for (bad, why) in [
        (adaptive_spec(64, 64, 4, Some(f64::NAN), None), "target error"),
        (adaptive_spec(64, 64, 4, None, Some(-5.0)), "time budget"),
        (JobSpec { variance_factor: 0.0, ..adaptive_spec(64, 64, 4, Some(0.1), None) }, "variance factor"),
        (JobSpec { variance_factor: f64::NAN, ..adaptive_spec(64, 64, 4, Some(0.1), None) }, "variance factor"),
    ] {
        let err = submit(&mut s, bad).unwrap_err().to_string();
        assert!(err.contains(why), "{err}");
    }
    assert!(s.jobs().next().is_none());
}

#[test]
fn a_drained_partial_cuts_its_unit_and_the_rest_is_leased_once_recorded() {
    let (mut s, _clock) = farm(FarmConfig::default());
    let (job, n) = submit(&mut s, spec(4, 4, 8, 4, 8)).unwrap();
    assert_eq!(n, 1);
    let w = s.register("a", 1);
    let l = s.lease(&w).unwrap().unwrap();
    // The worker finished samples 0..3 of 0..8.
    let cut = LeaseGrant { unit: UnitSpec { samples: 0..3, ..l.unit.clone() }, ..l.clone() };
    let (mut h, b) = noisy_partial(&s, &w, &cut, 0.5, 0.0);
    h.sample_end = Some(3);
    let mut beyond = h.clone();
    beyond.sample_end = Some(9);
    assert!(matches!(s.check_header(&beyond), Err(Reject::Invalid(m)) if m.contains("outside the unit")));
    s.validate_partial(&h, &b, &[]).unwrap();
    assert_eq!(s.split_unit(&h).unwrap(), Some((0, 3, 1)));
    assert_eq!(s.complete_validated(&h, &b, None).unwrap(), Committed::Unit);
    // The rest is not leasable until its cut is durable.
    assert!(s.lease(&w).unwrap().is_none());
    s.activate_units(&job, 1..2);
    let rest = s.lease(&w).unwrap().unwrap();
    assert_eq!((rest.unit.index, rest.unit.samples.clone()), (1, 3..8));
    let (h2, b2) = noisy_partial(&s, &w, &rest, 0.5, 0.0);
    assert_eq!(commit(&mut s, &h2, &b2).unwrap(), Committed::JobComplete(job.clone()));
    let st = s.status(&job).unwrap().jobs.remove(0);
    assert_eq!((st.samples_done, st.samples_received), (16 * 8, 16 * 8), "no sample rendered twice");
    // A restart replays the cut.
    let stored = stored_running(&s, &job, vec![0], Vec::new(), vec![(0, 3, 1)]);
    let mut r = FarmState::new(FarmConfig::default(), Arc::new(ManualClock::default()), 1, "test");
    r.restore_job(stored, |_| Err("not read".into()), |_, _| true, |_| unreachable!());
    let restored = r.job(&job).unwrap();
    assert_eq!(restored.units, s.job(&job).unwrap().units);
    assert_eq!((restored.units_done, restored.state), (1, JobState::Running));
}

/// One step of a careless or hostile farm: any message with any numbers.
#[derive(Debug, Clone)]
enum Op {
    Submit {
        w: u32,
        h: u32,
        spp: u32,
        tile: u32,
        per: u32,
        margin: u32,
        adaptive: Option<(f64, f64, u64)>,
    },
    Register,
    Lease(usize),
    /// A partial for one of the current leases, its header tampered with by `skew`.
    Complete {
        lease: usize,
        skew: u8,
        end: u64,
        noise: f64,
    },
    Fail(usize),
    Release(usize),
    Heartbeat(usize),
    Advance(u32),
    Cancel(usize),
    Drain(usize),
}

fn op() -> impl proptest::strategy::Strategy<Value = Op> {
    use proptest::prelude::*;
    let odd = prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(-1.0), Just(0.0), 1e-3..2.0f64];
    prop_oneof![
        (
            0..300u32,
            0..200u32,
            0..40u32,
            0..70u32,
            0..20u32,
            0..10u32,
            proptest::option::of((odd.clone(), odd, 0..5000u64))
        )
            .prop_map(|(w, h, spp, tile, per, margin, adaptive)| Op::Submit {
                w,
                h,
                spp,
                tile,
                per,
                margin,
                adaptive
            }),
        Just(Op::Register),
        (0..4usize).prop_map(Op::Lease),
        (0..8usize, 0..6u8, 0..80u64, 0.0..2.0f64).prop_map(|(lease, skew, end, noise)| Op::Complete {
            lease,
            skew,
            end,
            noise
        }),
        (0..8usize).prop_map(Op::Fail),
        (0..8usize).prop_map(Op::Release),
        (0..4usize).prop_map(Op::Heartbeat),
        (0..200u32).prop_map(Op::Advance),
        (0..6usize).prop_map(Op::Cancel),
        (0..4usize).prop_map(Op::Drain),
    ]
}

proptest::proptest! {
    #![proptest_config(proptest::test_runner::Config {
        cases: 2000,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x6661_726d),
        ..Default::default()
    })]

    /// Whatever arrives in whatever order, the state never panics, never counts a
    /// sample twice, and never claims more than it planned.
    #[test]
    fn any_sequence_of_messages_keeps_the_state_sound(ops in proptest::collection::vec(op(), 1..60)) {
        let (mut s, clock) = farm(FarmConfig { max_attempts: 4, quarantine_after: 50, ..Default::default() });
        let (mut workers, mut jobs, mut leases): (Vec<String>, Vec<String>, Vec<(String, LeaseGrant)>) = Default::default();
        for op in ops {
            match op {
                Op::Submit { w, h, spp, tile, per, margin, adaptive } => {
                    let mut spec = spec(w, h, spp, tile, per);
                    spec.filter_margin = margin;
                    if let Some((t, b, m)) = adaptive {
                        spec.options.adaptive = Some(Controls { target_error: Some(t), time_budget: (b > 1.0).then_some(b), max_spp: m });
                    }
                    if let Ok((id, _)) = submit(&mut s, spec) {
                        jobs.push(id);
                    }
                }
                Op::Register => workers.push(s.register("w", 1)),
                Op::Lease(i) => {
                    if let Some(w) = workers.get(i) {
                        if let Ok(Some(l)) = s.lease(w) {
                            leases.push((w.clone(), l));
                        }
                    }
                }
                Op::Complete { lease, skew, end, noise } => {
                    if let Some((w, l)) = leases.get(lease).cloned() {
                        let (mut h, b) = noisy_partial(&s, &w, &l, 1.0, noise);
                        match skew {
                            1 => h.samples += 1,
                            2 => h.sample_end = Some(end),
                            3 => h.block.w += 1,
                            4 => h.lease_id ^= 1,
                            _ => {}
                        }
                        if s.validate_partial(&h, &b, &[]).is_ok() && s.split_unit(&h).is_ok() {
                            if let Ok(Committed::Round(a)) = s.complete_validated(&h, &b, None) {
                                let next = s.plan_now(a);
                                if let Advance::Round { job, .. } = next {
                                    s.activate(&job);
                                }
                            }
                            s.activate(&h.job_id);
                        }
                    }
                }
                Op::Fail(i) => {
                    if let Some((w, l)) = leases.get(i) {
                        s.fail(w, l.lease_id, "boom");
                    }
                }
                Op::Release(i) => {
                    if let Some((w, l)) = leases.get(i) {
                        s.release(w, l.lease_id);
                    }
                }
                Op::Heartbeat(i) => {
                    if let Some(w) = workers.get(i) {
                        let ids: Vec<u64> = leases.iter().map(|(_, l)| l.lease_id).collect();
                        let _ = s.heartbeat(w, &ids);
                    }
                }
                Op::Advance(secs) => {
                    clock.advance(Duration::from_secs(secs as u64));
                    s.expire();
                    for a in s.enforce_deadlines() {
                        s.plan_now(a);
                    }
                }
                Op::Cancel(i) => {
                    if let Some(j) = jobs.get(i) {
                        let _ = s.cancel(j);
                    }
                }
                Op::Drain(i) => {
                    if let Some(w) = workers.get(i) {
                        s.drain(w);
                    }
                }
            }
            for j in s.jobs() {
                let planned: u64 = (0..j.units.len()).map(|u| j.unit_samples(u)).sum();
                proptest::prop_assert!((j.units_done + j.units_skipped) as usize <= j.units.len());
                proptest::prop_assert!(j.samples_done <= planned, "{} done of {planned} planned", j.samples_done);
                proptest::prop_assert!(j.samples_done <= j.samples_received);
            }
        }
    }
}

/// Lease and commit every leasable unit as if a worker rendered `rate` samples/s.
fn drain_at(s: &mut FarmState, w: &str, rate: f64) -> (Vec<Committed>, Vec<UnitSpec>) {
    let (mut out, mut rendered) = (Vec::new(), Vec::new());
    while let Some(l) = s.lease(w).unwrap() {
        rendered.push(l.unit.clone());
        let (mut h, b) = noisy_partial(s, w, &l, 1.0, 0.0);
        h.render_seconds = h.samples as f64 / rate;
        out.push(commit(s, &h, &b).unwrap());
    }
    (out, rendered)
}

#[test]
fn sized_jobs_plan_their_rest_from_the_pilots_speed() {
    let config = FarmConfig { target_unit_seconds: Some(2.0), ..FarmConfig::default() };
    let (mut s, _clock) = farm(config.clone());
    let w = s.register("a", 1);
    // 8 x 4 tiles of 32 x 32 at 64 spp: a pilot of 16 tiles at 4 spp first.
    let (job, n) = submit(&mut s, spec(256, 128, 64, 32, 0)).unwrap();
    assert_eq!(n as usize, PILOT_TILES);
    let (done, pilot) = drain_at(&mut s, &w, 1e4);
    assert!(pilot.iter().all(|u| u.samples == (0..PILOT_SPP)));
    let Some(Committed::Round(Advance::Round { round: 1, units, .. })) = done.last() else { panic!("{done:?}") };
    // 2 s at 1e4 samples/s over 1024 pixels: 20 spp per unit (the last of a tile shorter).
    assert!(units.iter().all(|u| u.samples.end - u.samples.start <= 20), "{units:?}");
    assert!(units.iter().filter(|u| u.samples.end - u.samples.start == 20).count() >= units.len() / 2);
    // Not leasable until durable, then the job completes with every sample rendered once.
    assert!(s.lease(&w).unwrap().is_none());
    let rest = units.clone();
    s.activate(&job);
    let (done, _) = drain_at(&mut s, &w, 1e4);
    assert_eq!(done.last(), Some(&Committed::JobComplete(job.clone())));
    assert_eq!(s.job(&job).unwrap().samples_done, 256 * 128 * 64);

    // A restart replays the stored rest exactly.
    let all: Vec<u32> = (0..s.job(&job).unwrap().units.len() as u32).collect();
    let before = s.job(&job).unwrap().units.clone();
    let mut r = FarmState::new(config.clone(), Arc::new(ManualClock::default()), 1, "test");
    r.restore_job(
        stored_running(&s, &job, all[..20].to_vec(), vec![rest], Vec::new()),
        |_| unreachable!(),
        |_, _| true,
        |_| unreachable!(),
    );
    assert_eq!(r.job(&job).unwrap().units, before);
    assert!(r.resume_settled().is_empty());
    // A restart after the pilot but before its rest was stored sizes the rest again,
    // without a measured speed: the default unit size, within the job's samples.
    let mut r = FarmState::new(config, Arc::new(ManualClock::default()), 1, "test");
    r.restore_job(
        stored_running(&s, &job, all[..16].to_vec(), Vec::new(), Vec::new()),
        |_| unreachable!(),
        |_, _| true,
        |_| unreachable!(),
    );
    assert_eq!(r.job(&job).unwrap().state, JobState::Running);
    let Some(Advance::Round { units, .. }) = r.resume_settled().pop() else { panic!() };
    assert_eq!(units.len(), 32, "one unit per tile: 64 spp, or 60 after the pilot");
}

#[test]
fn a_jobs_own_unit_size_wins_over_the_coordinators_target() {
    let config = FarmConfig { target_unit_seconds: Some(2.0), ..FarmConfig::default() };
    let (mut s, _clock) = farm(config);
    let (job, n) = submit(&mut s, spec(64, 64, 16, 32, 8)).unwrap();
    assert_eq!(n, 4 * 2);
    assert_eq!(s.job(&job).unwrap().sizing, None);
    // A job's own target wins over both defaults; a tiny image's pilot is all its tiles.
    let (mut s, _clock) = farm(FarmConfig::default());
    let sized = JobSpec {
        schedule: Schedule { tile_size: 32, target_unit_seconds: Some(0.5), ..Default::default() },
        ..spec(64, 64, 3, 32, 0)
    };
    let (job, n) = submit(&mut s, sized).unwrap();
    assert_eq!(n, 4);
    let w = s.register("a", 1);
    // 3 spp: the pilot covers it all, and the job ends without a rest.
    let (done, _) = drain_at(&mut s, &w, 1e4);
    assert_eq!(done.last(), Some(&Committed::JobComplete(job)));
    // Nonsense targets are refused.
    for t in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e9] {
        let bad = JobSpec {
            schedule: Schedule { target_unit_seconds: Some(t), ..Default::default() },
            ..spec(8, 8, 3, 4, 0)
        };
        assert!(matches!(s.submit(bad, files()), Err(Reject::BadJob(e)) if e.contains("target unit seconds")));
    }
}

#[test]
fn adaptive_rounds_are_sized_from_the_speed_so_far() {
    let (mut s, _clock) = farm(FarmConfig::default());
    let mut spec = adaptive_spec(64, 32, 4, Some(0.1), None);
    spec.schedule.target_unit_seconds = Some(1.0);
    let (_job, _) = submit(&mut s, spec).unwrap();
    let w = s.register("a", 1);
    let (mut out, mut rendered) = (Vec::new(), Vec::new());
    while let Some(l) = s.lease(&w).unwrap() {
        rendered.push(l.unit.clone());
        let (mut h, b) = noisy_partial_by(&s, &w, &l, 1.0, |x| if x < 32 { 0.0 } else { 1.0 });
        h.render_seconds = h.samples as f64 / 4096.0;
        out.push(commit(&mut s, &h, &b).unwrap());
    }
    // The first round keeps its 4 spp units; the second: 1 s at 4096 samples/s over
    // 1024 pixels is 4 spp, sized, not the job's spp_per_unit.
    assert!(rendered.iter().all(|u| u.samples.end - u.samples.start == 4));
    let Some(Committed::Round(Advance::Round { units, .. })) = out.last() else { panic!("{out:?}") };
    assert!(units.iter().all(|u| u.samples.end - u.samples.start <= 4), "{units:?}");
    assert!(units.len() > 2);
}
