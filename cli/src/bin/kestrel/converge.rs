//! `kestrel converge`: error against time for several integrators and samplers.

use anyhow::{bail, Context, Result};
use clap::Parser;
use kestrel_core::converge::{self, Curve, Reference, Region};
use kestrel_core::film::{Block, Rect};
use kestrel_core::sampler::SamplerKind;
use kestrel_core::{imageio, integrator, loader, render};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(name = "kestrel converge", about = "Measure error against render time")]
pub struct ConvergeArgs {
    /// Scene file.
    scene: PathBuf,
    /// Output prefix: writes PREFIX.csv, PREFIX.md and PREFIX.png.
    #[arg(short, long)]
    output: PathBuf,
    /// Integrators to measure, comma-separated.
    #[arg(long, default_value = "path,direct,direct_bsdf", value_delimiter = ',')]
    integrators: Vec<String>,
    /// Samplers to measure, comma-separated (default: the scene's).
    #[arg(long, value_delimiter = ',')]
    samplers: Vec<String>,
    /// Sample counts at which to measure, comma-separated, increasing.
    #[arg(long, default_value = "1,2,4,8,16,32,64,128,256", value_delimiter = ',')]
    spp: Vec<u64>,
    /// Reference image (EXR, the render's size). Without it kestrel renders one.
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Samples per pixel of a self-rendered reference (default: 4x the largest --spp).
    #[arg(long)]
    reference_spp: Option<u64>,
    /// A region to measure separately: a shape id of the scene, or NAME=X,Y,W,H in
    /// pixels (repeatable). Default: the scene's named shapes, if there are at most 8.
    #[arg(long = "region")]
    regions: Vec<String>,
    /// Errors whose time to reach goes in the table, comma-separated.
    #[arg(long, default_value = "1e-2,1e-3", value_delimiter = ',')]
    targets: Vec<f64>,
    /// Scene parameter: -D name=value (repeatable).
    #[arg(short = 'D', value_name = "KEY=VALUE")]
    defines: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(short = 't', long)]
    threads: Option<usize>,
    /// Random seed of the measured renders.
    #[arg(long)]
    seed: Option<u64>,
}

fn parse_region(spec: &str, scene: &kestrel_core::scene::Scene) -> Result<Region> {
    let crop = scene.film.crop;
    if let Some((name, rect)) = spec.split_once('=') {
        let v: Vec<u32> = rect
            .split(',')
            .map(|x| x.trim().parse::<u32>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("--region {spec}: expected NAME=X,Y,W,H"))?;
        let [x0, y0, w, h] = v[..] else { bail!("--region {spec}: expected NAME=X,Y,W,H") };
        return converge::region_from_rect(name, Rect { x0, y0, w, h }, crop.w, crop.h).map_err(anyhow::Error::msg);
    }
    Ok(converge::regions_from_shapes(scene, &[spec.to_string()]).map_err(anyhow::Error::msg)?.remove(0))
}

fn sampler_name(k: SamplerKind) -> &'static str {
    match k {
        SamplerKind::Independent => "independent",
        SamplerKind::Sobol => "sobol",
    }
}

/// Render `spp_steps` progressively (each step adds the samples up to it), measuring
/// after each. The image at each step equals a fresh render at that spp: samples are
/// seeded by their index. (A learning integrator renders each step afresh.)
fn measure_curve(
    scene: &kestrel_core::scene::Scene,
    spp_steps: &[u64],
    reference: &Reference,
    regions: &[Region],
) -> Curve {
    let integ = integrator::create(scene);
    let crop = scene.film.crop;
    let image = Rect { x0: 0, y0: 0, w: crop.w, h: crop.h };
    let factor = scene.film.filter.variance_factor();
    let mut block = Block::new(image);
    let (mut done, mut seconds) = (0u64, 0.0);
    let mut points = Vec::new();
    for &spp in spp_steps {
        let t = Instant::now();
        if integ.learns() {
            // A learning integrator's image at N spp is its own render of N spp (its
            // rounds depend on N), so each step is a fresh render, timed from scratch.
            let fresh = integrator::create(scene);
            block = Block::new(image);
            render::render_rounds_into(scene, fresh.as_ref(), image, spp, scene.seed, &|_| {}, &mut block);
            seconds = t.elapsed().as_secs_f64();
        } else {
            let (b, _) = render::render_rect(scene, integ.as_ref(), image, done..spp, scene.seed, &|_| {});
            block.merge(&b);
            seconds += t.elapsed().as_secs_f64();
        }
        done = spp;
        let m = converge::measure(&block, factor, reference, regions);
        eprintln!(
            "  {:>12} {:>11} {spp:>6} spp {seconds:>9.3} s  relMSE {:.3e} (estimated {:.3e})",
            scene.integrator.name,
            sampler_name(scene.sampler),
            m.rel_mse,
            m.estimated
        );
        points.push((spp, seconds, m));
    }
    Curve { integrator: scene.integrator.name.clone(), sampler: sampler_name(scene.sampler).into(), points }
}

fn with_extension(prefix: &Path, ext: &str) -> PathBuf {
    let mut s = prefix.as_os_str().to_owned();
    s.push(ext);
    PathBuf::from(s)
}

pub fn run(args: ConvergeArgs) -> Result<()> {
    let params = kestrel_cli::parse_defines(&args.defines)?;
    crate::set_threads(args.threads)?;
    let mut steps = args.spp.clone();
    if steps.is_empty() || steps.contains(&0) || steps.windows(2).any(|w| w[0] >= w[1]) {
        bail!("--spp must be increasing sample counts of at least 1");
    }
    if let Some(&t) = args.targets.iter().find(|t| !(t.is_finite() && **t > 0.0)) {
        bail!("--targets: {t} is not a positive error");
    }
    if args.integrators.is_empty() {
        bail!("--integrators: none given");
    }
    let max_spp = *steps.last().unwrap();
    u32::try_from(max_spp).context("--spp: too many samples")?;
    steps.dedup();
    let samplers: Vec<Option<SamplerKind>> = if args.samplers.is_empty() {
        vec![None]
    } else {
        args.samplers.iter().map(|s| loader::parse_sampler(s).map(Some)).collect::<Result<_, _>>()?
    };
    let load = |integ: &str, sampler: Option<SamplerKind>, spp: u64, seed: Option<u64>| {
        let opts = loader::LoadOptions {
            params: params.clone(),
            integrator: Some(integ.to_string()),
            spp: Some(u32::try_from(spp).unwrap_or(u32::MAX)),
            seed,
            sampler,
        };
        loader::load_file(&args.scene, &opts)
    };
    let first = load(&args.integrators[0], samplers[0], max_spp, args.seed)?;
    if let Some(dir) = args.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
    }
    let crop = first.film.crop;
    let regions: Vec<Region> = if args.regions.is_empty() {
        let named = converge::named_shapes(&first);
        if named.len() <= 8 {
            converge::regions_from_shapes(&first, &named).map_err(anyhow::Error::msg)?
        } else {
            Vec::new()
        }
    } else {
        args.regions.iter().map(|r| parse_region(r, &first)).collect::<Result<_>>()?
    };
    let reference = match &args.reference {
        Some(p) => {
            let img = imageio::read_exr(p)?;
            if img.width != crop.w as usize || img.height != crop.h as usize {
                bail!(
                    "{}: the reference is {}x{}, the render {}x{}",
                    p.display(),
                    img.width,
                    img.height,
                    crop.w,
                    crop.h
                );
            }
            Reference::from_image(&img).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?
        }
        None => {
            let ref_spp = args.reference_spp.unwrap_or(4 * max_spp);
            // A seed of its own: a reference sharing the measured renders' samples would
            // hide their error.
            let seed = first.seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let scene = load(&args.integrators[0], samplers[0], ref_spp, Some(seed))?;
            eprintln!(
                "no --reference: rendering one with {} / {} at {ref_spp} spp (seed {seed})",
                scene.integrator.name,
                sampler_name(scene.sampler)
            );
            let integ = integrator::create(&scene);
            let (block, _) = render::render_image(&scene, integ.as_ref(), &|_| {});
            let path = with_extension(&args.output, "_reference.exr");
            imageio::write_exr(&path, &block.develop())?;
            eprintln!("reference written to {}", path.display());
            Reference::from_block(&block, scene.film.filter.variance_factor()).map_err(anyhow::Error::msg)?
        }
    };
    let mut curves = Vec::new();
    for &sampler in &samplers {
        for integ in &args.integrators {
            let scene = load(integ, sampler, max_spp, args.seed)?;
            curves.push(measure_curve(&scene, &steps, &reference, &regions));
        }
    }
    let title = format!("{} ({}x{})", args.scene.display(), crop.w, crop.h);
    let csv = with_extension(&args.output, ".csv");
    let md = with_extension(&args.output, ".md");
    let png = with_extension(&args.output, ".png");
    std::fs::write(&csv, converge::to_csv(&curves, &regions)).with_context(|| format!("{}", csv.display()))?;
    let table = converge::to_markdown(&title, &curves, &regions, &args.targets);
    std::fs::write(&md, &table).with_context(|| format!("{}", md.display()))?;
    crate::plot::error_over_time(&png, &title, &curves, &args.targets)?;
    println!("{table}");
    println!("wrote {}, {} and {}", csv.display(), md.display(), png.display());
    Ok(())
}
