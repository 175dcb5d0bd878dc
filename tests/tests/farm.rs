//! The farm end to end: real `kestrel-coord` and `kestrel-worker` processes on
//! loopback, ports chosen by the OS. Every farm image must equal the single-process
//! `kestrel` render of the same scene, spp and seed, bit for bit.

use kestrel_tests::*;
use std::path::Path;

fn single(scene: &Path, out: &Path, args: &[&str]) {
    run_ok(bin("kestrel").arg(scene).arg("-o").arg(out).args(args));
}

/// A farm job: scene, render options (as for `kestrel`), split options.
type Job<'a> = (std::path::PathBuf, Vec<&'a str>, Vec<&'a str>);

/// Submit every job at once to the farm at `url`, then check each image against
/// `kestrel`'s render of the same scene and options, bit for bit.
fn farm_matches_single(url: &str, dir: &Path, jobs: &[Job]) {
    let submits: Vec<(Proc, std::path::PathBuf)> = jobs
        .iter()
        .enumerate()
        .map(|(i, (scene, args, split))| {
            let out = dir.join(format!("farm{i}.exr"));
            (spawn_submit(scene, &out, &[&args[..], &split[..]].concat(), url), out)
        })
        .collect();
    for (i, (p, out)) in submits.into_iter().enumerate() {
        let (ok, err) = finish_submit(p);
        assert!(ok, "submit {i}: {err}");
        let reference = dir.join(format!("single{i}.exr"));
        single(&jobs[i].0, &reference, &jobs[i].1);
        same_pixels(&out, &reference).unwrap_or_else(|e| panic!("job {i}: {e}"));
    }
}

#[test]
fn coordinator_and_three_workers_render_two_jobs_bit_identically() {
    let dir = tempfile::tempdir().unwrap();
    let (_coord, url) = start_coordinator(&dir.path().join("coord"), &[]);
    let _workers: Vec<Proc> =
        (0..3).map(|i| start_worker(&url, &dir.path().join(format!("w{i}")), &format!("w{i}"))).collect();
    let ws = workspace();
    // The features scene ships an OBJ and a PNG texture: only the bundle can bring them.
    let jobs = [
        (
            ws.join("data/scenes/cornell/cornell.xml"),
            vec!["-s", "24", "-D", "res=80", "--seed", "7"],
            vec!["--tile", "24", "--spp-per-unit", "5"],
        ),
        (ws.join("data/scenes/features/features.xml"), vec!["-s", "12"], vec!["--tile", "40", "--spp-per-unit", "12"]),
    ];
    farm_matches_single(&url, dir.path(), &jobs);
    let status = run_ok(bin("kestrel-coord").args(["status", "--coordinator", &url]));
    assert!(status.contains("job-1") && status.contains("job-2") && status.matches("done").count() >= 2, "{status}");
    assert_eq!(status.matches(" w").count(), 3, "three workers listed:\n{status}");
}

/// Filters with negative lobes (mitchell, lanczos) across tile borders, scenes whose
/// bundles carry serialized meshes, a PLY, a texture and shape groups, an RGBA film
/// (its alpha channel bit-identical too), `sample_border` (edge tiles sample beyond
/// the image), and mesh attributes with `luminance_alpha` and `xyz` films (files holding
/// Mitsuba's channels, checked by name), participating media with a smoke grid, and a
/// textured light sampled by its radiance.
#[test]
fn negative_lobe_filters_and_instanced_serialized_scenes_are_bit_identical_on_the_farm() {
    let dir = tempfile::tempdir().unwrap();
    let (_coord, url) = start_coordinator(&dir.path().join("coord"), &[]);
    let _workers: Vec<Proc> =
        (0..2).map(|i| start_worker(&url, &dir.path().join(format!("w{i}")), &format!("w{i}"))).collect();
    let ws = workspace();
    // The sky panel reads its image from a sibling folder; a job ships one folder.
    let sky_dir = dir.path().join("sky");
    std::fs::create_dir_all(&sky_dir).unwrap();
    std::fs::copy(ws.join("data/scenes/materials/sky.exr"), sky_dir.join("sky.exr")).unwrap();
    let xml = std::fs::read_to_string(ws.join("data/scenes/lights/sky_panel.xml")).unwrap();
    let sky_panel = sky_dir.join("sky_panel.xml");
    std::fs::write(&sky_panel, xml.replace("../materials/sky.exr", "sky.exr")).unwrap();
    let jobs = [
        (
            ws.join("data/scenes/geometry/geometry.xml"),
            vec!["-s", "6", "--seed", "3"],
            vec!["--tile", "16", "--spp-per-unit", "4"],
        ),
        (
            ws.join("data/scenes/geometry/orthographic.xml"),
            vec!["-s", "5"],
            vec!["--tile", "20", "--spp-per-unit", "2"],
        ),
        (ws.join("data/scenes/geometry/instances.xml"), vec!["-s", "4"], vec!["--tile", "32", "--spp-per-unit", "3"]),
        (ws.join("data/scenes/geometry/alpha.xml"), vec!["-s", "5"], vec!["--tile", "24", "--spp-per-unit", "2"]),
        (
            ws.join("data/scenes/geometry/attributes.xml"),
            vec!["-s", "4", "-D", "pixel_format=luminance_alpha"],
            vec!["--tile", "24", "--spp-per-unit", "2"],
        ),
        (
            ws.join("data/scenes/geometry/attributes.xml"),
            vec!["-s", "3", "-D", "pixel_format=xyz"],
            vec!["--tile", "32", "--spp-per-unit", "1"],
        ),
        (
            ws.join("data/scenes/geometry/sample_border.xml"),
            vec!["-s", "4"],
            vec!["--tile", "16", "--spp-per-unit", "3"],
        ),
        // Media with a smoke grid (the .vol travels in the bundle), and a textured
        // light sampled by its radiance (the pieces each worker cuts must agree).
        (
            ws.join("data/scenes/media/media.xml"),
            vec!["-s", "6", "--seed", "5"],
            vec!["--tile", "24", "--spp-per-unit", "2"],
        ),
        (sky_panel, vec!["-s", "4"], vec!["--tile", "32", "--spp-per-unit", "1"]),
    ];
    farm_matches_single(&url, dir.path(), &jobs);
    let names = |i: usize| kestrel_core::imageio::exr_channel_names(&dir.path().join(format!("farm{i}.exr"))).unwrap();
    assert_eq!(names(4), ["A", "Y"]);
    assert_eq!(names(5), ["X", "Y", "Z"]);
}

#[test]
fn local_mode_matches_single_process() {
    let dir = tempfile::tempdir().unwrap();
    let scene = workspace().join("data/scenes/materials/materials.xml");
    let (farm, reference) = (dir.path().join("local.exr"), dir.path().join("single.exr"));
    run_ok(bin("kestrel-coord").args(["submit", "--local", "2"]).arg(&scene).arg("-o").arg(&farm).args([
        "-s",
        "8",
        "--tile",
        "32",
        "--spp-per-unit",
        "3",
    ]));
    single(&scene, &reference, &["-s", "8"]);
    same_pixels(&farm, &reference).unwrap();
    // The low-discrepancy sampler is a pure function of (seed, pixel, sample) too.
    let sobol_scene = dir.path().join("cornell_ld.xml");
    let text = std::fs::read_to_string(workspace().join("data/scenes/cornell/cornell.xml")).unwrap();
    std::fs::write(&sobol_scene, text.replace(r#"<sampler type="independent">"#, r#"<sampler type="ldsampler">"#))
        .unwrap();
    let (farm_ld, single_ld) = (dir.path().join("local_ld.exr"), dir.path().join("single_ld.exr"));
    run_ok(bin("kestrel-coord").args(["submit", "--local", "2"]).arg(&sobol_scene).arg("-o").arg(&farm_ld).args([
        "-s",
        "6",
        "-D",
        "res=40",
        "--tile",
        "16",
        "--spp-per-unit",
        "4",
    ]));
    single(&sobol_scene, &single_ld, &["-s", "6", "-D", "res=40"]);
    same_pixels(&farm_ld, &single_ld).unwrap();
    // The comparison has teeth: another seed is another image.
    let other = dir.path().join("other.exr");
    single(&scene, &other, &["-s", "8", "--seed", "1"]);
    assert!(same_pixels(&farm, &other).is_err());
}

/// An image past one band of sums (`render::BAND_PIXELS`) renders and is written band
/// by band in one process: the same pixels as the farm's, as EXR and as PNG.
#[test]
fn large_images_render_in_bands_with_the_farms_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let scene = workspace().join("data/scenes/cornell/cornell.xml");
    // 1600 x 1600 = 2.56 Mpx: two bands of 1280 and 320 rows.
    let args = ["-i", "direct", "-s", "2", "-D", "res=1600", "--seed", "4"];
    let (banded, farm) = (dir.path().join("banded.exr"), dir.path().join("farm.exr"));
    single(&scene, &banded, &args);
    run_ok(bin("kestrel-coord").args(["submit", "--local", "1"]).arg(&scene).arg("-o").arg(&farm).args(args));
    same_pixels(&banded, &farm).unwrap();
    let (banded_png, farm_png) = (dir.path().join("banded.png"), dir.path().join("farm.png"));
    single(&scene, &banded_png, &args);
    run_ok(bin("kestrel-coord").args(["submit", "--local", "1"]).arg(&scene).arg("-o").arg(&farm_png).args(args));
    assert_eq!(std::fs::read(&banded_png).unwrap(), std::fs::read(&farm_png).unwrap(), "the same PNG bytes");
}

#[test]
fn submit_refuses_a_broken_scene_with_its_location() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("bad.xml");
    std::fs::write(&scene, "<scene version=\"3.0.0\">\n  <shape type=\"teapot\"/>\n</scene>\n").unwrap();
    let out = bin("kestrel-coord")
        .args(["submit"])
        .arg(&scene)
        .args(["--coordinator", "http://127.0.0.1:9"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.xml:2:3") && err.contains("teapot"), "{err}");
}

#[test]
fn wrong_or_missing_tokens_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (_coord, url) = start_coordinator(&dir.path().join("coord"), &[]);
    let (ok, _, err) = run(bin("kestrel-coord")
        .args(["status", "--coordinator", &url])
        .env("KESTREL_TOKEN", "not-the-right-token-at-all"));
    assert!(!ok && err.contains("wrong token"), "{err}");
    let (ok, _, err) = run(bin("kestrel-coord").args(["status", "--coordinator", &url]).env_remove("KESTREL_TOKEN"));
    assert!(!ok && err.contains("no token"), "{err}");
    let (ok, _, err) =
        run(bin("kestrel-worker").args(["--coordinator", &url]).env("KESTREL_TOKEN", "another-wrong-token-xyz"));
    assert!(!ok && err.contains("wrong token"), "{err}");
    let (ok, out, _) = run(bin("kestrel-coord").args(["status", "--coordinator", &url]));
    assert!(ok && out.contains("worker"), "{out}");
}

/// Files outside the scene's folder are never shipped: submit refuses, naming the file.
#[test]
fn bundle_paths_that_escape_the_scene_folder_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("scene")).unwrap();
    std::fs::write(dir.path().join("outside.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let scene = dir.path().join("scene/s.xml");
    std::fs::write(
        &scene,
        r#"<scene version="3.0.0"><sensor type="perspective"><film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/></film></sensor>
        <shape type="obj"><string name="filename" value="../outside.obj"/></shape></scene>"#,
    )
    .unwrap();
    let (ok, _, err) =
        run(bin("kestrel-coord").arg("submit").arg(&scene).args(["--coordinator", "http://127.0.0.1:9"]));
    assert!(!ok && err.contains("outside.obj") && err.contains("outside the scene's folder"), "{err}");
}

/// A target-error job plans its rounds from exact sums only, so the farm (two worker
/// processes, units of 3 spp) gives the same bits as `kestrel --target-error`, however
/// the units were spread. A budgeted job ends near its deadline with a whole image.
#[test]
fn adaptive_jobs_on_the_farm() {
    let dir = tempfile::tempdir().unwrap();
    let (_coord, url) = start_coordinator(&dir.path().join("coord"), &[]);
    let _workers: Vec<Proc> =
        (0..2).map(|i| start_worker(&url, &dir.path().join(format!("w{i}")), &format!("w{i}"))).collect();
    let scene = workspace().join("data/scenes/cornell/cornell.xml");
    let (farm, reference) = (dir.path().join("farm.exr"), dir.path().join("single.exr"));
    let args = ["--target-error", "0.12", "-D", "res=72", "--seed", "3"];
    let p = spawn_submit(&scene, &farm, &[&args[..], &["--spp-per-unit", "3"]].concat(), &url);
    let (ok, err) = finish_submit(p);
    assert!(ok, "{err}");
    single(&scene, &reference, &args);
    same_pixels(&farm, &reference).unwrap();
    // Sums kept in a file beside the output (bands of 64 rows) instead of memory: the
    // same bits, as EXR and PNG, and the file is gone afterwards.
    let on_disk = ["--max-adaptive-sums-bytes", "1"];
    for out in ["on_disk.exr", "on_disk.png"].map(|f| dir.path().join(f)) {
        let (ok, _, err) = run(bin("kestrel").arg(&scene).arg("-o").arg(&out).args(args).args(on_disk));
        assert!(ok && err.contains("keeps its sums (0.0 GB) in an unnamed file in"), "{err}");
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().flatten().map(|e| e.file_name()).collect();
        assert!(left.iter().all(|n| !n.to_string_lossy().contains("kestrel-sums")), "left behind: {left:?}");
    }
    same_pixels(&dir.path().join("on_disk.exr"), &reference).unwrap();
    let in_memory = dir.path().join("in_memory.png");
    single(&scene, &in_memory, &args);
    assert_eq!(std::fs::read(&in_memory).unwrap(), std::fs::read(dir.path().join("on_disk.png")).unwrap());
    let status = run_ok(bin("kestrel-coord").args(["status", "--coordinator", &url]));
    assert!(status.contains("job-1"), "{status}");

    let budgeted = dir.path().join("budget.exr");
    let t = std::time::Instant::now();
    let p = spawn_submit(&scene, &budgeted, &["--time-budget", "2", "-D", "res=96"], &url);
    let (ok, err) = finish_submit(p);
    let secs = t.elapsed().as_secs_f64();
    assert!(ok, "{err}");
    // Loose: the job must stop issuing work at its deadline (not a speed target).
    assert!(secs < 10.0, "a 2 s budget took {secs} s");
    let img = kestrel_core::imageio::read_exr(&budgeted).unwrap();
    let black = img.data.iter().filter(|c| c.max_element() <= 0.0).count();
    assert!(black < img.data.len() / 4, "{black} black pixels: the first round did not complete");
}
