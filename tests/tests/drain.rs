//! Preemption without lost work: a worker sent SIGTERM in the middle of a unit stops at
//! the next sample pass, returns the exact sums of the samples it finished and exits;
//! the coordinator commits them and requeues the rest. The image equals `kestrel`'s bit
//! for bit, and no sample is rendered twice.

use kestrel_tests::*;
use std::time::{Duration, Instant};

/// The row of `kestrel-coord status` for the farm's only job, split into columns.
fn job_row(url: &str) -> Vec<String> {
    let out = run_ok(bin("kestrel-coord").args(["status", "--coordinator", url]));
    let line = out.lines().nth(1).unwrap_or_else(|| panic!("no job in {out}"));
    line.split_whitespace().map(str::to_string).collect()
}

#[test]
fn a_worker_sent_sigterm_mid_unit_returns_its_samples_and_exits() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("coord.log");
    let (_coord, url) = start_coordinator_at(&dir.path().join("coord"), "127.0.0.1:0", &[], Some(&log));
    let scene = workspace().join("data/scenes/cornell/cornell.xml");
    let args = ["-s", "256", "-D", "res=96"];
    let out = dir.path().join("farm.exr");
    // One unit: the whole image, every sample; seconds of work for one thread.
    let submit = spawn_submit(&scene, &out, &[&args[..], &["--tile", "96", "--spp-per-unit", "256"]].concat(), &url);
    let mut first = start_worker(&url, &dir.path().join("w1"), "first");
    let t0 = Instant::now();
    while !std::fs::read_to_string(&log).unwrap_or_default().contains("unit leased") {
        assert!(t0.elapsed() < Duration::from_secs(60), "the unit was never leased");
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(500));
    run_ok(std::process::Command::new("kill").args(["-TERM", &first.0.id().to_string()]));
    let signalled = Instant::now();
    let status = loop {
        if let Some(s) = first.0.try_wait().unwrap() {
            break s;
        }
        assert!(signalled.elapsed() < Duration::from_secs(1), "the worker did not exit within a second of SIGTERM");
        std::thread::sleep(Duration::from_millis(5));
    };
    println!("worker exited {:.3} s after SIGTERM ({status})", signalled.elapsed().as_secs_f64());
    assert!(status.success(), "a drained worker exits cleanly: {status}");
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.contains("unit cut short by a draining worker"), "the unit was not cut: {text}");
    // Another worker renders the rest.
    let _second = start_worker(&url, &dir.path().join("w2"), "second");
    let (ok, err) = finish_submit(submit);
    assert!(ok, "{err}");
    let reference = dir.path().join("single.exr");
    run_ok(bin("kestrel").arg(&scene).arg("-o").arg(&reference).args(args));
    same_pixels(&out, &reference).unwrap();
    // units 2/2 (the unit and its rest); samples done = samples received = the image's.
    let row = job_row(&url);
    assert_eq!(row[2], "2/2", "{row:?}");
    let image: u64 = 96 * 96 * 256;
    assert_eq!((row[3].parse::<u64>().unwrap(), row[4].parse::<u64>().unwrap()), (image, image), "{row:?}");
}

/// A worker started without `--threads` takes the CPUs it is allowed: one under
/// `taskset -c 0`, and Slurm's `SLURM_CPUS_PER_TASK` when that is set.
#[test]
fn worker_threads_follow_the_allocation() {
    let dir = tempfile::tempdir().unwrap();
    let (_coord, url) = start_coordinator(&dir.path().join("coord"), &[]);
    let start = |name: &str, taskset: bool, slurm: Option<&str>| {
        let mut cmd = if taskset {
            let mut c = std::process::Command::new("taskset");
            c.args(["-c", "0"]).arg(bin_dir().join("kestrel-worker"));
            c
        } else {
            std::process::Command::new(bin_dir().join("kestrel-worker"))
        };
        cmd.args(["--coordinator", &url, "--name", name, "--cache-dir"])
            .arg(dir.path().join(name))
            .env("KESTREL_TOKEN", TOKEN)
            .env("KESTREL_LOG", "warn")
            .env_remove("SLURM_CPUS_PER_TASK")
            .stdout(std::process::Stdio::null());
        if let Some(n) = slurm {
            cmd.env("SLURM_CPUS_PER_TASK", n);
        }
        Proc(cmd.spawn().expect("start kestrel-worker"))
    };
    let _a = start("pinned", true, None);
    let _b = start("slurm", false, Some("3"));
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    loop {
        let status = run_ok(bin("kestrel-coord").args(["status", "--coordinator", &url]));
        let threads = |name: &str| {
            status
                .lines()
                .find(|l| l.split_whitespace().any(|w| w == name))
                .map(|l| l.split_whitespace().map(str::to_string).collect::<Vec<_>>())
        };
        if let (Some(a), Some(b)) = (threads("pinned"), threads("slurm")) {
            let col = |row: &[String]| row[row.iter().position(|w| w == "pinned" || w == "slurm").unwrap() + 1].clone();
            assert_eq!(col(&a), "1", "{status}");
            assert_eq!(col(&b), "3", "{status}");
            return;
        }
        assert!(std::time::Instant::now() < deadline, "workers did not register:\n{status}");
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
}

/// `--health ADDR` on the coordinator and the worker: /healthz answers 200, /readyz 200
/// once ready (the worker: registered), other paths 404; no token is needed and no farm
/// state is shown.
#[test]
fn coordinator_and_worker_serve_health_probes() {
    let port = || std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    // The status code, or None while nothing listens.
    let get = |port: u16, path: &str| try_http_get(&format!("http://127.0.0.1:{port}"), path, &[]).map(|r| r.0);
    let wait_for = |port: u16, path: &str, want: u16| {
        let t0 = Instant::now();
        loop {
            if get(port, path) == Some(want) {
                return;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "{path} on {port} never answered {want}: {:?}",
                get(port, path)
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    };
    let dir = tempfile::tempdir().unwrap();
    let cp = port();
    let health = format!("127.0.0.1:{cp}");
    let (_coord, url) = start_coordinator(&dir.path().join("coord"), &["--health", &health]);
    wait_for(cp, "/healthz", 200);
    wait_for(cp, "/readyz", 200);
    assert_eq!(get(cp, "/status"), Some(404));
    let wp = port();
    let _w = Proc(
        bin("kestrel-worker")
            .args(["--coordinator", &url, "--threads", "1", "--name", "probed", "--health", &format!("127.0.0.1:{wp}")])
            .arg("--cache-dir")
            .arg(dir.path().join("w"))
            .env("KESTREL_LOG", "warn")
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap(),
    );
    wait_for(wp, "/healthz", 200);
    wait_for(wp, "/readyz", 200);
    let status = run_ok(bin("kestrel-coord").args(["status", "--coordinator", &url]));
    assert!(status.contains("probed"), "{status}");
}
