//! Helpers for the multi-process tests: find the built binaries, start and stop them.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// The folder holding the workspace's binaries (target/release or target/debug).
/// `cargo test --workspace` builds them first; `cargo test -p kestrel-tests` alone runs
/// whatever was built last, so run the workspace (or `cargo build --workspace` first).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable");
    let dir = exe.parent().and_then(Path::parent).expect("target dir").to_path_buf();
    for b in ["kestrel", "kestrel-coord", "kestrel-worker"] {
        assert!(
            dir.join(b).exists(),
            "{} is missing: build the workspace first (cargo build --release --workspace)",
            dir.join(b).display()
        );
    }
    dir
}

/// The token every test farm uses.
pub const TOKEN: &str = "test-token-0123456789abcdef";

/// A binary, with the test farm's token in its environment.
pub fn bin(name: &str) -> Command {
    let mut c = Command::new(bin_dir().join(name));
    c.env("KESTREL_TOKEN", TOKEN);
    c
}

pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// A child process killed when dropped, so a failing test leaves nothing behind.
pub struct Proc(pub Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Start `kestrel-coord serve` on a port the OS picks; returns it and its URL.
pub fn start_coordinator(data_dir: &Path, extra: &[&str]) -> (Proc, String) {
    start_coordinator_at(data_dir, "127.0.0.1:0", extra, None)
}

/// `kestrel-coord --token-file DATA_DIR/token serve --listen LISTEN --data-dir DATA_DIR`,
/// the token file written first.
fn serve_command(data_dir: &Path, listen: &str) -> Command {
    std::fs::create_dir_all(data_dir).unwrap();
    let token_file = data_dir.join("token");
    std::fs::write(&token_file, TOKEN).unwrap();
    let mut c = bin("kestrel-coord");
    c.arg("--token-file").arg(&token_file).args(["serve", "--listen", listen, "--data-dir"]).arg(data_dir);
    c
}

/// Start `kestrel-coord serve` at `listen`, logging at info level to `log` if given.
pub fn start_coordinator_at(data_dir: &Path, listen: &str, extra: &[&str], log: Option<&Path>) -> (Proc, String) {
    let mut child = serve_command(data_dir, listen)
        .args(extra)
        .env("KESTREL_LOG", if log.is_some() { "info" } else { "warn" })
        .env("NO_COLOR", "1")
        .stdout(Stdio::piped())
        .stderr(match log {
            Some(p) => Stdio::from(std::fs::File::create(p).expect("log file")),
            None => Stdio::inherit(),
        })
        .spawn()
        .expect("start kestrel-coord");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).expect("coordinator address");
    let addr = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
        .to_string();
    (Proc(child), format!("http://{addr}"))
}

pub fn start_worker(url: &str, cache: &Path, name: &str) -> Proc {
    let child = bin("kestrel-worker")
        .args(["--coordinator", url, "--threads", "1", "--name", name, "--cache-dir"])
        .arg(cache)
        .env("KESTREL_LOG", "warn")
        .stdout(Stdio::null())
        .spawn()
        .expect("start kestrel-worker");
    Proc(child)
}

/// Start `kestrel-coord submit SCENE -o OUT ARGS... --coordinator URL` in the background,
/// its stderr kept for the failure message.
pub fn spawn_submit(scene: &Path, out: &Path, args: &[&str], url: &str) -> Proc {
    let child = bin("kestrel-coord")
        .arg("submit")
        .arg(scene)
        .arg("-o")
        .arg(out)
        .args(args)
        .args(["--coordinator", url])
        .env("KESTREL_LOG", "warn")
        .stderr(Stdio::piped())
        .spawn()
        .expect("start kestrel-coord submit");
    Proc(child)
}

/// Wait for a submit started by `spawn_submit`; returns (success, stderr).
pub fn finish_submit(mut p: Proc) -> (bool, String) {
    let status = p.0.wait().expect("wait for submit");
    let mut err = String::new();
    if let Some(e) = p.0.stderr.as_mut() {
        let _ = std::io::Read::read_to_string(e, &mut err);
    }
    (status.success(), err)
}

/// Run to completion; returns (success, stdout, stderr).
pub fn run(cmd: &mut Command) -> (bool, String, String) {
    let out = cmd.env("KESTREL_LOG", "warn").output().expect("run");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Run to completion, panicking with its stderr on failure.
pub fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.env("KESTREL_LOG", "warn").output().expect("run");
    assert!(out.status.success(), "{:?} failed:\n{}", cmd, String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Two EXR files hold the same pixels, bit for bit.
pub fn same_pixels(a: &Path, b: &Path) -> Result<(), String> {
    let x = kestrel_core::imageio::read_exr(a).map_err(|e| e.to_string())?;
    let y = kestrel_core::imageio::read_exr(b).map_err(|e| e.to_string())?;
    if (x.width, x.height) != (y.width, y.height) {
        return Err(format!("sizes differ: {}x{} vs {}x{}", x.width, x.height, y.width, y.height));
    }
    let diff = x.data.iter().zip(&y.data).filter(|(p, q)| (0..3).any(|c| p[c].to_bits() != q[c].to_bits())).count();
    if diff > 0 {
        return Err(format!("{diff} pixels differ"));
    }
    // The alpha channel too, bit for bit, where either image has one.
    match (&x.alpha, &y.alpha) {
        (None, None) => Ok(()),
        (Some(p), Some(q)) => match p.iter().zip(q).filter(|(a, b)| a.to_bits() != b.to_bits()).count() {
            0 => Ok(()),
            n => Err(format!("{n} alpha values differ")),
        },
        _ => Err("one image has an alpha channel, the other none".into()),
    }
}

/// Start `kestrel-coord serve --http 127.0.0.1:0 EXTRA...`: returns it, its gRPC URL and
/// the dashboard address it printed (with the token).
pub fn start_coordinator_with_dashboard(data_dir: &Path, extra: &[&str]) -> (Proc, String, String) {
    let mut child = serve_command(data_dir, "127.0.0.1:0")
        .args(["--http", "127.0.0.1:0"])
        .args(extra)
        .env("KESTREL_LOG", "warn")
        .stdout(Stdio::piped())
        .spawn()
        .expect("start kestrel-coord");
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).expect("coordinator address");
    let grpc = format!("http://{}", line.trim().strip_prefix("listening on ").expect("listening on ..."));
    line.clear();
    out.read_line(&mut line).expect("dashboard address");
    let dashboard = line.trim().strip_prefix("dashboard at ").expect("dashboard at ...").to_string();
    // Keep reading stdout so that the coordinator never writes to a closed pipe.
    std::thread::spawn(move || std::io::copy(&mut out, &mut std::io::sink()));
    (Proc(child), grpc, dashboard)
}

/// A plain HTTP/1.1 GET of `path` at `base` (`http://host:port`) with extra header lines;
/// returns (status code, body as text).
pub fn http_get(base: &str, path: &str, headers: &[&str]) -> (u16, String) {
    let (code, _, body) = http_get_raw(base, path, headers);
    (code, String::from_utf8_lossy(&body).into_owned())
}

/// [`http_get`] with the response's header lines and its body's bytes.
pub fn http_get_raw(base: &str, path: &str, headers: &[&str]) -> (u16, String, Vec<u8>) {
    try_http_get(base, path, headers).expect("connect")
}

/// [`http_get_raw`], or None when nothing listens there yet (for polling a server
/// that is starting).
pub fn try_http_get(base: &str, path: &str, headers: &[&str]) -> Option<(u16, String, Vec<u8>)> {
    use std::io::{Read, Write};
    let host = base.strip_prefix("http://").expect("an http:// address").trim_end_matches('/');
    let mut s = std::net::TcpStream::connect(host).ok()?;
    let mut req = format!("GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n");
    for h in headers {
        req.push_str(h);
        req.push_str("\r\n");
    }
    req.push_str("\r\n");
    s.write_all(req.as_bytes()).ok()?;
    let mut resp = Vec::new();
    // A server that drops the connection (a TLS port, say) gives what came before.
    let _ = s.read_to_end(&mut resp);
    let split = resp.windows(4).position(|w| w == b"\r\n\r\n").map_or(resp.len(), |i| i + 4);
    let head = String::from_utf8_lossy(&resp[..split]).into_owned();
    let code = head.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let mut body = resp[split..].to_vec();
    if head.to_ascii_lowercase().contains("transfer-encoding: chunked") {
        let (mut out, mut rest) = (Vec::new(), &body[..]);
        while let Some(eol) = rest.windows(2).position(|w| w == b"\r\n") {
            let n = usize::from_str_radix(String::from_utf8_lossy(&rest[..eol]).trim(), 16).unwrap_or(0);
            if n == 0 || rest.len() < eol + 2 + n {
                break;
            }
            out.extend_from_slice(&rest[eol + 2..eol + 2 + n]);
            rest = &rest[(eol + 4 + n).min(rest.len())..];
        }
        body = out;
    }
    Some((code, head, body))
}
