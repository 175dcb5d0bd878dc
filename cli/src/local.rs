//! Single-process mode: a coordinator and N workers in this process, talking gRPC over
//! loopback, so that `--local` runs exactly the farm's code paths.

use kestrel_coordinator::service::{serve, FarmService, Limits};
use kestrel_coordinator::state::FarmConfig;
use kestrel_worker::{Worker, WorkerOptions};

/// Keeps the local farm's temporary folder and tasks alive; dropping it ends them.
pub struct LocalFarm {
    _dir: tempfile::TempDir,
    tasks: Vec<tokio::task::JoinHandle<()>>,
}

impl Drop for LocalFarm {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

/// Start it; returns the coordinator's URL and the token it expects.
pub async fn start(workers: usize) -> anyhow::Result<(String, kestrel_proto::auth::Token, LocalFarm)> {
    let (url, token, farm, _) = start_with(workers, None, None).await?;
    Ok((url, token, farm))
}

/// [`start`] with `threads` in all (default: the allocation's) and, with `dashboard`,
/// the dashboard served there; returns its address (with the token) too.
pub async fn start_with(
    workers: usize,
    threads: Option<usize>,
    dashboard: Option<std::net::SocketAddr>,
) -> anyhow::Result<(String, kestrel_proto::auth::Token, LocalFarm, Option<String>)> {
    let token = kestrel_proto::auth::Token::random();
    let dir = tempfile::Builder::new().prefix("kestrel-local-").tempdir()?;
    let service = FarmService::open(FarmConfig::default(), &dir.path().join("coordinator"), Limits::default())
        .await
        .map_err(anyhow::Error::msg)?;
    let farm = service.farm.clone();
    let (addr, server) = serve("127.0.0.1:0".parse().unwrap(), service, token.clone(), None).await?;
    let url = format!("http://{addr}");
    let dashboard = match dashboard {
        Some(at) => {
            let bound = kestrel_coordinator::http::serve(at, farm, token.clone(), None).await?;
            Some(kestrel_coordinator::http::dashboard_url(bound, false, &token))
        }
        None => None,
    };
    let threads = (threads.unwrap_or_else(crate::default_threads) / workers).max(1);
    let mut tasks = vec![tokio::spawn(async move {
        let _ = server.await;
    })];
    for i in 0..workers {
        let opts = WorkerOptions {
            coordinator: url.clone(),
            threads,
            name: format!("local-{i}"),
            cache_dir: dir.path().join(format!("worker-{i}")),
            token: token.clone(),
            tls_ca: None,
            max_units: None,
            cache_max_bytes: u64::MAX,
        };
        let w = Worker::register(opts).await?;
        tasks.push(tokio::spawn(async move {
            if let Err(e) = w.run().await {
                tracing::warn!(error = %e, "local worker stopped");
            }
        }));
    }
    Ok((url, token, LocalFarm { _dir: dir, tasks }, dashboard))
}
