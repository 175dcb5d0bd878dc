//! `kestrel scene.xml -o out.exr [-i path|direct|direct_bsdf] [-s SPP] [-D key=value]`

use anyhow::{bail, Context, Result};
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use kestrel_core::{imageio, integrator, loader, render};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(name = "kestrel", version, about = "Render a Mitsuba XML scene")]
struct Args {
    /// Scene file (Mitsuba 3 XML, or a pre-2.0 file).
    scene: PathBuf,
    /// Output image: .exr (linear float RGB) or .png (sRGB).
    #[arg(short, long)]
    output: PathBuf,
    /// Integrator: path, direct or direct_bsdf (replaces the scene's).
    #[arg(short, long)]
    integrator: Option<String>,
    /// Samples per pixel (replaces the scene's sample_count).
    #[arg(short = 's', long = "spp")]
    spp: Option<u32>,
    /// Scene parameter, overriding a <default>: -D name=value (repeatable).
    #[arg(short = 'D', value_name = "KEY=VALUE")]
    defines: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(short = 't', long)]
    threads: Option<usize>,
    /// Random seed (replaces the sampler's seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Sampler: independent or sobol (replaces the scene's).
    #[arg(long)]
    sampler: Option<String>,
}

fn main() -> std::process::ExitCode {
    kestrel_core::cli::init_logging("warn");
    kestrel_core::cli::exit_code(run())
}

fn run() -> Result<()> {
    let args = Args::parse();
    let mut params = Vec::new();
    for d in &args.defines {
        let Some((k, v)) = d.split_once('=') else { bail!("-D {d}: expected key=value") };
        if k.is_empty() {
            bail!("-D {d}: empty key");
        }
        params.push((k.to_string(), v.to_string()));
    }
    match args.output.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("exr") | Some("png") => {}
        _ => bail!("{}: output must end in .exr or .png", args.output.display()),
    }
    if let Some(t) = args.threads {
        if t == 0 {
            bail!("--threads must be at least 1");
        }
        rayon::ThreadPoolBuilder::new().num_threads(t).build_global().context("thread pool")?;
    }
    let sampler = args.sampler.as_deref().map(loader::parse_sampler).transpose()?;
    let opts =
        loader::LoadOptions { params, integrator: args.integrator.clone(), spp: args.spp, seed: args.seed, sampler };
    let t0 = Instant::now();
    let scene = loader::load_file(&args.scene, &opts)?;
    let load_time = t0.elapsed();
    let integ = integrator::create(&scene);
    let crop = scene.film.crop;
    let total = crop.area() * scene.spp as u64;
    let bar = if std::io::stderr().is_terminal() {
        let b = ProgressBar::new(total);
        b.set_style(ProgressStyle::with_template("{bar:40} {percent:>3}% {elapsed_precise} eta {eta}").unwrap());
        Some(b)
    } else {
        None
    };
    let t1 = Instant::now();
    let progress = |done: u64| {
        if let Some(b) = &bar {
            b.set_position(done);
        }
    };
    let (block, stats) = render::render_image(&scene, integ.as_ref(), &progress);
    let secs = t1.elapsed().as_secs_f64();
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    imageio::write_image(&args.output, &block.develop())?;
    if stats.nonfinite > 0 {
        eprintln!("warning: {} samples were NaN or infinite and were left out of the image", stats.nonfinite);
    }
    let rays = stats.rays + stats.shadow_rays;
    println!(
        "{}: {}x{} {} spp ({}) in {:.2} s (load {:.2} s): {:.3} Msamples/s, {:.2} Mrays/s -> {}",
        args.scene.display(),
        crop.w,
        crop.h,
        scene.spp,
        scene.integrator.name,
        secs,
        load_time.as_secs_f64(),
        stats.samples as f64 / secs / 1e6,
        rays as f64 / secs / 1e6,
        args.output.display()
    );
    Ok(())
}
