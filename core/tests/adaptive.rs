//! Rendering to a target error or a time budget, and the error estimate behind it.

mod common;

use common::{opts, workspace};
use kestrel_core::adaptive::{render_adaptive, Controls, StopReason};
use kestrel_core::converge::{measure, Reference};
use kestrel_core::film::N;
use kestrel_core::{integrator, loader, render};

fn cornell(res: u32, spp: u32, seed: u64) -> kestrel_core::Scene {
    let file = workspace().join("data/scenes/cornell/cornell.xml");
    let res = res.to_string();
    loader::load_file(&file, &opts(&[("res", &res)], None, spp, seed)).unwrap()
}

/// A target-error render reaches the error it was asked for, measured against an
/// independent reference. Bounds: the measured relMSE is at most 1.5 E^2 (the stop rule
/// holds the estimate at or below E^2; the estimate was within 10% of the measured error
/// on this scene, and the measured value of a 64x64 image has a few percent noise) and at
/// least 0.25 E^2 (the planner predicts the samples needed rather than overshooting by
/// whole factors). The reference's own noise is subtracted using its moments.
#[test]
fn target_error_is_met_and_not_overshot() {
    let reference_scene = cornell(64, 4096, 99);
    let integ = integrator::create(&reference_scene);
    let (ref_block, _) = render::render_image(&reference_scene, integ.as_ref(), &|_| {});
    let factor = reference_scene.film.filter.variance_factor();
    let reference = Reference::from_block(&ref_block, factor).unwrap();
    for target in [0.1, 0.05] {
        let scene = cornell(64, 1, 1);
        let integ = integrator::create(&scene);
        let c = Controls { target_error: Some(target), time_budget: None, max_spp: 1 << 16 };
        let (block, _, report) = render_adaptive(&scene, integ.as_ref(), scene.seed, &c, &|_| {});
        assert_eq!(report.stopped, StopReason::TargetReached);
        let m = measure(&block, factor, &reference, &[]);
        let t2 = target * target;
        eprintln!("target {target}: measured relMSE {:.3e} (estimated {:.3e}), {report:?}", m.rel_mse, m.estimated);
        assert!(m.rel_mse <= 1.5 * t2 && m.rel_mse >= 0.25 * t2, "target {target}: relMSE {}", m.rel_mse);
        // Noisier tiles got more samples: the counts are not uniform.
        assert!(report.max_spp > report.min_spp, "{report:?}");
    }
}

/// The plan depends only on exact sums, so thread count and timing cannot change a
/// target-error render: two runs on pools of different sizes give the same bits.
#[test]
fn target_error_render_is_reproducible_across_thread_counts() {
    let scene = cornell(48, 1, 5);
    let integ = integrator::create(&scene);
    let c = Controls { target_error: Some(0.08), time_budget: None, max_spp: 1024 };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| render_adaptive(&scene, integ.as_ref(), scene.seed, &c, &|_| {}).0)
    };
    assert_eq!(run(1), run(2));
}

/// A time budget too small for anything stops after the first round, which always
/// completes: every pixel has a sample. A budget of one second makes progress past the
/// first round and stops starting work at the deadline (the bound of 3 s beyond it is
/// only a sanity check that the deadline is honoured at all, not a speed target).
#[test]
fn time_budget_stops_with_a_whole_image() {
    let scene = cornell(48, 1, 3);
    let integ = integrator::create(&scene);
    let tiny = Controls { target_error: None, time_budget: Some(1e-6), max_spp: 1 << 16 };
    let (block, _, report) = render_adaptive(&scene, integ.as_ref(), scene.seed, &tiny, &|_| {});
    assert_eq!(report.stopped, StopReason::TimeBudget);
    assert!(block.data.iter().all(|p| p[N] >= 1), "a pixel without samples");
    let second = Controls { time_budget: Some(1.0), ..tiny };
    let t = std::time::Instant::now();
    let (_, _, report) = render_adaptive(&scene, integ.as_ref(), scene.seed, &second, &|_| {});
    let secs = t.elapsed().as_secs_f64();
    assert_eq!(report.stopped, StopReason::TimeBudget);
    assert!(report.min_spp >= 2 && secs < 4.0, "{report:?} in {secs} s");
}

/// `kestrel converge` end to end on a small Cornell box: a CSV row per integrator and
/// spp, the path tracer's error falling about as 1/spp (from 4 to 64 spp, 16x the
/// samples: at least 8x less error), direct lighting's error bounded below by the
/// indirect light it leaves out, a markdown table, a PNG plot, and a self-rendered
/// reference it says it made.
#[test]
fn converge_writes_csv_markdown_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let prefix = dir.path().join("out/cornell");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(["converge"])
        .arg(workspace().join("data/scenes/cornell/cornell.xml"))
        .args(["-o", prefix.to_str().unwrap(), "--integrators", "path,direct", "--spp", "4,16,64"])
        .args(["-D", "res=32", "--region", "floor", "--region", "corner=0,0,8,8"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("no --reference: rendering one with path"), "{stderr}");
    let csv = std::fs::read_to_string(dir.path().join("out/cornell.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 6, "{csv}");
    assert!(csv.lines().next().unwrap().ends_with("rel_mse_floor,rel_mse_corner"));
    let err = |integ: &str, spp: &str| -> f64 {
        rows.iter().find(|r| r[0] == integ && r[2] == spp).unwrap()[4].parse().unwrap()
    };
    assert!(err("path", "4") > 8.0 * err("path", "64"), "{csv}");
    assert!(err("direct", "64") > 10.0 * err("path", "64"), "{csv}");
    let md = std::fs::read_to_string(dir.path().join("out/cornell.md")).unwrap();
    assert!(md.contains("time to relMSE 1e-2") && md.contains("| path | independent |"), "{md}");
    let png = image::open(dir.path().join("out/cornell.png")).unwrap();
    assert_eq!((png.width(), png.height()), (900, 600));
    assert!(dir.path().join("out/cornell_reference.exr").exists());
    // Bad arguments are refused with a reason.
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .args(["converge"])
        .arg(workspace().join("data/scenes/cornell/cornell.xml"))
        .args(["-o", prefix.to_str().unwrap(), "--spp", "16,4"])
        .output()
        .unwrap();
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("increasing"));
    let refused = |res: &str, extra: &[&str], why: &str| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_kestrel"))
            .args(["converge"])
            .arg(workspace().join("data/scenes/cornell/cornell.xml"))
            .args(["-o", prefix.to_str().unwrap(), "-D", &format!("res={res}"), "--spp", "1,2"])
            .args(extra)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(why), "{extra:?}: {err}");
    };
    // The reference from the run above is 32 x 32: a 16 x 16 render cannot use it.
    let reference = dir.path().join("out/cornell_reference.exr");
    refused("16", &["--reference", reference.to_str().unwrap()], "the reference is 32x32, the render 16x16");
    refused("32", &["--region", "no_such_shape"], "no shape with that id");
    refused("32", &["--region", "box=30,30,8,8"], "not inside the 32x32 image");
    refused("32", &["--targets", "nan"], "not a positive error");
}
