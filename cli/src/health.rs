//! `--health ADDR`: plain HTTP liveness and readiness for orchestrators (Kubernetes
//! probes, load balancers), kept apart from the token-protected gRPC port.
//!
//! - `GET /healthz`: 200 while the process runs (liveness).
//! - `GET /readyz`: 200 when it is ready for work (the coordinator serving; a worker
//!   registered and not draining), else 503 (readiness).
//!
//! Nothing else is answered (404), and nothing here reveals farm state or needs the
//! token. A request larger than 8 KiB, or slower than 5 s to arrive, is dropped.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use tokio::io::{AsyncReadExt, AsyncWriteExt};

/// Serve the probes on `addr`; returns the bound address (port 0 picks one).
pub async fn serve(addr: SocketAddr, ready: Arc<AtomicBool>) -> anyhow::Result<SocketAddr> {
    let listener = tokio::net::TcpListener::bind(addr).await?;
    let bound = listener.local_addr()?;
    tokio::spawn(async move {
        loop {
            let Ok((mut stream, _)) = listener.accept().await else { continue };
            let ready = ready.clone();
            tokio::spawn(async move {
                let mut buf = vec![0u8; 8192];
                let mut n = 0;
                let read = tokio::time::timeout(std::time::Duration::from_secs(5), async {
                    while n < buf.len() {
                        let k = stream.read(&mut buf[n..]).await?;
                        if k == 0 {
                            break;
                        }
                        n += k;
                        if buf[..n].windows(4).any(|w| w == b"\r\n\r\n") {
                            break;
                        }
                    }
                    std::io::Result::Ok(())
                })
                .await;
                if !matches!(read, Ok(Ok(()))) {
                    return;
                }
                let request = String::from_utf8_lossy(&buf[..n]);
                let path = request.lines().next().and_then(|l| l.split_whitespace().nth(1)).unwrap_or("");
                let (code, body) = match path {
                    "/healthz" => ("200 OK", "ok\n"),
                    "/readyz" if ready.load(Ordering::Relaxed) => ("200 OK", "ready\n"),
                    "/readyz" => ("503 Service Unavailable", "not ready\n"),
                    _ => ("404 Not Found", "not found\n"),
                };
                let response = format!(
                    "HTTP/1.1 {code}\r\nContent-Type: text/plain\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
                    body.len()
                );
                let _ = stream.write_all(response.as_bytes()).await;
                let _ = stream.shutdown().await;
            });
        }
    });
    Ok(bound)
}
