//! `kestrel-coord serve | submit | status | result | cancel`

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use kestrel_coordinator::client::{self, SubmitOptions};
use kestrel_coordinator::service::{serve, FarmService, Limits};
use kestrel_coordinator::state::FarmConfig;
use kestrel_core::job::Schedule;
use std::io::IsTerminal;
use std::net::SocketAddr;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(name = "kestrel-coord", version, about = "The kestrel render farm coordinator and its client")]
struct Cli {
    /// File holding the farm's token (default: the KESTREL_TOKEN variable; `serve`
    /// without either creates DATA_DIR/token).
    #[arg(long, global = true)]
    token_file: Option<PathBuf>,
    /// PEM file of the CA that signed the coordinator's certificate (clients, https:// URLs).
    #[arg(long, global = true)]
    tls_ca: Option<PathBuf>,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Run the coordinator.
    Serve {
        /// Address to listen on (loopback by default; port 0 picks a free one).
        #[arg(long, default_value = "127.0.0.1:7878")]
        listen: SocketAddr,
        /// Where scene files and finished images are kept.
        #[arg(long, default_value = "kestrel-data")]
        data_dir: PathBuf,
        /// Seconds a lease lasts without a heartbeat.
        #[arg(long, default_value_t = 60.0)]
        lease_seconds: f64,
        /// Attempts per unit before its job fails.
        #[arg(long, default_value_t = 3)]
        max_attempts: u32,
        /// Largest scene bundle accepted, in bytes.
        #[arg(long, default_value_t = 4 << 30)]
        max_bundle_bytes: u64,
        /// Submissions uploading files at once (more wait for a turn).
        #[arg(long, default_value_t = 4)]
        max_uploads: usize,
        /// Delete finished jobs (and their images) this many hours after they end
        /// (default: keep them until `kestrel-coord delete`).
        #[arg(long)]
        retain_hours: Option<f64>,
        /// Largest width x height x spp a job may ask for.
        #[arg(long, default_value_t = 1 << 40)]
        max_samples: u64,
        /// Most work units one job may be planned into.
        #[arg(long, default_value_t = 1 << 22)]
        max_units: u64,
        /// Most coordinator memory one job may take (its units; an adaptive job's sums).
        #[arg(long, default_value_t = 8 << 30)]
        max_job_bytes: u64,
        /// Adaptive jobs whose sums would take more plan their rounds from their stored
        /// partials, band by band, instead of keeping the sums in memory.
        #[arg(long, default_value_t = 1 << 30)]
        max_adaptive_sums_bytes: u64,
        /// Serve TLS with this PEM certificate (needs --tls-key).
        #[arg(long, requires = "tls_key")]
        tls_cert: Option<PathBuf>,
        /// The PEM private key of --tls-cert.
        #[arg(long, requires = "tls_cert")]
        tls_key: Option<PathBuf>,
        /// Serve plain-HTTP liveness (/healthz) and readiness (/readyz) probes here.
        #[arg(long)]
        health: Option<SocketAddr>,
        /// Serve the dashboard and Prometheus /metrics here (HTTPS with --tls-cert); the
        /// address to open, with the token, is printed on stdout.
        #[arg(long, value_name = "ADDR")]
        http: Option<SocketAddr>,
        /// Size the units of jobs that set no unit size of their own so each takes about
        /// this many seconds, from the measured speed of the job's first units (the
        /// image is the same bit for bit).
        #[arg(long, value_name = "S")]
        target_unit_seconds: Option<f64>,
    },
    /// Submit a scene; with --wait, follow it and write the image.
    Submit(SubmitArgs),
    /// Jobs, workers and each worker's throughput.
    Status {
        job: Option<String>,
        /// Only jobs in this state (queued, running, finishing, done, failed, cancelled).
        #[arg(long)]
        state: Option<String>,
        /// Newest first: at most this many jobs ...
        #[arg(long, default_value_t = 100)]
        limit: u32,
        /// ... after skipping this many.
        #[arg(long, default_value_t = 0)]
        offset: u32,
        #[arg(long, default_value = "http://127.0.0.1:7878")]
        coordinator: String,
    },
    /// Fetch a finished job's image.
    Result {
        job: String,
        #[arg(short, long)]
        output: PathBuf,
        #[arg(long, default_value = "http://127.0.0.1:7878")]
        coordinator: String,
    },
    /// Cancel a job.
    Cancel {
        job: String,
        #[arg(long, default_value = "http://127.0.0.1:7878")]
        coordinator: String,
    },
    /// Delete a job: cancelled if it runs, then its records, partials and image, and the
    /// scene files no other job uses.
    Delete {
        job: String,
        #[arg(long, default_value = "http://127.0.0.1:7878")]
        coordinator: String,
    },
    /// Drain a worker: it returns the samples it has finished and stops (as on SIGTERM).
    Drain {
        worker: String,
        #[arg(long, default_value = "http://127.0.0.1:7878")]
        coordinator: String,
    },
}

#[derive(clap::Args, Debug)]
struct SubmitArgs {
    scene: PathBuf,
    /// Output image (.exr or .png), written when the job is done (implies --wait).
    #[arg(short, long)]
    output: Option<PathBuf>,
    #[command(flatten)]
    job: kestrel_cli::JobArgs,
    /// Tile edge in pixels (default 64).
    #[arg(long, default_value_t = 0)]
    tile: u32,
    /// Samples per pixel in one work unit (default 64, or sized by the coordinator's
    /// --target-unit-seconds).
    #[arg(long, default_value_t = 0, conflicts_with = "target_unit_seconds")]
    spp_per_unit: u32,
    /// Size this job's units so each takes about S seconds, from the measured speed of
    /// its first units.
    #[arg(long, value_name = "S")]
    target_unit_seconds: Option<f64>,
    /// Higher runs first; FIFO within a priority (negative values too: --priority -1).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    priority: i32,
    #[arg(long, default_value = "http://127.0.0.1:7878")]
    coordinator: String,
    /// Follow the job to the end.
    #[arg(long)]
    wait: bool,
    /// Run a coordinator and N workers in this process (over loopback gRPC) for this job.
    #[arg(long, value_name = "N")]
    local: Option<usize>,
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    kestrel_cli::init_logging("info");
    kestrel_cli::exit_code(run(Cli::parse()).await)
}

/// The token a client command sends.
fn client_token(file: Option<&std::path::Path>) -> Result<kestrel_proto::auth::Token> {
    kestrel_proto::auth::Token::from_env_or_file(file).map_err(anyhow::Error::msg)?.ok_or_else(|| {
        anyhow::anyhow!("no token: set KESTREL_TOKEN or pass --token-file (the coordinator's data dir has it)")
    })
}

/// A client of the coordinator at `url`, with the farm's token.
async fn farm(
    url: &str,
    token_file: Option<&std::path::Path>,
    tls_ca: Option<&[u8]>,
) -> Result<kestrel_proto::FarmClient> {
    Ok(client::connect(url, &client_token(token_file)?, tls_ca).await?)
}

/// The coordinator's token: given, or created once in the data dir (readable by its owner only).
async fn server_token(
    file: Option<&std::path::Path>,
    data_dir: &std::path::Path,
) -> Result<kestrel_proto::auth::Token> {
    if let Some(t) = kestrel_proto::auth::Token::from_env_or_file(file).map_err(anyhow::Error::msg)? {
        return Ok(t);
    }
    let path = data_dir.join("token");
    if let Ok(s) = tokio::fs::read_to_string(&path).await {
        return kestrel_proto::auth::Token::new(&s).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()));
    }
    let t = kestrel_proto::auth::Token::random();
    let tmp = data_dir.join(".token.tmp");
    tokio::fs::write(&tmp, t.as_str()).await?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tokio::fs::set_permissions(&tmp, std::fs::Permissions::from_mode(0o600)).await?;
    }
    tokio::fs::rename(&tmp, &path).await?;
    tracing::info!(path = %path.display(), "created the farm's token: give it to workers and clients (KESTREL_TOKEN or --token-file)");
    Ok(t)
}

async fn run(cli: Cli) -> Result<()> {
    let token_file = cli.token_file.clone();
    let tls_ca = match &cli.tls_ca {
        Some(p) => Some(std::fs::read(p).with_context(|| format!("--tls-ca {}", p.display()))?),
        None => None,
    };
    match cli.cmd {
        Cmd::Serve {
            listen,
            data_dir,
            lease_seconds,
            max_attempts,
            max_bundle_bytes,
            max_uploads,
            retain_hours,
            max_samples,
            max_units,
            max_job_bytes,
            max_adaptive_sums_bytes,
            tls_cert,
            tls_key,
            health,
            http,
            target_unit_seconds,
        } => {
            let retain_finished = match retain_hours {
                Some(h) if h.is_finite() && h > 0.0 && h < 1e6 => Some(std::time::Duration::from_secs_f64(h * 3600.0)),
                Some(h) => bail!("--retain-hours {h} is not a number of hours in (0, 10^6)"),
                None => None,
            };
            // Several heartbeats per lease, so one late heartbeat never costs a unit.
            let heartbeat_seconds = (lease_seconds / 4.0).min(2.0);
            let config = FarmConfig {
                lease_seconds,
                heartbeat_seconds,
                max_attempts,
                max_samples,
                max_units,
                max_job_bytes,
                max_adaptive_sums_bytes,
                target_unit_seconds,
                ..Default::default()
            };
            let service =
                FarmService::open(config, &data_dir, Limits { max_bundle_bytes, max_uploads, retain_finished })
                    .await
                    .map_err(anyhow::Error::msg)?;
            let token = server_token(token_file.as_deref(), &data_dir).await?;
            let tls = match (tls_cert, tls_key) {
                (Some(c), Some(k)) => Some((
                    std::fs::read(&c).with_context(|| format!("--tls-cert {}", c.display()))?,
                    std::fs::read(&k).with_context(|| format!("--tls-key {}", k.display()))?,
                )),
                _ => None,
            };
            let farm = service.farm.clone();
            let (addr, task) = serve(listen, service, token.clone(), tls.clone())
                .await
                .with_context(|| format!("listening on {listen}"))?;
            // The first line on stdout is the address, for scripts and tests.
            println!("listening on {addr}");
            if let Some(h) = http {
                let secure = tls.is_some();
                let bound = kestrel_coordinator::http::serve(h, farm, token.clone(), tls)
                    .await
                    .with_context(|| format!("--http {h}"))?;
                // Like Jupyter: the token signs the browser in, then leaves the address bar.
                println!("dashboard at {}", kestrel_coordinator::http::dashboard_url(bound, secure, &token));
                tracing::info!(%bound, "dashboard and /metrics serving");
            }
            if let Some(h) = health {
                let ready = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
                let bound = kestrel_cli::health::serve(h, ready).await.with_context(|| format!("--health {h}"))?;
                tracing::info!(%bound, "health probes serving");
            }
            tracing::info!(%addr, data_dir = %data_dir.display(), "coordinator serving");
            tokio::select! {
                r = task => { r??; }
                _ = tokio::signal::ctrl_c() => { tracing::info!("shutting down"); }
            }
            Ok(())
        }
        Cmd::Submit(a) => submit(a, token_file, tls_ca).await,
        Cmd::Status { job, state, limit, offset, coordinator } => {
            let mut c = farm(&coordinator, token_file.as_deref(), tls_ca.as_deref()).await?;
            let r = c
                .status(kestrel_proto::v1::StatusRequest {
                    job_id: job.unwrap_or_default(),
                    state: state.unwrap_or_default(),
                    limit,
                    offset,
                    ..Default::default()
                })
                .await
                .map_err(|s| anyhow::anyhow!("{}", s.message()))?
                .into_inner();
            println!(
                "{:<20} {:<10} {:>13} {:>14} {:>14} {:>9} {:>8}  scene",
                "job", "state", "units", "samples", "rendered", "priority", "time(s)"
            );
            for j in &r.jobs {
                // "rendered": samples of every partial received; above "samples" only if
                // some unit was rendered more than once (a lost lease, a retry).
                println!(
                    "{:<20} {:<10} {:>6}/{:<6} {:>14} {:>14} {:>9} {:>8.1}  {}{}",
                    j.job_id,
                    j.state,
                    j.units_done,
                    j.units_total,
                    j.samples_done,
                    j.samples_received,
                    j.priority,
                    j.elapsed_seconds,
                    j.scene_path,
                    if j.error.is_empty() { String::new() } else { format!("  ({})", j.error) }
                );
            }
            if (r.jobs.len() as u32) < r.jobs_total {
                println!("({} of {} jobs; see --limit and --offset)", r.jobs.len(), r.jobs_total);
            }
            println!(
                "\n{:<14} {:<20} {:>7} {:>7} {:>12} {:>10}  state",
                "worker", "name", "threads", "units", "samples/s", "heartbeat"
            );
            for w in &r.workers {
                println!(
                    "{:<14} {:<20} {:>7} {:>7} {:>12.0} {:>9.1}s  {}",
                    w.worker_id,
                    w.name,
                    w.threads,
                    w.units_done,
                    w.samples_per_second,
                    w.seconds_since_heartbeat,
                    w.state
                );
            }
            Ok(())
        }
        Cmd::Result { job, output, coordinator } => {
            let mut c = farm(&coordinator, token_file.as_deref(), tls_ca.as_deref()).await?;
            client::save_result(&mut c, &job, &output).await?;
            println!("{job} -> {}", output.display());
            Ok(())
        }
        Cmd::Cancel { job, coordinator } => {
            let mut c = farm(&coordinator, token_file.as_deref(), tls_ca.as_deref()).await?;
            let r = c
                .cancel(kestrel_proto::v1::CancelRequest { job_id: job.clone() })
                .await
                .map_err(|s| anyhow::anyhow!("{}", s.message()))?
                .into_inner();
            println!("{job}: {}", if r.cancelled { "cancelled" } else { "already finished" });
            Ok(())
        }
        Cmd::Delete { job, coordinator } => {
            let mut c = farm(&coordinator, token_file.as_deref(), tls_ca.as_deref()).await?;
            c.delete(kestrel_proto::v1::DeleteRequest { job_id: job.clone() })
                .await
                .map_err(|s| anyhow::anyhow!("{}", s.message()))?;
            println!("{job}: deleted");
            Ok(())
        }
        Cmd::Drain { worker, coordinator } => {
            let mut c = farm(&coordinator, token_file.as_deref(), tls_ca.as_deref()).await?;
            c.drain(kestrel_proto::v1::DrainRequest { worker_id: worker.clone() })
                .await
                .map_err(|s| anyhow::anyhow!("{}", s.message()))?;
            println!("{worker}: draining");
            Ok(())
        }
    }
}

async fn submit(a: SubmitArgs, token_file: Option<PathBuf>, tls_ca: Option<Vec<u8>>) -> Result<()> {
    let opts = SubmitOptions {
        scene: a.scene.clone(),
        options: a.job.options()?,
        schedule: Schedule {
            tile_size: a.tile,
            spp_per_unit: a.spp_per_unit,
            target_unit_seconds: a.target_unit_seconds,
            priority: a.priority,
            deadline_unix_ms: None,
        },
    };
    // Validate the output name before any work is done.
    if let Some(o) = &a.output {
        match o.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("exr") | Some("png") => {}
            _ => bail!("{}: output must end in .exr or .png", o.display()),
        }
    }
    let prepared = tokio::task::spawn_blocking(move || client::prepare(&opts)).await??;
    let mut _local = None;
    let (url, token, tls_ca) = match a.local {
        Some(n) => {
            let (url, token, guard) = kestrel_cli::local::start(n.max(1)).await?;
            _local = Some(guard);
            (url, token, None)
        }
        None => (a.coordinator.clone(), client_token(token_file.as_deref())?, tls_ca),
    };
    let mut c = client::connect(&url, &token, tls_ca.as_deref()).await?;
    let (job, units) = client::submit(&mut c, prepared).await?;
    eprintln!("submitted {job}: {units} units");
    if !(a.wait || a.output.is_some() || a.local.is_some()) {
        println!("{job}");
        return Ok(());
    }
    let bar = std::io::stderr().is_terminal().then(|| {
        let b = ProgressBar::new(units as u64);
        b.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} units  {msg}  eta {eta}").unwrap());
        b
    });
    let t0 = std::time::Instant::now();
    let status = client::wait(&mut c, &job, |s| {
        if let Some(b) = &bar {
            b.set_length(s.units_total as u64);
            b.set_position(s.units_done as u64);
            b.set_message(format!(
                "{:.2} Msamples/s",
                s.samples_done as f64 / t0.elapsed().as_secs_f64().max(1e-3) / 1e6
            ));
        }
    })
    .await?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let secs = t0.elapsed().as_secs_f64();
    if let Some(out) = &a.output {
        client::save_result(&mut c, &job, out).await?;
        // Adaptive jobs estimate their error; guided ones at a fixed spp only count rounds.
        let adaptive = match (status.rounds, status.estimated_error) {
            (0, _) => String::new(),
            (n, e) if e > 0.0 => format!(", {n} rounds, estimated relative error {e:.4}"),
            (n, _) => format!(", {n} rounds"),
        };
        println!(
            "{job}: {} units, {} samples in {secs:.2} s ({:.3} Msamples/s{adaptive}) -> {}",
            status.units_total,
            status.samples_done,
            status.samples_done as f64 / secs / 1e6,
            out.display()
        );
    } else {
        println!("{job}: done in {secs:.2} s");
    }
    Ok(())
}
