//! The `kestrel-coord` command line refuses bad input with clear messages. (Having an
//! integration test also makes `cargo test` build the binary the farm tests start.)

use std::process::Command;

fn coord() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kestrel-coord"))
}

#[test]
fn bad_arguments_are_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let out = coord()
        .args(["serve", "--listen", "127.0.0.1:0", "--lease-seconds", "0", "--data-dir"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("lease seconds 0 is not a number of seconds"));
    let out = coord()
        .args(["serve", "--listen", "127.0.0.1:0", "--lease-seconds", "inf", "--data-dir"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("lease seconds inf is not a number of seconds"));
    let out =
        coord().args(["status", "--coordinator", "http://127.0.0.1:9"]).env_remove("KESTREL_TOKEN").output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no token"));
    let out = coord().args(["submit", "scene.xml", "-o", "out.tiff"]).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("must end in .exr or .png"));
}
