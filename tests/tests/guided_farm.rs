//! Guided jobs on the farm: the coordinator runs the learning rounds, merges the
//! guide statistics each unit returns, builds each round's guide and ships it (as the
//! statistics workers rebuild it from), so two worker processes make `kestrel -i
//! guided`'s image bit for bit, also when the coordinator is killed (`kill -9`)
//! between rounds and started again on the same data dir.

use kestrel_tests::*;
use std::time::{Duration, Instant};

const ARGS: [&str; 8] = ["-i", "guided", "-s", "24", "-D", "res=40", "--seed", "3"];

fn scene() -> std::path::PathBuf {
    workspace().join("data/scenes/guiding/gap.xml")
}

fn single_process(dir: &std::path::Path) -> std::path::PathBuf {
    let reference = dir.join("single.exr");
    run_ok(bin("kestrel").arg(scene()).arg("-o").arg(&reference).args(ARGS));
    reference
}

/// A coordinator logging to `log` and two workers, in a temporary folder.
struct Farm {
    dir: tempfile::TempDir,
    log: std::path::PathBuf,
    url: String,
    _procs: Vec<Proc>,
}

impl Farm {
    fn start() -> Farm {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("coord.log");
        let (coord, url) = start_coordinator_at(&dir.path().join("coord"), "127.0.0.1:0", &[], Some(&log));
        let mut procs = vec![coord];
        procs.extend((0..2).map(|i| start_worker(&url, &dir.path().join(format!("w{i}")), &format!("w{i}"))));
        Farm { dir, log, url, _procs: procs }
    }
}

/// How many rounds' guides a coordinator log says it built.
fn guides_learned(log: &std::path::Path) -> usize {
    std::fs::read_to_string(log).unwrap_or_default().lines().filter(|l| l.contains("guide learned")).count()
}

#[test]
fn a_guided_job_on_two_workers_is_kestrels_image_bit_for_bit() {
    let farm = Farm::start();
    let (dir, log, url) = (&farm.dir, farm.log.as_path(), farm.url.as_str());
    let out = dir.path().join("farm.exr");
    // Small tiles and units, so every round is split between the two workers.
    let submit = spawn_submit(&scene(), &out, &[&ARGS[..], &["--tile", "16", "--spp-per-unit", "3"]].concat(), url);
    let (ok, err) = finish_submit(submit);
    assert!(ok, "submit failed: {err}");
    // 24 spp learns in rounds of 1, 2, 4, 8 and 9 samples: four guides after the first.
    assert_eq!(guides_learned(log), 4);
    same_pixels(&out, &single_process(dir.path())).unwrap();
    // A different split, same bits: whole tiles, one unit per round each.
    let out2 = dir.path().join("farm2.exr");
    let submit = spawn_submit(&scene(), &out2, &[&ARGS[..], &["--tile", "64", "--spp-per-unit", "64"]].concat(), url);
    let (ok, err) = finish_submit(submit);
    assert!(ok, "submit failed: {err}");
    same_pixels(&out2, &out).unwrap();
}

/// With `--target-error` the adaptive planner makes the rounds (more samples for the
/// noisier tiles) and each also trains the guide, on the farm as in one process.
#[test]
fn an_adaptive_guided_job_on_two_workers_is_kestrels_image_bit_for_bit() {
    let farm = Farm::start();
    let (dir, log, url) = (&farm.dir, farm.log.as_path(), farm.url.as_str());
    let args = ["-i", "guided", "--target-error", "0.3", "--max-spp", "512", "-D", "res=48", "--seed", "3"];
    let out = dir.path().join("farm.exr");
    let submit = spawn_submit(&scene(), &out, &[&args[..], &["--spp-per-unit", "8"]].concat(), url);
    let (ok, err) = finish_submit(submit);
    assert!(ok, "submit failed: {err}");
    // 8 rounds in one process (its figure line says so): a guide for each after the first.
    assert!(guides_learned(log) >= 5, "{} guides", guides_learned(log));
    let reference = dir.path().join("single.exr");
    run_ok(bin("kestrel").arg(scene()).arg("-o").arg(&reference).args(args));
    same_pixels(&out, &reference).unwrap();
}

#[test]
fn a_guided_job_survives_a_coordinator_kill_between_rounds() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("coord");
    let (log1, log2) = (dir.path().join("coord1.log"), dir.path().join("coord2.log"));
    let lease = ["--lease-seconds", "2"];
    let (mut coord, url) = start_coordinator_at(&data, "127.0.0.1:0", &lease, Some(&log1));
    let listen = url.trim_start_matches("http://").to_string();
    let _workers: Vec<Proc> =
        (0..2).map(|i| start_worker(&url, &dir.path().join(format!("w{i}")), &format!("w{i}"))).collect();
    let out = dir.path().join("farm.exr");
    let submit = spawn_submit(&scene(), &out, &[&ARGS[..], &["--tile", "16", "--spp-per-unit", "2"]].concat(), &url);
    // Crash once the second guide is built: rounds 0 and 1 are in, round 2 planned or
    // about to be.
    let t0 = Instant::now();
    while guides_learned(&log1) < 2 {
        assert!(t0.elapsed() < Duration::from_secs(120), "no second guide before the crash");
        std::thread::sleep(Duration::from_millis(5));
    }
    coord.0.kill().unwrap();
    coord.0.wait().unwrap();
    let (_coord2, _) = start_coordinator_at(&data, &listen, &lease, Some(&log2));
    let (ok, err) = finish_submit(submit);
    assert!(ok, "submit failed across the restart: {err}");
    let restored = std::fs::read_to_string(&log2).unwrap();
    assert!(restored.contains("job restored"), "{restored}");
    // The guides of the rounds before the crash are rebuilt, not learned again: the
    // restart learns the two after them (and the third, if the crash came before its
    // round was recorded).
    let after = guides_learned(&log2);
    assert!((2..=3).contains(&after), "{after} guides learned after the restart:\n{restored}");
    same_pixels(&out, &single_process(dir.path())).unwrap();
}

/// `guided` with caustic sampling through a glass sphere (`caustics`) on the farm: its
/// extra numbers per vertex come from the same sample streams, so two workers make
/// `kestrel`'s image bit for bit.
#[test]
fn a_guided_job_with_caustics_on_two_workers_is_kestrels_image_bit_for_bit() {
    let farm = Farm::start();
    let (dir, url) = (farm.dir.path(), farm.url.as_str());
    let room = std::fs::read_to_string(workspace().join("data/scenes/lights/several_kinds.xml")).unwrap();
    let with = room.replace(
        r#"<integer name="max_depth" value="$max_depth"/>"#,
        r#"<integer name="max_depth" value="$max_depth"/><boolean name="caustics" value="true"/>"#,
    );
    assert_ne!(with, room);
    let scene = dir.join("caustics.xml");
    std::fs::write(&scene, with).unwrap();
    let args = ["-i", "guided", "-s", "12", "-D", "res=32", "--seed", "5"];
    let single = dir.join("single.exr");
    run_ok(bin("kestrel").arg(&scene).arg("-o").arg(&single).args(args));
    let out = dir.join("farm.exr");
    let submit = spawn_submit(&scene, &out, &[&args[..], &["--tile", "16", "--spp-per-unit", "2"]].concat(), url);
    let (ok, err) = finish_submit(submit);
    assert!(ok, "submit failed: {err}");
    same_pixels(&out, &single).unwrap();
    // And the option is not ignored: without it the image differs.
    let without = dir.join("without.exr");
    run_ok(
        bin("kestrel").arg(workspace().join("data/scenes/lights/several_kinds.xml")).arg("-o").arg(&without).args(args),
    );
    assert!(same_pixels(&without, &single).is_err(), "caustics on and off gave the same image");
}
