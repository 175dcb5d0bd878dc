//! `kill -9` the coordinator in the middle of a job and start it again on the same
//! data dir: the job resumes, the workers find the coordinator again by themselves, the
//! final image equals the undisturbed render bit for bit, and no unit committed before
//! the crash is rendered and committed again.

use kestrel_tests::*;
use std::collections::HashMap;
use std::time::{Duration, Instant};

/// (job, unit) of every "unit committed" line in a coordinator log.
fn commits(log: &std::path::Path) -> Vec<(String, u32)> {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    text.lines()
        .filter(|l| l.contains("unit committed"))
        .map(|l| {
            let field = |k: &str| l.split_whitespace().find_map(|w| w.strip_prefix(k)).unwrap_or_default().to_string();
            (field("job="), field("unit=").parse().unwrap())
        })
        .collect()
}

/// A coordinator (short leases, logging to `log1`) and two workers, with the paths a
/// restart needs.
struct Farm {
    dir: tempfile::TempDir,
    data: std::path::PathBuf,
    log1: std::path::PathBuf,
    log2: std::path::PathBuf,
    coord: Proc,
    url: String,
    listen: String,
    _workers: Vec<Proc>,
}

impl Farm {
    fn start() -> Farm {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("coord");
        let (log1, log2) = (dir.path().join("coord1.log"), dir.path().join("coord2.log"));
        let (coord, url) = start_coordinator_at(&data, "127.0.0.1:0", &["--lease-seconds", "2"], Some(&log1));
        let listen = url.trim_start_matches("http://").to_string();
        let _workers =
            (0..2).map(|i| start_worker(&url, &dir.path().join(format!("w{i}")), &format!("w{i}"))).collect();
        Farm { dir, data, log1, log2, coord, url, listen, _workers }
    }
}

#[test]
fn coordinator_killed_and_restarted_mid_job() {
    let Farm { dir, data, log1, log2, mut coord, url, listen, _workers } = Farm::start();
    let scene = workspace().join("data/scenes/cornell/cornell.xml");
    let args = ["-s", "64", "-D", "res=120"];
    let out = dir.path().join("farm.exr");
    // The default tile size: the restored plan must use the coordinator's completed spec,
    // not the client's (which leaves the tile size 0).
    let submit = spawn_submit(&scene, &out, &[&args[..], &["--spp-per-unit", "4"]].concat(), &url);
    // Let some units commit, then crash the coordinator.
    let t0 = Instant::now();
    while commits(&log1).len() < 20 {
        assert!(t0.elapsed() < Duration::from_secs(60), "no progress before the crash");
        std::thread::sleep(Duration::from_millis(20));
    }
    coord.0.kill().unwrap();
    coord.0.wait().unwrap();
    let before = commits(&log1);
    let restart = Instant::now();
    let (_coord2, _) = start_coordinator_at(&data, &listen, &["--lease-seconds", "2"], Some(&log2));
    while !std::fs::read_to_string(&log2).unwrap_or_default().contains("unit leased") {
        assert!(restart.elapsed() < Duration::from_secs(60), "no lease after the restart");
        std::thread::sleep(Duration::from_millis(10));
    }
    println!(
        "{} units committed before the crash; first lease {:.2} s after the restart",
        before.len(),
        restart.elapsed().as_secs_f64()
    );
    let (ok, err) = finish_submit(submit);
    assert!(ok, "submit failed across the restart: {err}");
    let reference = dir.path().join("single.exr");
    run_ok(bin("kestrel").arg(&scene).arg("-o").arg(&reference).args(args));
    same_pixels(&out, &reference).unwrap();
    // No unit is committed twice within a run, none committed before the crash is
    // committed again after it, and what the restart restored plus what it committed
    // covers every unit (4 tiles of 64 x 16 sample ranges). (A unit made durable just before
    // the kill may have no log line in the first run: it is restored, not re-rendered.)
    let after = commits(&log2);
    let mut seen: HashMap<(String, u32), u32> = HashMap::new();
    for c in before.iter().chain(&after) {
        *seen.entry(c.clone()).or_default() += 1;
    }
    let twice: Vec<_> = seen.iter().filter(|(_, &n)| n > 1).collect();
    assert!(twice.is_empty(), "committed more than once: {twice:?}");
    let restored_log = std::fs::read_to_string(&log2).unwrap();
    let restored: usize = restored_log
        .lines()
        .find(|l| l.contains("job restored"))
        .and_then(|l| l.split_whitespace().find_map(|w| w.strip_prefix("committed=")))
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no restore line: {restored_log}"));
    assert!(restored >= before.len(), "restored {restored} units, {} were committed", before.len());
    assert_eq!(restored + after.len(), 4 * 16);
}

/// The same for an adaptive job: its rounds are in SQLite before they can be leased, so
/// a coordinator killed mid-job resumes the very plan, and the image still equals
/// `kestrel --target-error`'s bit for bit.
#[test]
fn adaptive_job_survives_a_coordinator_restart() {
    let Farm { dir, data, log1, log2, mut coord, url, listen, _workers } = Farm::start();
    let scene = workspace().join("data/scenes/cornell/cornell.xml");
    let args = ["--target-error", "0.06", "-D", "res=96", "--seed", "11"];
    let out = dir.path().join("farm.exr");
    let submit = spawn_submit(&scene, &out, &[&args[..], &["--spp-per-unit", "4"]].concat(), &url);
    // Crash once the second round is being rendered.
    let t0 = Instant::now();
    loop {
        let log = std::fs::read_to_string(&log1).unwrap_or_default();
        if log.contains("round planned") && commits(&log1).len() > 20 {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "no second round before the crash");
        std::thread::sleep(Duration::from_millis(20));
    }
    coord.0.kill().unwrap();
    coord.0.wait().unwrap();
    let (_coord2, _) = start_coordinator_at(&data, &listen, &["--lease-seconds", "2"], Some(&log2));
    let (ok, err) = finish_submit(submit);
    assert!(ok, "submit failed across the restart: {err}");
    let reference = dir.path().join("single.exr");
    run_ok(bin("kestrel").arg(&scene).arg("-o").arg(&reference).args(args));
    same_pixels(&out, &reference).unwrap();
    let restored_log = std::fs::read_to_string(&log2).unwrap();
    assert!(restored_log.contains("job restored"), "{restored_log}");
}

/// A coordinator reset onto a fresh data dir. A worker that stayed
/// up must render the new job, not serve it from its cache of the old one: it keys
/// its files and loaded scene by content. The old worker kept both by job id and
/// returned the previous job's image, ten times too dark here.
#[test]
fn a_reset_coordinator_and_a_surviving_worker_render_the_new_job() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("s.xml");
    let write_scene = |radiance: f32| {
        let xml = format!(
            r#"<scene version="3.0.0"><sensor type="perspective"><float name="fov" value="40"/>
              <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
              <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="16"/></film></sensor>
              <shape type="sphere"/>
              <shape type="rectangle"><transform name="to_world"><translate z="3"/></transform>
                <bsdf type="diffuse"/><emitter type="area"><rgb name="radiance" value="{radiance}"/></emitter></shape>
            </scene>"#
        );
        std::fs::write(&scene, xml).unwrap();
    };
    let (coord1, url) = start_coordinator(&dir.path().join("first"), &[]);
    let listen = url.trim_start_matches("http://").to_string();
    let _worker = start_worker(&url, &dir.path().join("worker"), "w");
    write_scene(1.0);
    let first = dir.path().join("first.exr");
    let (ok, err) = finish_submit(spawn_submit(&scene, &first, &["-s", "4"], &url));
    assert!(ok, "{err}");
    drop(coord1);
    // The same address, a fresh data dir: ids start again from job-1.
    let (_coord2, _) = start_coordinator_at(&dir.path().join("second"), &listen, &[], None);
    write_scene(10.0);
    let (second, single) = (dir.path().join("second.exr"), dir.path().join("single.exr"));
    let (ok, err) = finish_submit(spawn_submit(&scene, &second, &["-s", "4"], &url));
    assert!(ok, "{err}");
    run_ok(bin("kestrel").arg(&scene).arg("-o").arg(&single).args(["-s", "4"]));
    same_pixels(&second, &single).unwrap_or_else(|e| panic!("the new job-1's image: {e}"));
    assert!(same_pixels(&first, &single).is_err(), "the two jobs differ");
}
