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
    let token = kestrel_proto::auth::Token::random();
    let dir = tempfile::Builder::new().prefix("kestrel-local-").tempdir()?;
    let service = FarmService::open(FarmConfig::default(), &dir.path().join("coordinator"), Limits::default())
        .await
        .map_err(anyhow::Error::msg)?;
    let (addr, server) = serve("127.0.0.1:0".parse().unwrap(), service, token.clone(), None).await?;
    let url = format!("http://{addr}");
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let threads = (cores / workers).max(1);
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
    Ok((url, token, LocalFarm { _dir: dir, tasks }))
}
