//! `kestrel scene.xml -o out.exr [-i path|volpath|guided|direct|direct_bsdf] [-s SPP] [-D key=value]`
//! and `kestrel converge scene.xml -o PREFIX ...`.

mod converge;
mod plot;
mod preview;

use anyhow::{bail, Context, Result};
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use kestrel_core::{adaptive, imageio, integrator, loader, render};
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
    /// Worker threads (default: all cores).
    #[arg(short = 't', long)]
    threads: Option<usize>,
    /// Show the render live in a browser: the dashboard's job page is served here (the
    /// address to open, with its token, is printed on stderr).
    #[arg(long, value_name = "ADDR")]
    preview: Option<std::net::SocketAddr>,
    /// An adaptive render (--target-error, --time-budget) whose sums take more than
    /// this keeps them in a file beside the output instead of memory (112 bytes a
    /// pixel, 128 with alpha; the file's name is removed once it is open, so nothing is
    /// left behind).
    #[arg(long, value_name = "BYTES", default_value_t = 1 << 30)]
    max_adaptive_sums_bytes: u64,
    #[command(flatten)]
    job: kestrel_cli::JobArgs,
}

fn main() -> std::process::ExitCode {
    kestrel_cli::init_logging("warn");
    kestrel_cli::exit_code(run())
}

fn finish(bar: &Option<ProgressBar>) {
    if let Some(b) = bar {
        b.finish_and_clear();
    }
}

/// An image too large to hold as sums, written a band at a time: the writer asks for
/// rows from the top, and `rows(y0, y1)` gives their final sums (rendering them, or
/// reading them back), at most `band_rows` rows at once; each band is developed and
/// dropped in turn. A PNG is encoded band by band too.
fn write_banded(
    out: &std::path::Path,
    (width, height): (u32, u32),
    band_rows: u32,
    mut rows: impl FnMut(u32, u32) -> Result<kestrel_core::film::Block> + Send,
    channels: imageio::Channels,
    alpha: bool,
) -> Result<()> {
    let (w, h) = (width as usize, height as usize);
    let is_exr = out.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    // The encoders' callbacks cannot fail: the first error is kept, black rows go on,
    // and the file is removed.
    let error: std::sync::Mutex<Option<anyhow::Error>> = std::sync::Mutex::new(None);
    let mut band = |y0: usize, y1: usize| match rows(y0 as u32, y1 as u32) {
        Ok(b) => b.develop(),
        Err(e) => {
            error.lock().unwrap().get_or_insert(e);
            imageio::RgbImage::new(w, y1 - y0)
        }
    };
    let written = if !is_exr {
        let mut y0 = 0usize;
        imageio::write_png_banded(out, w, h, alpha, channels, || {
            let y1 = (y0 + band_rows as usize).min(h);
            let img = band(y0, y1);
            y0 = y1;
            img
        })
    } else {
        // The writer's pixel function is Fn + Sync and runs on this thread. It walks the
        // file's blocks in order, but a block (a tile of 64 rows) can straddle two bands,
        // so the last two developed bands are kept.
        let state = std::sync::Mutex::new((&mut band, Vec::<(usize, imageio::RgbImage)>::new()));
        let pixel = |x: usize, y: usize| -> (kestrel_core::math::Spectrum, f32) {
            let mut guard = state.lock().unwrap();
            let (band, developed) = &mut *guard;
            let holds = |(y0, img): &(usize, imageio::RgbImage)| y >= *y0 && y < *y0 + img.height;
            if !developed.iter().any(holds) {
                let y0 = developed.last().map_or(0, |(y0, img)| y0 + img.height);
                assert!(y >= y0, "row {y} asked for after its band was dropped");
                let y1 = (y0 + band_rows as usize).min(h);
                developed.push((y0, band(y0, y1)));
                if developed.len() > 2 {
                    developed.remove(0);
                }
            }
            let (y0, img) = developed.iter().find(|b| holds(b)).expect("the band holding the row");
            let i = (y - y0) * img.width + x;
            (img.data[i], img.alpha.as_ref().map_or(1.0, |a| a[i]))
        };
        imageio::write_exr_as(out, w, h, channels, alpha, pixel)
    };
    if let Some(e) = error.into_inner().unwrap() {
        let _ = std::fs::remove_file(out);
        return Err(e);
    }
    Ok(written?)
}

pub(crate) fn set_threads(threads: Option<usize>) -> Result<()> {
    if let Some(t) = threads {
        if t == 0 {
            bail!("--threads must be at least 1");
        }
        rayon::ThreadPoolBuilder::new().num_threads(t).build_global().context("thread pool")?;
    }
    Ok(())
}

fn run() -> Result<()> {
    let argv: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if argv.get(1).is_some_and(|a| a == "converge") {
        let args =
            converge::ConvergeArgs::parse_from(std::iter::once(argv[0].clone()).chain(argv[2..].iter().cloned()));
        return converge::run(args);
    }
    let args = Args::parse();
    match args.output.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("exr") | Some("png") => {}
        _ => bail!("{}: output must end in .exr or .png", args.output.display()),
    }
    let job = args.job.options()?;
    if let Some(at) = args.preview {
        if args.threads == Some(0) {
            bail!("--threads must be at least 1");
        }
        return preview::run(args.scene, args.output, args.threads, job, at);
    }
    set_threads(args.threads)?;
    let opts = job.load_options()?;
    let t0 = Instant::now();
    let scene = loader::load_file(&args.scene, &opts)?;
    let load_time = t0.elapsed();
    let integ = integrator::create(&scene);
    let crop = scene.film.crop;
    let bar = if !std::io::stderr().is_terminal() {
        None
    } else if job.adaptive.is_some() {
        let b = ProgressBar::new_spinner();
        b.set_style(ProgressStyle::with_template("{spinner} {elapsed_precise} {human_pos} samples").unwrap());
        Some(b)
    } else {
        let b = ProgressBar::new(crop.area() * scene.spp as u64);
        b.set_style(ProgressStyle::with_template("{bar:40} {percent:>3}% {elapsed_precise} eta {eta}").unwrap());
        Some(b)
    };
    let t1 = Instant::now();
    let progress = |done: u64| {
        if let Some(b) = &bar {
            b.set_position(done);
        }
    };
    // The time reported is the render's; a banded image renders as it is written, so
    // its time includes the writing.
    let (stats, report, secs) = if let Some(controls) = &job.adaptive {
        // Sums too large for memory go to a file beside the output, gone when done.
        let bytes = adaptive::AdaptiveSums::bytes(&scene);
        let mut sums = if bytes > args.max_adaptive_sums_bytes {
            let mut name = args.output.file_name().unwrap_or_default().to_os_string();
            name.push(".kestrel-sums");
            let path = args.output.with_file_name(name);
            let (gb, dir) = (bytes as f64 / 1e9, path.parent().unwrap_or(std::path::Path::new(".")));
            eprintln!("the adaptive render keeps its sums ({gb:.1} GB) in an unnamed file in {}", dir.display());
            adaptive::AdaptiveSums::in_file(&scene, &path, render::BAND_PIXELS)?
        } else {
            adaptive::AdaptiveSums::in_memory(&scene)
        };
        let (st, r) =
            adaptive::render_adaptive_into(&scene, integ.as_ref(), scene.seed, controls, &mut sums, &progress)?;
        let secs = t1.elapsed().as_secs_f64();
        finish(&bar);
        match &mut sums {
            adaptive::AdaptiveSums::Memory(b) => {
                imageio::write_image_as(&args.output, &b.develop(), scene.film.channels)?
            }
            adaptive::AdaptiveSums::File { .. } => {
                let band_rows = sums.band_rows();
                let rows = |y0, y1| Ok(sums.rows(y0, y1)?);
                write_banded(&args.output, (crop.w, crop.h), band_rows, rows, scene.film.channels, scene.film.alpha)?
            }
        }
        (st, Some(r), secs)
    } else {
        let mut banded = render::Banded::new(&scene, integ.as_ref(), &progress, render::BAND_PIXELS);
        let secs = if banded.band_rows() >= crop.h {
            let b = banded.rows(0, crop.h);
            let secs = t1.elapsed().as_secs_f64();
            finish(&bar);
            imageio::write_image_as(&args.output, &b.develop(), scene.film.channels)?;
            secs
        } else {
            let band_rows = banded.band_rows();
            let rows = |y0, y1| Ok(banded.rows(y0, y1));
            write_banded(&args.output, (crop.w, crop.h), band_rows, rows, scene.film.channels, scene.film.alpha)?;
            finish(&bar);
            t1.elapsed().as_secs_f64()
        };
        (banded.stats, None, secs)
    };
    if stats.nonfinite > 0 {
        eprintln!("warning: {} samples were NaN or infinite and were left out of the image", stats.nonfinite);
    }
    let rays = stats.rays + stats.shadow_rays;
    let spp = match &report {
        Some(r) => format!(
            "{:.1} spp (tiles {}..{}, {} rounds, {}, estimated relative error {:.4})",
            r.mean_spp,
            r.min_spp,
            r.max_spp,
            r.rounds,
            r.stopped.describe(),
            r.estimated_error
        ),
        None => format!("{} spp", scene.spp),
    };
    println!(
        "{}: {}x{} {} ({}) in {:.2} s (load {:.2} s): {:.3} Msamples/s, {:.2} Mrays/s -> {}",
        args.scene.display(),
        crop.w,
        crop.h,
        spp,
        scene.integrator.name,
        secs,
        load_time.as_secs_f64(),
        stats.samples as f64 / secs / 1e6,
        rays as f64 / secs / 1e6,
        args.output.display()
    );
    Ok(())
}
