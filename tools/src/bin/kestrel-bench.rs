//! `kestrel-bench [SCENE ...] [--spp N] [--threads N]`: the figures that speed and
//! memory targets are judged by, printed per scene as a markdown table.
//!
//! - load and BVH build time, and the peak memory of loading the scene, measured in a
//!   child process per scene (so no figure includes another scene's), and the memory
//!   its media's grids hold;
//! - ray throughput, closest hit and occlusion separately: diffuse bounce rays from the
//!   surfaces the camera sees, and shadow rays between such points;
//! - samples/s (= paths/s: one path per sample) for each integrator (`volpath` on a
//!   scene without media costs what `path` does, plus its transmittance bookkeeping);
//! - the farm (coordinator + 2 one-thread workers over loopback, the `--local` code
//!   paths) against one process, as a wall-time ratio.

use kestrel_core::math::{warp, Frame, Vec2};
use kestrel_core::sampler::SampleStream;
use kestrel_core::{integrator, load_file, render, LoadOptions};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map(|kib| kib / 1024.0)
        .unwrap_or(f64::NAN)
}

/// Closest-hit and occlusion Mrays/s on rays that look like a path tracer's.
fn ray_throughput(scene: &kestrel_core::Scene) -> (f64, f64) {
    let crop = scene.film.crop;
    let n = 400_000usize;
    // Surface points the camera sees, with their normals.
    let points: Vec<(glam::Vec3, glam::Vec3)> = (0..n)
        .into_par_iter()
        .filter_map(|i| {
            let mut s = SampleStream::new(11, i as u64, 0);
            let pos = Vec2::new(s.next_1d() * crop.w as f32, s.next_1d() * crop.h as f32);
            let ray = scene.camera.sample_ray(scene.film_position(pos), Vec2::splat(0.5));
            scene.intersect(&ray).map(|h| (h.p, if h.ng.dot(ray.d) < 0.0 { h.ng } else { -h.ng }))
        })
        .collect();
    if points.is_empty() {
        return (0.0, 0.0);
    }
    let bounce: Vec<kestrel_core::shape::Ray> = points
        .iter()
        .enumerate()
        .map(|(i, &(p, n))| {
            let mut s = SampleStream::new(12, i as u64, 0);
            let d = Frame::from_normal(n).to_world(warp::square_to_cosine_hemisphere(s.next_2d()));
            scene.geometry.spawn_ray(p, n, d)
        })
        .collect();
    let shadow: Vec<kestrel_core::shape::Ray> = (0..points.len())
        .map(|i| {
            let (p, n) = points[i];
            let (q, m) = points[(i * 7919 + 13) % points.len()];
            scene.geometry.spawn_ray_to(p, n, q, Some(m))
        })
        .collect();
    let t = Instant::now();
    let hits: usize = bounce.par_iter().map(|r| scene.intersect(r).is_some() as usize).sum();
    let closest = bounce.len() as f64 / t.elapsed().as_secs_f64() / 1e6;
    let t = Instant::now();
    let blocked: usize = shadow.par_iter().map(|r| scene.geometry.occluded(r) as usize).sum();
    let occl = shadow.len() as f64 / t.elapsed().as_secs_f64() / 1e6;
    std::hint::black_box((hits, blocked));
    (closest, occl)
}

/// The peak memory of loading `scene` (with `-D`-style defines) in a process of its
/// own, so that each scene's figure is its own and not the high-water mark of the
/// scenes, renders and in-process farm that ran before it.
fn load_peak_in_child(scene: &Path, defines: &[(String, String)], spp: u32) -> anyhow::Result<f64> {
    let mut cmd = std::process::Command::new(std::env::current_exe()?);
    cmd.arg("--load-peak").arg(scene).arg(spp.to_string());
    for (k, v) in defines {
        cmd.arg(format!("{k}={v}"));
    }
    let out = cmd.output()?;
    anyhow::ensure!(out.status.success(), "measuring {}: {}", scene.display(), String::from_utf8_lossy(&out.stderr));
    Ok(String::from_utf8(out.stdout)?.trim().parse()?)
}

fn main() -> anyhow::Result<()> {
    let mut scenes: Vec<PathBuf> = Vec::new();
    // The child of `load_peak_in_child`: load, print the peak, exit.
    let argv: Vec<String> = std::env::args().collect();
    if argv.get(1).map(String::as_str) == Some("--load-peak") {
        let spp: u32 = argv.get(3).ok_or_else(|| anyhow::anyhow!("--load-peak SCENE SPP [K=V ...]"))?.parse()?;
        let params = argv[4..]
            .iter()
            .map(|kv| kv.split_once('=').map(|(k, v)| (k.to_string(), v.to_string())))
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| anyhow::anyhow!("defines are K=V"))?;
        let _scene = load_file(Path::new(&argv[2]), &LoadOptions { params, spp: Some(spp), ..Default::default() })?;
        println!("{}", peak_rss_mib());
        return Ok(());
    }
    let mut spp = 64u32;
    let mut threads = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--spp" => spp = args.next().ok_or_else(|| anyhow::anyhow!("--spp N"))?.parse()?,
            "--threads" => threads = Some(args.next().ok_or_else(|| anyhow::anyhow!("--threads N"))?.parse::<usize>()?),
            s => scenes.push(s.into()),
        }
    }
    if let Some(t) = threads {
        rayon::ThreadPoolBuilder::new().num_threads(t).build_global()?;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf();
    if scenes.is_empty() {
        scenes.push(root.join("data/scenes/cornell/cornell.xml"));
        let shared = root.join("../shared/scenes/cornell-box/scene.xml");
        if shared.exists() {
            scenes.push(shared);
        }
        scenes.push(root.join("data/scenes/veach_mi/mi.xml"));
    }
    let rt = tokio::runtime::Runtime::new()?;
    println!("threads: {}, {spp} spp\n", rayon::current_num_threads());
    println!("| scene | primitives | load (s) | BVH (s) | peak MiB | grids MiB | closest Mrays/s | occlusion Mrays/s | path Msamples/s | volpath | direct | direct_bsdf | farm / single wall |");
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for scene_path in &scenes {
        let defines = vec![
            ("integrator".to_string(), "path".to_string()),
            ("resx".into(), "256".into()),
            ("resy".into(), "256".into()),
        ];
        // Only pass the parameters a scene declares.
        let text = std::fs::read_to_string(scene_path)?;
        let defines: Vec<(String, String)> =
            defines.into_iter().filter(|(k, _)| text.contains(&format!("name=\"{k}\""))).collect();
        let opts = LoadOptions { params: defines.clone(), spp: Some(spp), ..Default::default() };
        let t = Instant::now();
        let scene = load_file(scene_path, &opts)?;
        let load = t.elapsed().as_secs_f64();
        let peak = load_peak_in_child(scene_path, &defines, spp)?;
        // Each grid is loaded once and shared by every thread (an Arc per volume).
        let grids_mib =
            scene.media.iter().map(|m| m.sigma_t.bytes() + m.albedo.bytes()).sum::<usize>() as f64 / (1024.0 * 1024.0);
        let (closest, occl) = ray_throughput(&scene);
        let mut rates = Vec::new();
        let mut single_wall = 0.0;
        for integ in ["path", "volpath", "direct", "direct_bsdf"] {
            let s = load_file(scene_path, &LoadOptions { integrator: Some(integ.into()), ..opts.clone() })?;
            let i = integrator::create(&s);
            let t = Instant::now();
            let (_, stats) = render::render_image(&s, i.as_ref(), &|_| {});
            let secs = t.elapsed().as_secs_f64();
            if integ == "path" {
                single_wall = secs + load;
            }
            rates.push(stats.samples as f64 / secs / 1e6);
        }
        // The farm: the whole job through gRPC, from scene loading to the merged image.
        let farm_wall = rt.block_on(async {
            let t = Instant::now();
            let (url, token, _farm) = kestrel_cli::local::start(2).await?;
            let so = kestrel_coordinator::client::SubmitOptions {
                scene: scene_path.clone(),
                options: kestrel_core::job::JobOptions {
                    defines: defines.clone(),
                    spp: Some(spp),
                    ..Default::default()
                },
                ..Default::default()
            };
            let prepared = tokio::task::spawn_blocking(move || kestrel_coordinator::client::prepare(&so)).await??;
            let mut c = kestrel_coordinator::client::connect(&url, &token, None).await?;
            let (job, _) = kestrel_coordinator::client::submit(&mut c, prepared).await?;
            kestrel_coordinator::client::wait(&mut c, &job, |_| {}).await?;
            let _ = kestrel_coordinator::client::fetch_result(&mut c, &job).await?;
            anyhow::Ok(t.elapsed().as_secs_f64())
        })?;
        let name = scene_path.strip_prefix(&root).unwrap_or(scene_path).display().to_string();
        println!(
            "| {name} | {} | {load:.3} | {:.3} | {peak:.0} | {grids_mib:.3} | {closest:.2} | {occl:.2} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
            scene.geometry.prim_count(),
            scene.bvh_seconds,
            rates[0],
            rates[1],
            rates[2],
            rates[3],
            farm_wall / single_wall
        );
    }
    Ok(())
}
