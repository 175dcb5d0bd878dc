//! Workers die (SIGKILL) at random moments while two jobs run; replacements join.
//! Every job must still finish with the undisturbed image, bit for bit: a killed
//! worker's units go back to the queue when its lease expires, and nothing it did is
//! counted twice. The seed is printed; set KESTREL_CHAOS_SEED to replay a run.

use kestrel_tests::*;
use std::time::{Duration, Instant};

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        self.0 >> 33
    }
}

#[test]
fn jobs_survive_workers_killed_at_random() {
    let seed: u64 = std::env::var("KESTREL_CHAOS_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or_else(|| {
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64 % 1_000_000
    });
    println!("chaos seed {seed} (replay: KESTREL_CHAOS_SEED={seed})");
    let mut rng = Lcg(seed);
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("coord.log");
    let (_coord, url) = start_coordinator_at(
        &dir.path().join("coord"),
        "127.0.0.1:0",
        &["--lease-seconds", "1", "--max-attempts", "50"],
        Some(&log),
    );
    let mut next_worker = 0;
    let spawn = |n: &mut usize| {
        *n += 1;
        start_worker(&url, &dir.path().join(format!("w{n}")), &format!("w{n}"))
    };
    let mut workers: Vec<Proc> = (0..3).map(|_| spawn(&mut next_worker)).collect();
    let ws = workspace();
    let scene = ws.join("data/scenes/cornell/cornell.xml");
    let jobs: Vec<Vec<&str>> =
        vec![vec!["-s", "48", "-D", "res=120", "--seed", "3"], vec!["-s", "32", "-D", "res=100", "--seed", "4"]];
    let mut submits = Vec::new();
    for (i, args) in jobs.iter().enumerate() {
        let out = dir.path().join(format!("chaos{i}.exr"));
        let args: Vec<&str> = args.iter().copied().chain(["--tile", "24", "--spp-per-unit", "4"]).collect();
        submits.push((spawn_submit(&scene, &out, &args, &url), out));
    }
    let t0 = Instant::now();
    let mut kills = 0;
    while submits.iter_mut().any(|(p, _)| p.0.try_wait().unwrap().is_none()) {
        assert!(t0.elapsed() < Duration::from_secs(120), "jobs did not finish");
        std::thread::sleep(Duration::from_millis(80 + rng.next() % 220));
        if kills < 6 && !workers.is_empty() {
            let victim = (rng.next() as usize) % workers.len();
            let _ = workers[victim].0.kill();
            workers.remove(victim);
            kills += 1;
            workers.push(spawn(&mut next_worker));
        }
    }
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    let (leased, expired) = (text.matches("unit leased").count(), text.matches("lease expired").count());
    // Units per job: (120/24)^2 tiles x 12 ranges + (100/24 -> 5)^2 tiles x 8 ranges.
    let units = 25 * 12 + 25 * 8;
    println!(
        "{kills} workers killed in {:.1} s: {leased} leases for {units} units, {expired} expired ({:.2} units re-leased per kill)",
        t0.elapsed().as_secs_f64(),
        (leased - units) as f64 / kills.max(1) as f64
    );
    assert!(kills >= 2, "the jobs ended before the chaos began: make them longer");
    for (i, (p, out)) in submits.into_iter().enumerate() {
        let (ok, err) = finish_submit(p);
        assert!(ok, "job {i} failed (seed {seed}): {err}");
        let reference = dir.path().join(format!("single{i}.exr"));
        run_ok(bin("kestrel").arg(&scene).arg("-o").arg(&reference).args(&jobs[i]));
        same_pixels(&out, &reference).unwrap_or_else(|e| panic!("job {i} (seed {seed}): {e}"));
    }
}

/// A worker killed in the middle of a unit loses its lease as soon as its connection
/// breaks, long before the lease's 60 s deadline.
#[test]
fn a_killed_workers_unit_is_re_leased_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("coord.log");
    let (_coord, url) =
        start_coordinator_at(&dir.path().join("coord"), "127.0.0.1:0", &["--lease-seconds", "60"], Some(&log));
    let mut victim = start_worker(&url, &dir.path().join("w1"), "victim");
    let scene = workspace().join("data/scenes/cornell/cornell.xml");
    let out = dir.path().join("out.exr");
    let args = ["-s", "128", "-D", "res=96"];
    let submit = spawn_submit(&scene, &out, &[&args[..], &["--tile", "96", "--spp-per-unit", "64"]].concat(), &url);
    let t0 = Instant::now();
    while !std::fs::read_to_string(&log).unwrap_or_default().contains("unit leased") {
        assert!(t0.elapsed() < Duration::from_secs(30));
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(150));
    victim.0.kill().unwrap();
    let killed = Instant::now();
    let _rescuer = start_worker(&url, &dir.path().join("w2"), "rescuer");
    let (ok, err) = finish_submit(submit);
    assert!(ok, "{err}");
    let took = killed.elapsed().as_secs_f64();
    println!("job finished {took:.2} s after the kill (lease deadline 60 s)");
    assert!(took < 20.0, "the unit waited for its lease deadline");
    assert!(std::fs::read_to_string(&log).unwrap().contains("worker connection lost"));
    let reference = dir.path().join("single.exr");
    run_ok(bin("kestrel").arg(&scene).arg("-o").arg(&reference).args(args));
    same_pixels(&out, &reference).unwrap();
}
