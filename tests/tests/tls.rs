//! TLS: a coordinator serving a certificate signed by a CA of our own (made here with
//! rcgen); workers and clients that trust that CA render a job over https, and a
//! client that does not is refused.

use kestrel_tests::*;
use std::io::{BufRead, BufReader};
use std::process::Stdio;

#[test]
fn the_farm_runs_over_tls_and_refuses_untrusted_clients() {
    let dir = tempfile::tempdir().unwrap();
    let mut ca_params = rcgen::CertificateParams::new(Vec::<String>::new()).unwrap();
    ca_params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Unconstrained);
    let ca = rcgen::CertifiedIssuer::self_signed(ca_params, rcgen::KeyPair::generate().unwrap()).unwrap();
    let key = rcgen::KeyPair::generate().unwrap();
    let cert = rcgen::CertificateParams::new(vec!["localhost".to_string(), "127.0.0.1".to_string()])
        .unwrap()
        .signed_by(&key, &ca)
        .unwrap();
    let (ca_pem, cert_pem, key_pem) =
        (dir.path().join("ca.pem"), dir.path().join("cert.pem"), dir.path().join("key.pem"));
    std::fs::write(&ca_pem, ca.pem()).unwrap();
    std::fs::write(&cert_pem, cert.pem()).unwrap();
    std::fs::write(&key_pem, key.serialize_pem()).unwrap();

    let data = dir.path().join("coord");
    std::fs::create_dir_all(&data).unwrap();
    let mut child = bin("kestrel-coord")
        .args(["serve", "--listen", "127.0.0.1:0", "--data-dir"])
        .arg(&data)
        .arg("--tls-cert")
        .arg(&cert_pem)
        .arg("--tls-key")
        .arg(&key_pem)
        .args(["--http", "127.0.0.1:0"])
        .env("KESTREL_LOG", "warn")
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let (mut line, mut dashboard) = (String::new(), String::new());
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    stdout.read_line(&mut line).unwrap();
    stdout.read_line(&mut dashboard).unwrap();
    std::thread::spawn(move || std::io::copy(&mut stdout, &mut std::io::sink()));
    let _coord = Proc(child);
    let url = format!("https://{}", line.trim().strip_prefix("listening on ").unwrap());
    // The dashboard is served over HTTPS too, with the same certificate.
    let dashboard = dashboard.trim().strip_prefix("dashboard at ").unwrap();
    assert!(dashboard.starts_with("https://"), "{dashboard}");
    let host = dashboard.trim_start_matches("https://").split('/').next().unwrap().to_string();
    let metrics = https_get(&host, "/metrics", &format!("Authorization: Bearer {TOKEN}"), &ca.pem());
    assert!(metrics.starts_with("HTTP/1.1 200") && metrics.contains("kestrel_jobs{state=\"done\"}"), "{metrics}");
    let refused = https_get(&host, "/metrics", "X-Nothing: 1", &ca.pem());
    assert!(refused.starts_with("HTTP/1.1 401"), "{refused}");
    let (code, _) = http_get(&format!("http://{host}"), "/metrics", &[&format!("Authorization: Bearer {TOKEN}")]);
    assert_ne!(code, 200, "plain http must not reach the HTTPS dashboard");
    let _worker = Proc(
        bin("kestrel-worker")
            .args(["--coordinator", &url, "--threads", "1", "--tls-ca"])
            .arg(&ca_pem)
            .arg("--cache-dir")
            .arg(dir.path().join("w"))
            .env("KESTREL_LOG", "warn")
            .spawn()
            .unwrap(),
    );
    let scene = workspace().join("data/scenes/cornell/cornell.xml");
    let (out, reference) = (dir.path().join("tls.exr"), dir.path().join("single.exr"));
    run_ok(bin("kestrel-coord").arg("--tls-ca").arg(&ca_pem).arg("submit").arg(&scene).arg("-o").arg(&out).args([
        "-s",
        "4",
        "-D",
        "res=48",
        "--coordinator",
        &url,
    ]));
    run_ok(bin("kestrel").arg(&scene).arg("-o").arg(&reference).args(["-s", "4", "-D", "res=48"]));
    same_pixels(&out, &reference).unwrap();
    // Without the CA the server's certificate is not trusted; plain http is refused too.
    let (ok, _, err) = run(bin("kestrel-coord").args(["status", "--coordinator", &url]));
    assert!(!ok && err.contains("needs --tls-ca"), "{err}");
    let other = rcgen::CertifiedIssuer::self_signed(
        rcgen::CertificateParams::new(Vec::<String>::new()).unwrap(),
        rcgen::KeyPair::generate().unwrap(),
    )
    .unwrap();
    let other_pem = dir.path().join("other.pem");
    std::fs::write(&other_pem, other.pem()).unwrap();
    let (ok, _, err) =
        run(bin("kestrel-coord").arg("--tls-ca").arg(&other_pem).args(["status", "--coordinator", &url]));
    assert!(!ok && err.to_lowercase().contains("certificate"), "{err}");
    let (ok, _, _) = run(bin("kestrel-coord").args(["status", "--coordinator", &url.replace("https", "http")]));
    assert!(!ok, "plain http must not reach a TLS coordinator");
}

/// A GET over TLS to `host` (host:port) trusting only `ca_pem`; the whole response.
fn https_get(host: &str, path: &str, header: &str, ca_pem: &str) -> String {
    use rustls_pki_types::pem::PemObject;
    use std::io::{Read, Write};
    use tokio_rustls::rustls;
    let mut roots = rustls::RootCertStore::empty();
    for c in rustls_pki_types::CertificateDer::pem_slice_iter(ca_pem.as_bytes()) {
        roots.add(c.unwrap()).unwrap();
    }
    #[allow(deprecated)]
    let provider = rustls::crypto::ring::default_provider();
    let config = rustls::ClientConfig::builder_with_provider(std::sync::Arc::new(provider))
        .with_safe_default_protocol_versions()
        .unwrap()
        .with_root_certificates(roots)
        .with_no_client_auth();
    let name = rustls_pki_types::ServerName::try_from("localhost").unwrap();
    let conn = rustls::ClientConnection::new(std::sync::Arc::new(config), name).unwrap();
    let mut tls = rustls::StreamOwned::new(conn, std::net::TcpStream::connect(host).unwrap());
    write!(tls, "GET {path} HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n{header}\r\n\r\n").unwrap();
    let mut out = Vec::new();
    let _ = tls.read_to_end(&mut out);
    String::from_utf8_lossy(&out).into_owned()
}
