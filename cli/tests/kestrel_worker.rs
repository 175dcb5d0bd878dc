//! `kestrel-worker` refuses to start without a token or with an unreachable coordinator,
//! saying which. (This test also makes `cargo test` build the binary.)

use std::process::Command;

#[test]
fn refuses_without_token_or_coordinator() {
    let out = Command::new(env!("CARGO_BIN_EXE_kestrel-worker")).env_remove("KESTREL_TOKEN").output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no token"), "{}", String::from_utf8_lossy(&out.stderr));
    let out = Command::new(env!("CARGO_BIN_EXE_kestrel-worker"))
        .args(["--coordinator", "http://127.0.0.1:9"])
        .env("KESTREL_TOKEN", "0123456789abcdef0123")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cannot reach the coordinator at http://127.0.0.1:9"), "{err}");
}
