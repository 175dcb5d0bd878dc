//! The `kestrel` command line end to end. (Having an integration test also makes
//! `cargo test` build the binaries the multi-process tests start.)

use std::path::{Path, PathBuf};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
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
