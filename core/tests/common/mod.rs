//! Helpers shared by the render tests.
#![allow(dead_code)]

use kestrel_core::compare::{compare, mean_and_variance, Comparison};
use kestrel_core::imageio::{read_exr, RgbImage};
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

/// `runs` independent renders (seeds 1..=runs): mean and variance of the mean.
pub fn render_runs(
    file: &Path,
    params: &[(&str, &str)],
    integrator: Option<&str>,
    spp: u32,
    runs: u64,
) -> (RgbImage, RgbImage) {
    let imgs: Vec<RgbImage> = (1..=runs)
        .map(|seed| {
            let scene = loader::load_file(file, &opts(params, integrator, spp, seed * 7919)).expect("scene loads");
            render_scene(&scene)
        })
        .collect();
    mean_and_variance(&imgs)
}

pub fn render_runs_str(xml: &str, integrator: Option<&str>, spp: u32, runs: u64) -> (RgbImage, RgbImage) {
    let imgs: Vec<RgbImage> = (1..=runs)
        .map(|seed| {
            let scene = loader::load_str(xml, Path::new("test.xml"), &opts(&[], integrator, spp, seed * 104729))
                .expect("scene loads");
            render_scene(&scene)
        })
        .collect();
    mean_and_variance(&imgs)
}

/// Compare with a committed Mitsuba reference (REF.exr and REF_var.exr, 8 runs).
pub fn against_reference(mean: &RgbImage, var: &RgbImage, runs: usize, reference: &Path) -> Comparison {
    let rm = read_exr(reference).expect("reference");
    let var_path =
        reference.with_file_name(reference.file_name().unwrap().to_str().unwrap().replace(".exr", "_var.exr"));
    let rv = read_exr(&var_path).expect("reference variance");
    compare((mean, var, runs), (&rm, &rv, 8), 0.01, 9.0)
}
