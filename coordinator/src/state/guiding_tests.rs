//! A guided job's rounds in the state: one learning round at a time, statistics merged
//! exactly once per committed unit and checked before they count, the next guide built
//! from them alone, leases naming the files it is rebuilt from, and a restore that
//! rebuilds the same guides.

use super::tests::{adaptive_spec, farm, noisy_partial, spec, stored_running, submit};
use super::*;
use crate::model::{LeaseGrant, PartialMeta};
use kestrel_core::film::Block;
use kestrel_core::guiding::{wire, Recorder};
use kestrel_core::job::JobSpec;
use kestrel_core::math::Vec3;

fn guided_spec() -> JobSpec {
    // 7 spp: rounds of 1, 2 and 4 samples; 4 tiles.
    JobSpec { guide_bounds: Some([0.0, 0.0, 0.0, 1.0, 2.0, 1.0]), ..spec(16, 16, 7, 8, 2) }
}

/// A unit's partial with statistics its samples could record: one record per sample,
/// spread over the guide's leaves by the unit's tile.
fn guided_partial(s: &FarmState, worker: &str, l: &LeaseGrant) -> (PartialMeta, Block, Vec<u8>) {
    // Noisy, so an adaptive job's error estimate keeps asking for rounds.
    let (mut h, b) = noisy_partial(s, worker, l, 0.5, 0.04);
    let guide = s.job(&l.job_id).unwrap().unit_guide(l.unit.index as usize).unwrap();
    let rec = Recorder::new(&guide);
    for i in 0..h.samples {
        let p = Vec3::new(l.unit.tile.x0 as f32 / 16.0, (i % 7) as f32 / 3.5, 0.5);
        let leaf = guide.leaf_of(p, Vec3::Y);
        rec.record(&guide, leaf, (i % guide.dtree(leaf).slots() as u64) as u32, 0.25 + i as f32);
    }
    let bytes = wire::encode(&rec.stats());
    h.guide_stats_bytes = bytes.len() as u64;
    (h, b, bytes)
}

/// Lease and commit every leasable unit of the job; the stats each unit sent.
fn commit_round(s: &mut FarmState, w: &str) -> (Vec<Committed>, Vec<Vec<u8>>, Vec<LeaseGrant>) {
    let (mut out, mut sent, mut leases) = (Vec::new(), Vec::new(), Vec::new());
    while let Some(l) = s.lease(w).unwrap() {
        let (h, b, bytes) = guided_partial(s, w, &l);
        out.push(s.complete(&h, &b, &bytes).unwrap());
        sent.push(bytes);
        leases.push(l);
    }
    (out, sent, leases)
}

/// Build the next guide as the application layer does (its file is "stored").
fn learn(s: &mut FarmState, id: &str) -> Vec<crate::plan::UnitSpec> {
    let l = s.begin_learning(id).expect("a round to learn from");
    let learned = l.learn();
    let Advance::Round { units, .. } = s.finish_learning(l, Ok(learned)) else { panic!("no next round") };
    let range = units[0].index as usize..units.last().unwrap().index as usize + 1;
    s.activate_units(id, range);
    units
}

#[test]
fn a_guided_job_learns_round_by_round_and_merges_each_unit_once() {
    let (mut s, _) = farm(FarmConfig::default());
    let w = s.register("w", 1);
    let (id, n) = submit(&mut s, guided_spec()).unwrap();
    assert_eq!(n, 4, "the first round: every tile at one sample");
    let g0 = s.job(&id).unwrap().unit_guide(0).unwrap();

    // Round 0: no statistics files yet; a duplicate result is refused, not merged.
    let l = s.lease(&w).unwrap().unwrap();
    assert!(l.guide_rounds.is_empty());
    let (h, b, bytes) = guided_partial(&s, &w, &l);
    // No statistics, too many bytes, or another guide's: refused, the unit retried.
    for bad in [0, wire::max_bytes(&g0) + 1] {
        let h = PartialMeta { guide_stats_bytes: bad, ..h.clone() };
        assert!(matches!(s.check_header(&h), Err(Reject::Invalid(_))), "{bad} bytes");
    }
    let other = kestrel_core::guiding::Guide::initial(Vec3::ZERO, Vec3::ONE).next(&wire::decode(&bytes, &g0).unwrap());
    let foreign = wire::encode(&kestrel_core::guiding::GuideStats::empty(&other));
    let hf = PartialMeta { guide_stats_bytes: foreign.len() as u64, ..h.clone() };
    let err = s.complete(&hf, &b, &foreign).unwrap_err().to_string();
    assert!(err.contains("guide statistics"), "{err}");
    let l = s.lease(&w).unwrap().unwrap();
    let (h, b, bytes) = guided_partial(&s, &w, &l);
    assert_eq!(s.complete(&h, &b, &bytes).unwrap(), Committed::Unit);
    assert_eq!(s.complete(&h, &b, &bytes), Err(Reject::StaleLease(h.lease_id)));
    let (done, sent, _) = commit_round(&mut s, &w);
    assert_eq!(done.last(), Some(&Committed::Round(Advance::Learn(id.clone()))));
    assert!(s.lease(&w).unwrap().is_none(), "nothing to lease while the next guide is built");

    // The merged statistics are the units' sums, each once.
    let mut expect = kestrel_core::guiding::GuideStats::empty(&g0);
    for b in std::iter::once(&bytes).chain(&sent) {
        expect.merge(&wire::decode(b, &g0).unwrap());
    }
    let l = s.begin_learning(&id).unwrap();
    assert_eq!(l.stats, expect);
    let learned = l.learn();
    let Advance::Round { round: 1, units, .. } = s.finish_learning(l, Ok(learned)) else { panic!() };
    assert!(units.iter().all(|u| u.samples == (1..3)), "round 1: samples 1..3");
    s.activate_units(&id, units[0].index as usize..units.last().unwrap().index as usize + 1);

    // Round 1's leases name round 0's statistics; its guide is the one they make.
    let g1 = g0.next(&expect);
    let l = s.lease(&w).unwrap().unwrap();
    assert_eq!(l.guide_rounds.len(), 1);
    assert_eq!(l.guide_rounds[0].sha256, kestrel_proto::sha256_hex(&wire::encode(&expect)));
    let guide = s.job(&id).unwrap().unit_guide(l.unit.index as usize).unwrap();
    assert_eq!((guide.leaves(), guide.slots()), (g1.leaves(), g1.slots()));
    s.fail(&w, l.lease_id, "try again");
    let (done, _, _) = commit_round(&mut s, &w);
    assert_eq!(done.last(), Some(&Committed::Round(Advance::Learn(id.clone()))));
    learn(&mut s, &id);
    let (done, _, leases) = commit_round(&mut s, &w);
    assert!(leases.iter().all(|l| l.guide_rounds.len() == 2));
    assert_eq!(done.last(), Some(&Committed::JobComplete(id.clone())), "three rounds for 7 spp");
    assert_eq!(s.status(&id).unwrap().jobs[0].rounds, 3);
    assert_eq!(s.job(&id).unwrap().samples_done, 16 * 16 * 7);
}

#[test]
fn a_restored_guided_job_rebuilds_its_guides_from_the_stored_statistics() {
    let (mut s, _) = farm(FarmConfig::default());
    let w = s.register("w", 1);
    let (id, _) = submit(&mut s, guided_spec()).unwrap();
    let (_, mut stored, _) = commit_round(&mut s, &w);
    let round1 = learn(&mut s, &id);
    // Two of round 1's four units are in when the coordinator dies.
    for _ in 0..2 {
        let l = s.lease(&w).unwrap().unwrap();
        let (h, b, bytes) = guided_partial(&s, &w, &l);
        s.complete(&h, &b, &bytes).unwrap();
        stored.push(bytes);
    }
    let committed: Vec<u32> = (0..6).collect();
    let job = s.job(&id).unwrap();
    let (files_before, current_before) = {
        let g = job.guiding.as_ref().unwrap();
        (g.files.clone(), g.current.clone())
    };
    let restore = |stats: &dyn Fn(u32) -> Result<Vec<u8>, String>| {
        let mut r = FarmState::new(FarmConfig::default(), Arc::new(crate::clock::ManualClock::default()), 1, "test");
        let st = stored_running(&s, &id, committed.clone(), vec![round1.clone()], Vec::new());
        r.restore_job(st, |_| unreachable!(), |_, _| true, stats);
        r
    };
    let r = restore(&|u| Ok(stored[u as usize].clone()));
    let job = r.job(&id).unwrap();
    let g = job.guiding.as_ref().unwrap();
    assert_eq!(g.files, files_before, "the same guide files");
    assert_eq!(g.current, current_before, "round 1's committed units merged again");
    assert_eq!((job.units_done, job.state), (6, JobState::Running));
    assert_eq!(r.restored_files.len(), 1);
    // A damaged statistics file in the round being rendered: that unit is rendered again.
    let r = restore(&|u| if u == 5 { Err("gone".into()) } else { Ok(stored[u as usize].clone()) });
    assert_eq!(r.job(&id).unwrap().units_done, 5);
    // In an earlier round its guide steered what came after: the job fails, saying why.
    let r = restore(&|u| if u == 1 { Ok(vec![1, 2, 3]) } else { Ok(stored[u as usize].clone()) });
    let job = r.job(&id).unwrap();
    assert_eq!(job.state, JobState::Failed);
    assert!(job.error.contains("unit 1 (round 0)"), "{}", job.error);
}

#[test]
fn an_adaptive_guided_job_plans_each_round_then_learns_its_guide() {
    let (mut s, _) = farm(FarmConfig::default());
    let w = s.register("w", 1);
    let spec = JobSpec { guide_bounds: Some([0.0; 6]), ..adaptive_spec(64, 64, 4, Some(1e-6), None) };
    let (id, _) = submit(&mut s, spec).unwrap();
    let (done, _, leases) = commit_round(&mut s, &w);
    assert!(leases.iter().all(|l| l.guide_rounds.is_empty()));
    // Its round is planned from the sums first (as `kestrel` plans it), then learned.
    assert_eq!(done.last(), Some(&Committed::Round(Advance::Plan(id.clone()))));
    assert_eq!(s.plan_now(Advance::Plan(id.clone())), Advance::Learn(id.clone()));
    assert!(s.lease(&w).unwrap().is_none(), "its units wait for their guide");
    assert!(s.enforce_deadlines().is_empty(), "a settled job being learned is not advanced again");
    let units = learn(&mut s, &id);
    assert!(!units.is_empty());
    let (done, _, leases) = commit_round(&mut s, &w);
    assert!(leases.iter().all(|l| l.guide_rounds.len() == 1));
    assert_eq!(done.last(), Some(&Committed::Round(Advance::Plan(id.clone()))));
    // A restore replays the planner's rounds and the guides they learned.
    let job = s.job(&id).unwrap();
    let (files, rounds) =
        (job.guiding.as_ref().unwrap().files.clone(), job.guiding.as_ref().unwrap().unit_round.clone());
    let all: Vec<u32> = (0..job.units.len() as u32).collect();
    let mut r = FarmState::new(FarmConfig::default(), Arc::new(crate::clock::ManualClock::default()), 1, "test");
    let (first, _, _, _) = r.initial_units(&job.spec);
    let stored = stored_running(&s, &id, all, vec![job.units[first.len()..].to_vec()], Vec::new());
    // What each unit sent (the same bits again: the partials are pure functions of it).
    let sent = |u: u32| {
        let job = s.job(&id).unwrap();
        let l = LeaseGrant {
            lease_id: 0,
            job_id: id.clone(),
            unit: job.units[u as usize].clone(),
            spec: job.spec.clone(),
            files: job.files.clone(),
            deadline_seconds: 1.0,
            guide_rounds: Vec::new(),
        };
        guided_partial(&s, &w, &l)
    };
    r.restore_job(stored, |u| Ok(sent(u).1), |_, _| true, |u| Ok(sent(u).2));
    assert_eq!(r.job(&id).unwrap().state, JobState::Running, "{}", r.job(&id).unwrap().error);
    let g = r.job(&id).unwrap().guiding.as_ref().unwrap();
    assert_eq!((g.files.clone(), g.unit_round.clone()), (files, rounds));
}
