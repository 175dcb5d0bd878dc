//! `kestrel-coord serve --http ADDR`: the dashboard and `/metrics`, over HTTP (HTTPS
//! when the coordinator has a TLS certificate). Like the gRPC layer it only converts:
//! what it shows comes from the application layer ([`Farm`]).
//!
//! Every page and endpoint needs the farm's token: `Authorization: Bearer TOKEN` (as
//! Prometheus sends it), or a session cookie. Opening the URL the coordinator prints,
//! `/?token=TOKEN`, exchanges the token for an HttpOnly, SameSite=Strict cookie and
//! redirects to `/`, so the token leaves the address bar.
//!
//! Connections are bounded in number, and in the time their request headers may take.

mod auth;
mod dashboard;
pub mod metrics;

use crate::app::Farm;
use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use kestrel_proto::auth::Token;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

/// Connections served at once; more wait in the kernel's backlog.
const MAX_CONNECTIONS: usize = 256;
/// A client gets this long to send its request headers, and to finish a TLS handshake.
const HEADER_TIMEOUT: Duration = Duration::from_secs(10);

pub(crate) struct Http {
    farm: Arc<Farm>,
    token: Token,
    sessions: auth::Sessions,
    /// Cookies are marked Secure when served over TLS.
    tls: bool,
    previews: dashboard::Previews,
}

/// Bind `addr` and serve the dashboard and `/metrics`; `tls` is (certificate, key) PEM.
/// Returns the bound address (port 0 picks one).
pub async fn serve(
    addr: SocketAddr,
    farm: Arc<Farm>,
    token: Token,
    tls: Option<(Vec<u8>, Vec<u8>)>,
) -> std::io::Result<SocketAddr> {
    let acceptor = tls.as_ref().map(|(c, k)| acceptor(c, k)).transpose()?;
    let listener = tokio::net::TcpListener::bind(addr).await?;
    let bound = listener.local_addr()?;
    farm.keep_previews();
    let state = Arc::new(Http {
        farm,
        token,
        sessions: auth::Sessions::default(),
        tls: acceptor.is_some(),
        previews: dashboard::Previews::default(),
    });
    let app = router(state);
    let slots = Arc::new(tokio::sync::Semaphore::new(MAX_CONNECTIONS));
    tokio::spawn(async move {
        loop {
            let Ok(slot) = slots.clone().acquire_owned().await else { return };
            let Ok((stream, _)) = listener.accept().await else { continue };
            let _ = stream.set_nodelay(true);
            let (app, acceptor) = (app.clone(), acceptor.clone());
            tokio::spawn(async move {
                let _slot = slot;
                match acceptor {
                    Some(a) => match tokio::time::timeout(HEADER_TIMEOUT, a.accept(stream)).await {
                        Ok(Ok(s)) => serve_connection(s, app).await,
                        _ => tracing::debug!("TLS handshake failed or timed out"),
                    },
                    None => serve_connection(stream, app).await,
                }
            });
        }
    });
    Ok(bound)
}

async fn serve_connection<S>(stream: S, app: Router)
where
    S: tokio::io::AsyncRead + tokio::io::AsyncWrite + Unpin + Send + 'static,
{
    let service = hyper_util::service::TowerToHyperService::new(app);
    let mut builder = hyper_util::server::conn::auto::Builder::new(hyper_util::rt::TokioExecutor::new());
    builder.http1().timer(hyper_util::rt::TokioTimer::new()).header_read_timeout(HEADER_TIMEOUT);
    let _ = builder.serve_connection_with_upgrades(hyper_util::rt::TokioIo::new(stream), service).await;
}

fn acceptor(cert: &[u8], key: &[u8]) -> std::io::Result<tokio_rustls::TlsAcceptor> {
    use rustls_pki_types::pem::PemObject;
    use rustls_pki_types::{CertificateDer, PrivateKeyDer};
    let bad = |what: &str, e: &dyn std::fmt::Display| std::io::Error::other(format!("--http TLS {what}: {e}"));
    let certs: Vec<CertificateDer<'static>> =
        CertificateDer::pem_slice_iter(cert).collect::<Result<_, _>>().map_err(|e| bad("certificate", &e))?;
    let key = PrivateKeyDer::from_pem_slice(key).map_err(|e| bad("key", &e))?;
    // ring, as the gRPC port's TLS (tonic's tls-ring) uses: one provider in the binary.
    #[allow(deprecated)]
    let provider = tokio_rustls::rustls::crypto::ring::default_provider();
    let config = tokio_rustls::rustls::ServerConfig::builder_with_provider(Arc::new(provider))
        .with_safe_default_protocol_versions()
        .map_err(|e| bad("protocols", &e))?
        .with_no_client_auth()
        .with_single_cert(certs, key)
        .map_err(|e| bad("certificate", &e))?;
    Ok(tokio_rustls::TlsAcceptor::from(Arc::new(config)))
}

fn router(state: Arc<Http>) -> Router {
    Router::new()
        .route("/metrics", get(metrics_text))
        .merge(dashboard::routes())
        .layer(axum::middleware::from_fn_with_state(state.clone(), auth::require))
        .with_state(state)
}

async fn metrics_text(State(http): State<Arc<Http>>) -> Response {
    let farm = http.farm.clone();
    // The state's lock may be held by a commit's bookkeeping: not on the runtime's threads.
    match tokio::task::spawn_blocking(move || metrics::encode(&farm.metrics())).await {
        Ok(text) => ([(header::CONTENT_TYPE, "text/plain; version=0.0.4")], text).into_response(),
        Err(e) => (StatusCode::INTERNAL_SERVER_ERROR, e.to_string()).into_response(),
    }
}

/// The address an operator opens: it signs the browser in (see the module's doc). A
/// coordinator serving on every interface (0.0.0.0, ::) is named by its host name.
pub fn dashboard_url(addr: SocketAddr, tls: bool, token: &Token) -> String {
    let scheme = if tls { "https" } else { "http" };
    let host = if addr.ip().is_unspecified() {
        let name = std::fs::read_to_string("/proc/sys/kernel/hostname").ok().or_else(|| std::env::var("HOSTNAME").ok());
        format!("{}:{}", name.as_deref().map(str::trim).filter(|n| !n.is_empty()).unwrap_or("localhost"), addr.port())
    } else {
        addr.to_string()
    };
    format!("{scheme}://{host}/?token={}", auth::percent_encode(token.as_str()))
}

/// A plain-text response.
fn text(code: StatusCode, body: impl Into<String>) -> Response {
    Response::builder()
        .status(code)
        .header(header::CONTENT_TYPE, "text/plain; charset=utf-8")
        .body(Body::from(body.into()))
        .expect("a valid response")
}

/// The request's `token` query parameter, as sent (percent-encoded).
fn query_token(req: &Request) -> Option<String> {
    let q = req.uri().query()?;
    q.split('&').find_map(|kv| kv.strip_prefix("token=")).map(|t| t.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_printed_address_names_a_host_one_can_open() {
        let token = Token::new("0123456789abcdef+/=").unwrap();
        let local = dashboard_url("127.0.0.1:8443".parse().unwrap(), false, &token);
        assert_eq!(local, "http://127.0.0.1:8443/?token=0123456789abcdef%2B%2F%3D");
        let any = dashboard_url("0.0.0.0:8443".parse().unwrap(), true, &token);
        assert!(any.starts_with("https://") && !any.contains("0.0.0.0") && any.contains(":8443/?token="), "{any}");
    }
}
