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

/// Sums too large for memory are kept in a file and handled a band of rows at a time;
/// the rounds planned from them and the image are the in-memory render's bits (several
/// 64-row bands, filters whose reach crosses a band's edge, an alpha plane). Mutations
/// that fail it: a band read without the filter's reach below it, planning that sums
/// the mean luminance band by band instead of in one running sum.
#[test]
fn adaptive_sums_kept_in_a_file_make_the_same_bits_as_in_memory() {
    use kestrel_core::adaptive::{render_adaptive_into, AdaptiveSums};
    let dir = tempfile::tempdir().unwrap();
    let alpha = loader::load_file(&workspace().join("data/scenes/geometry/alpha.xml"), &opts(&[], None, 1, 8)).unwrap();
    for (scene, target) in [(cornell(136, 1, 7), 0.07), (alpha, 0.04)] {
        let integ = integrator::create(&scene);
        let c = Controls { target_error: Some(target), time_budget: None, max_spp: 512 };
        let (memory, _, expected) = render_adaptive(&scene, integ.as_ref(), scene.seed, &c, &|_| {});
        let path = dir.path().join("sums");
        let mut sums = AdaptiveSums::in_file(&scene, &path, 1).unwrap();
        assert_eq!(sums.band_rows(), 64);
        let (_, report) = render_adaptive_into(&scene, integ.as_ref(), scene.seed, &c, &mut sums, &|_| {}).unwrap();
        eprintln!("{expected:?}");
        assert!(expected.rounds >= 3, "{expected:?}");
        assert_eq!(report, expected);
        let h = scene.film.crop.h;
        let from_file = sums.rows(0, h).unwrap();
        assert_eq!(from_file.alpha.is_some(), scene.film.alpha);
        assert!(from_file == memory, "the file's sums differ from memory's");
        drop(sums);
        assert!(!path.exists(), "the sums file is removed");
    }
    // A time budget's first round always completes, in a file too.
    let scene = cornell(100, 1, 3);
    let integ = integrator::create(&scene);
    let tiny = Controls { target_error: None, time_budget: Some(1e-6), max_spp: 1 << 16 };
    let mut sums = AdaptiveSums::in_file(&scene, &dir.path().join("budget"), 1).unwrap();
    let (_, report) = render_adaptive_into(&scene, integ.as_ref(), scene.seed, &tiny, &mut sums, &|_| {}).unwrap();
    assert_eq!(report.stopped, StopReason::TimeBudget);
    assert!(sums.rows(0, 100).unwrap().data.iter().all(|p| p[N] >= 1), "a pixel without samples");
}
