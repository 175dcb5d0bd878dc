//! `--target-unit-seconds` with real processes: two scenes of very different cost get
//! very different unit sizes, their units take about the target, and the images equal
//! `kestrel`'s bit for bit.

use kestrel_tests::*;

/// `key=value` of a tracing log line.
fn field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    line.split_whitespace().find_map(|w| w.strip_prefix(key).and_then(|v| v.strip_prefix('=')))
}

#[test]
fn units_take_about_the_target_time_whatever_the_scene_and_the_image_is_unchanged() {
    const TARGET: f64 = 0.3;
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("coord.log");
    let target = TARGET.to_string();
    let (_coord, url) =
        start_coordinator_at(&dir.path().join("coord"), "127.0.0.1:0", &["--target-unit-seconds", &target], Some(&log));
    let _workers: Vec<Proc> =
        (0..2).map(|i| start_worker(&url, &dir.path().join(format!("w{i}")), &format!("w{i}"))).collect();
    let ws = workspace();
    // Direct light in the Cornell box against volumetric paths through smoke and fog:
    // about ten times apart in cost per sample.
    let jobs: [(std::path::PathBuf, Vec<&str>); 2] = [
        (ws.join("data/scenes/cornell/cornell.xml"), vec!["-i", "direct", "-s", "512", "-D", "res=128"]),
        (ws.join("data/scenes/media/media.xml"), vec!["-s", "64", "-D", "resx=128", "-D", "resy=128"]),
    ];
    let mut sizes = Vec::new();
    for (i, (scene, args)) in jobs.iter().enumerate() {
        let out = dir.path().join(format!("farm{i}.exr"));
        let (ok, err) = finish_submit(spawn_submit(scene, &out, args, &url));
        assert!(ok, "submit {i}: {err}");
        let single = dir.path().join(format!("single{i}.exr"));
        run_ok(bin("kestrel").arg(scene).arg("-o").arg(&single).args(args));
        same_pixels(&out, &single).unwrap_or_else(|e| panic!("job {i}: {e}"));

        let text = std::fs::read_to_string(&log).unwrap();
        let job = format!("job-{}-", i + 1);
        let of_job = |l: &&str| field(l, "job").is_some_and(|j| j.starts_with(&job));
        let sized = text.lines().filter(of_job).find(|l| l.contains("rest of the job sized")).expect("sized");
        let per: u64 = field(sized, "spp_per_unit").unwrap().parse().unwrap();
        // Full units after the pilot: a 64 x 64 tile at `per` samples each.
        let times: Vec<f64> = text
            .lines()
            .filter(of_job)
            .filter(|l| l.contains("unit committed"))
            .filter(|l| field(l, "unit").unwrap().parse::<usize>().unwrap() >= 4)
            .filter(|l| field(l, "samples").unwrap().parse::<u64>().unwrap() == 4096 * per)
            .map(|l| field(l, "render_seconds").unwrap().parse().unwrap())
            .collect();
        assert!(times.len() >= 4, "job {i}: {times:?}\n{text}");
        let mut sorted = times.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        eprintln!("job {i}: {per} spp per unit, unit seconds {sorted:?}");
        assert!((0.5 * TARGET..=2.0 * TARGET).contains(&median), "job {i}: median {median} s: {sorted:?}");
        let near = times.iter().filter(|&&t| (0.33 * TARGET..=3.0 * TARGET).contains(&t)).count();
        assert!(near * 5 >= times.len() * 4, "job {i}: {sorted:?}");
        sizes.push(per);
    }
    // The cheap scene's units hold many times the samples of the costly one's.
    assert!(sizes[0] >= 4 * sizes[1], "{sizes:?}");
}
