//! `kestrel-worker --coordinator http://HOST:PORT [--threads N] [--name NAME]`

use anyhow::Result;
use clap::Parser;
use kestrel_worker::{Worker, WorkerOptions};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(name = "kestrel-worker", version, about = "Render work units for a kestrel coordinator")]
struct Args {
    /// The coordinator's URL.
    #[arg(long, default_value = "http://127.0.0.1:7878")]
    coordinator: String,
    /// Render threads (default: the CPUs this process may use: SLURM_CPUS_PER_TASK, else
    /// its affinity mask and cgroup quota).
    #[arg(long)]
    threads: Option<usize>,
    /// A name shown in `kestrel-coord status` (default: the host name and process id).
    #[arg(long)]
    name: Option<String>,
    /// Where fetched scene files are cached.
    #[arg(long)]
    cache_dir: Option<PathBuf>,
    /// Most bytes the cache keeps; files of jobs not in hand are evicted, least
    /// recently used first.
    #[arg(long, default_value_t = 10 << 30)]
    cache_max_bytes: u64,
    /// After SIGTERM, exit at the latest this many seconds later, even if the unit in
    /// hand could not be returned (it is then rendered again elsewhere).
    #[arg(long, default_value_t = 30.0)]
    drain_seconds: f64,
    /// File holding the farm's token (default: the KESTREL_TOKEN variable).
    #[arg(long)]
    token_file: Option<PathBuf>,
    /// PEM file of the CA that signed the coordinator's certificate (https:// URLs).
    #[arg(long)]
    tls_ca: Option<PathBuf>,
    /// Serve plain-HTTP liveness (/healthz) and readiness (/readyz: registered and not
    /// draining) probes here.
    #[arg(long)]
    health: Option<std::net::SocketAddr>,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    kestrel_cli::init_logging("info");
    kestrel_cli::exit_code(run(Args::parse()).await)
}

async fn run(args: Args) -> Result<()> {
    let threads = args.threads.unwrap_or_else(kestrel_cli::default_threads);
    let name = args.name.unwrap_or_else(|| {
        format!("{}-{}", std::env::var("HOSTNAME").unwrap_or_else(|_| "worker".into()), std::process::id())
    });
    let cache_dir =
        args.cache_dir.unwrap_or_else(|| std::env::temp_dir().join(format!("kestrel-worker-{}", std::process::id())));
    let token = kestrel_proto::auth::Token::from_env_or_file(args.token_file.as_deref())
        .map_err(anyhow::Error::msg)?
        .ok_or_else(|| {
        anyhow::anyhow!("no token: set KESTREL_TOKEN or pass --token-file (the coordinator's data dir has it)")
    })?;
    let tls_ca = match &args.tls_ca {
        Some(p) => Some(std::fs::read(p).map_err(|e| anyhow::anyhow!("--tls-ca {}: {e}", p.display()))?),
        None => None,
    };
    let opts = WorkerOptions {
        coordinator: args.coordinator,
        threads,
        name,
        cache_dir,
        token,
        tls_ca,
        max_units: None,
        cache_max_bytes: args.cache_max_bytes,
    };
    // Live from the start; ready once registered, and no longer while draining.
    let ready = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    if let Some(h) = args.health {
        let bound =
            kestrel_cli::health::serve(h, ready.clone()).await.map_err(|e| anyhow::anyhow!("--health {h}: {e}"))?;
        tracing::info!(%bound, "health probes serving");
    }
    let worker = Worker::register(opts).await?;
    ready.store(true, std::sync::atomic::Ordering::Relaxed);
    // SIGTERM (Slurm preemption, scancel, Kubernetes eviction, a spot reclaim) drains:
    // the unit in hand returns the samples it finished and the worker exits. A second
    // SIGTERM exits at once.
    if !(args.drain_seconds.is_finite() && args.drain_seconds > 0.0) {
        anyhow::bail!("--drain-seconds {} is not a positive number of seconds", args.drain_seconds);
    }
    let drain = worker.drain_handle();
    let grace = std::time::Duration::from_secs_f64(args.drain_seconds);
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
    let ready_on_term = ready.clone();
    tokio::spawn(async move {
        term.recv().await;
        tracing::info!("SIGTERM: draining (send it again to stop at once)");
        drain.store(true, std::sync::atomic::Ordering::Relaxed);
        ready_on_term.store(false, std::sync::atomic::Ordering::Relaxed);
        tokio::select! {
            _ = term.recv() => tracing::warn!("second SIGTERM: stopping now"),
            _ = tokio::time::sleep(grace) => tracing::warn!("drain deadline passed: stopping now"),
        }
        std::process::exit(143);
    });
    worker.run().await?;
    Ok(())
}
