//! Helpers shared by the render tests.
#![allow(dead_code)]

use kestrel_core::compare::{compare, mean_and_variance, Comparison};
use kestrel_core::imageio::{read_exr, RgbImage};
use kestrel_core::math::Spectrum;
use kestrel_core::{integrator, loader, render, LoadOptions};
use std::path::{Path, PathBuf};

pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// ../shared beside the workspace, or None (and a note) when it is absent.
pub fn shared_dir() -> Option<PathBuf> {
    let d = workspace().join("../shared");
    if d.join("scenes").is_dir() {
        Some(d)
    } else {
        eprintln!("skipping: {} is absent", d.display());
        None
    }
}

pub fn opts(params: &[(&str, &str)], integrator: Option<&str>, spp: u32, seed: u64) -> LoadOptions {
    LoadOptions {
        params: params.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect(),
        integrator: integrator.map(str::to_string),
        spp: Some(spp),
        seed: Some(seed),
        sampler: None,
    }
}

pub fn render_scene(scene: &kestrel_core::Scene) -> RgbImage {
    let integ = integrator::create(scene);
    let (block, stats) = render::render_image(scene, integ.as_ref(), &|_| {});
    assert_eq!(stats.nonfinite, 0, "non-finite samples");
    block.develop()
}

/// Independent renders of one configuration: their mean, the variance of that mean,
/// and the seeds they used (so that two of them can be checked to share none).
pub struct Runs {
    pub mean: RgbImage,
    pub var: RgbImage,
    pub seeds: Vec<u64>,
}

/// The seeds of `runs` renders from stream `stream`: streams never share a seed.
pub fn seeds(stream: u64, runs: u64) -> Vec<u64> {
    assert!(runs < 1000);
    (0..runs).map(|i| 1 + stream * 1000 + i).map(|s| s * 104_729).collect()
}

/// One render per seed of the scene `load` gives for it: their mean and variance.
fn runs_of(seeds: Vec<u64>, load: impl Fn(u64) -> kestrel_core::Scene) -> Runs {
    let imgs: Vec<RgbImage> = seeds.iter().map(|&seed| render_scene(&load(seed))).collect();
    let (mean, var) = mean_and_variance(&imgs);
    Runs { mean, var, seeds }
}

/// Renders of scene text from seed stream `stream`.
pub fn runs_str(xml: &str, integrator: Option<&str>, spp: u32, runs: u64, stream: u64) -> Runs {
    runs_of(seeds(stream, runs), |seed| {
        loader::load_str(xml, Path::new("test.xml"), &opts(&[], integrator, spp, seed)).expect("scene loads")
    })
}

/// Renders of a scene file from seed stream `stream`.
pub fn runs_file(
    file: &Path,
    params: &[(&str, &str)],
    integrator: Option<&str>,
    spp: u32,
    runs: u64,
    stream: u64,
) -> Runs {
    runs_of(seeds(stream, runs), |seed| {
        loader::load_file(file, &opts(params, integrator, spp, seed)).expect("scene loads")
    })
}

/// The noise-aware comparison of two sets of kestrel renders. It assumes their noise is
/// independent, so renders that share a seed are refused: the same samples in both
/// would make the test far more lenient than its false-alarm rate says.
pub fn compare_runs(a: &Runs, b: &Runs, alpha: f64, footprint: f64) -> Comparison {
    let shared: Vec<&u64> = a.seeds.iter().filter(|s| b.seeds.contains(s)).collect();
    assert!(shared.is_empty(), "the renders compared share seeds {shared:?}: use another stream");
    compare((&a.mean, &a.var, a.seeds.len()), (&b.mean, &b.var, b.seeds.len()), alpha, footprint)
}

/// The image times `f` (radiance, or with `f^2` a variance), in f64.
pub fn scaled(img: &RgbImage, f: f64) -> RgbImage {
    RgbImage { data: img.data.iter().map(|p| (p.as_dvec3() * f).as_vec3()).collect(), ..img.clone() }
}

/// Calibration of the comparison itself, for one configuration the suite uses: two
/// renders from independent seeds must pass it, and the same with one of them made 3%
/// too bright must fail it. Otherwise a test at this size and spp could not see a bias
/// of that order.
pub fn calibrate(xml: &str, integrator: Option<&str>, spp: u32, footprint: f64) {
    let a = runs_str(xml, integrator, spp, 8, 100);
    let b = runs_str(xml, integrator, spp, 8, 101);
    let cmp = compare_runs(&a, &b, 0.01, footprint);
    println!("independent seeds: {cmp}");
    assert!(cmp.passed(), "two unbiased renders must pass: {cmp}");
    let biased = Runs { mean: scaled(&a.mean, 1.03), var: scaled(&a.var, 1.03 * 1.03), seeds: a.seeds.clone() };
    let cmp = compare_runs(&biased, &b, 0.01, footprint);
    println!("3% too bright: {cmp}");
    assert!(!cmp.passed(), "a 3% bias must fail at {spp} spp: {cmp}");
}

/// `runs` independent renders (seeds 1..=runs): mean and variance of the mean.
pub fn render_runs(
    file: &Path,
    params: &[(&str, &str)],
    integrator: Option<&str>,
    spp: u32,
    runs: u64,
) -> (RgbImage, RgbImage) {
    let r = runs_of((1..=runs).map(|seed| seed * 7919).collect(), |seed| {
        loader::load_file(file, &opts(params, integrator, spp, seed)).expect("scene loads")
    });
    (r.mean, r.var)
}

pub fn render_runs_str(xml: &str, integrator: Option<&str>, spp: u32, runs: u64) -> (RgbImage, RgbImage) {
    let r = runs_str(xml, integrator, spp, runs, 0);
    (r.mean, r.var)
}

/// Eight renders of `scene` at `spp` must match the committed Mitsuba reference
/// `data/references/NAME` (the comparison is printed), and the same renders made 3%
/// brighter must not: the calibration that shows the test could see such a bias at
/// this size and spp. Returns the renders' mean and variance, for further checks.
pub fn assert_matches_reference(scene: &Path, params: &[(&str, &str)], spp: u32, name: &str) -> (RgbImage, RgbImage) {
    assert_matches_reference_with(scene, params, None, spp, name)
}

/// [`assert_matches_reference`] rendered with `integrator` (`-i`) instead of the file's.
pub fn assert_matches_reference_with(
    scene: &Path,
    params: &[(&str, &str)],
    integrator: Option<&str>,
    spp: u32,
    name: &str,
) -> (RgbImage, RgbImage) {
    let (mean, var) = render_runs(scene, params, integrator, spp, 8);
    let reference = workspace().join("data/references").join(name);
    let cmp = against_reference(&mean, &var, 8, &reference);
    println!("{cmp}");
    assert!(cmp.passed(), "{cmp}");
    let biased = against_reference(&scaled(&mean, 1.03), &scaled(&var, 1.03 * 1.03), 8, &reference);
    assert!(!biased.passed(), "a 3% bias must be seen at {spp} spp: {biased}");
    (mean, var)
}

/// [`assert_matches_reference_with`] on blocks of `k` x `k` pixels: for scenes whose
/// pixels are ruled by rare bright paths (caustics through glass), where 8 runs at a
/// test's spp often see none at a pixel, so its variance is underestimated there. A
/// block's variance is taken as (the mean of its pixels' standard errors)^2, the most
/// it can be whatever the filter's correlation of neighbours, so the test's false
/// alarm rate stays below its alpha; a 3% bias must still be seen.
pub fn assert_matches_reference_in_blocks(
    scene: &Path,
    params: &[(&str, &str)],
    integrator: Option<&str>,
    spp: u32,
    name: &str,
    k: usize,
) {
    let (mean, var) = render_runs(scene, params, integrator, spp, 8);
    let (rm, rv) = read_reference(&workspace().join("data/references").join(name));
    let (bm, bv) = blocks(&rm, &rv, k);
    // Pixels tested in blocks; the image-wide mean test (which sees a small bias spread
    // over all pixels) on the pixels, as everywhere.
    let check = |mean: &RgbImage, var: &RgbImage| {
        let (am, av) = blocks(mean, var, k);
        let mut cmp = compare((&am, &av, 8), (&bm, &bv, 8), 0.01, 9.0);
        let whole = compare((mean, var, 8), (&rm, &rv, 8), 0.01, 9.0);
        (cmp.global_z, cmp.mean_ratio) = (whole.global_z, whole.mean_ratio);
        cmp
    };
    let cmp = check(&mean, &var);
    println!("{k}x{k} blocks: {cmp}");
    assert!(cmp.passed(), "{k}x{k} blocks: {cmp}");
    let biased = check(&scaled(&mean, 1.03), &scaled(&var, 1.03 * 1.03));
    assert!(!biased.passed(), "a 3% bias must be seen at {spp} spp: {biased}");
}

/// Means and variances of the mean over `k` x `k` blocks (see
/// [`assert_matches_reference_in_blocks`]).
fn blocks(mean: &RgbImage, var: &RgbImage, k: usize) -> (RgbImage, RgbImage) {
    let (w, h) = (mean.width / k, mean.height / k);
    let mut m = Vec::with_capacity(w * h);
    let mut v = Vec::with_capacity(w * h);
    for by in 0..h {
        for bx in 0..w {
            let (mut sm, mut ss) = (Spectrum::ZERO, Spectrum::ZERO);
            for y in by * k..by * k + k {
                for x in bx * k..bx * k + k {
                    let i = y * mean.width + x;
                    sm += mean.data[i];
                    ss += var.data[i].max(Spectrum::ZERO).powf(0.5);
                }
            }
            let n = (k * k) as f32;
            m.push(sm / n);
            v.push((ss / n) * (ss / n));
        }
    }
    let image = |data| RgbImage { width: w, height: h, data, alpha: None };
    (image(m), image(v))
}

/// Compare with a committed Mitsuba reference (REF.exr and REF_var.exr, 8 runs).
pub fn against_reference(mean: &RgbImage, var: &RgbImage, runs: usize, reference: &Path) -> Comparison {
    let (rm, rv) = read_reference(reference);
    compare((mean, var, runs), (&rm, &rv, 8), 0.01, 9.0)
}

/// A committed reference REF.exr and its variance REF_var.exr.
fn read_reference(reference: &Path) -> (RgbImage, RgbImage) {
    let var_path =
        reference.with_file_name(reference.file_name().unwrap().to_str().unwrap().replace(".exr", "_var.exr"));
    (read_exr(reference).expect("reference"), read_exr(&var_path).expect("reference variance"))
}

/// The chi-square p-value, or an error when the binning leaves fewer than two bins to
/// compare (the test would have no power, so it must not pass by default).
pub fn chi2_pvalue(observed: &[f64], expected: &[f64]) -> Result<f64, String> {
    // Pool bins with small expectations, as usual for the chi-square approximation.
    let mut order: Vec<usize> = (0..expected.len()).collect();
    order.sort_by(|&a, &b| expected[a].partial_cmp(&expected[b]).unwrap());
    let (mut chi2, mut dof) = (0.0, 0usize);
    let (mut po, mut pe) = (0.0, 0.0);
    for &i in &order {
        if expected[i] < 5.0 {
            po += observed[i];
            pe += expected[i];
            continue;
        }
        chi2 += (observed[i] - expected[i]).powi(2) / expected[i];
        dof += 1;
    }
    if pe > 0.0 {
        chi2 += (po - pe).powi(2) / pe.max(1e-9);
        dof += 1;
    }
    if dof < 2 {
        let (o, e) = (observed.iter().sum::<f64>(), expected.iter().sum::<f64>());
        return Err(format!("only {dof} bin(s) to compare ({o} samples, {e:.1} expected): refine the binning"));
    }
    use statrs::distribution::ContinuousCDF;
    Ok(statrs::distribution::ChiSquared::new((dof - 1) as f64).unwrap().sf(chi2))
}
