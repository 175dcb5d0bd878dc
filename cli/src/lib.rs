//! The kestrel command lines (`kestrel`, `kestrel-coord`, `kestrel-worker`) and what
//! they do the same way: logging to stderr, filtered by `KESTREL_LOG`, a one-line
//! `error: ...` with a failing exit code, `-D` parsing and the adaptive flags.

pub mod health;
pub mod local;

/// Log to stderr at `default` level unless `KESTREL_LOG` says otherwise.
/// Render threads when none are asked for: what this process is allowed to use, not
/// the host's core count. Slurm's `SLURM_CPUS_PER_TASK` first (an allocation Slurm
/// does not enforce with cgroups or affinity still says what the job was given), then
/// the standard library's count, which follows the affinity mask (`taskset`, Slurm's
/// task/affinity, Kubernetes' static CPU manager) and cgroup CPU quotas (Kubernetes
/// limits, Slurm's task/cgroup, Docker's `--cpus`).
pub fn default_threads() -> usize {
    let slurm = std::env::var("SLURM_CPUS_PER_TASK").ok().and_then(|v| v.trim().parse::<usize>().ok());
    match slurm {
        Some(n) if n > 0 => n,
        _ => std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
    }
}

pub fn init_logging(default: &str) {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_env("KESTREL_LOG").unwrap_or_else(|_| default.into()))
        .with_writer(std::io::stderr)
        .init();
}

/// The process's exit code for a run's result, printing the error chain on failure.
pub fn exit_code(result: anyhow::Result<()>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// `-D key=value` arguments as scene parameters.
pub fn parse_defines(defines: &[String]) -> anyhow::Result<Vec<(String, String)>> {
    defines
        .iter()
        .map(|d| match d.split_once('=') {
            Some(("", _)) => anyhow::bail!("-D {d}: empty key"),
            Some((k, v)) => Ok((k.to_string(), v.to_string())),
            None => anyhow::bail!("-D {d}: expected key=value"),
        })
        .collect()
}

/// The flags that make a render adaptive, shared by `kestrel` and `kestrel-coord submit`.
#[derive(clap::Args, Debug, Clone)]
pub struct AdaptiveArgs {
    /// Render until the estimated relative error of the image is at most E (0.1 means an
    /// estimated relMSE of 1e-2), giving more samples to the noisier 32-pixel tiles.
    #[arg(long, value_name = "E", conflicts_with = "spp")]
    pub target_error: Option<f64>,
    /// Stop starting new work this many seconds after rendering starts (on the farm:
    /// after the job is accepted).
    #[arg(long, value_name = "SECONDS", conflicts_with = "spp")]
    pub time_budget: Option<f64>,
    /// With --target-error or --time-budget: most samples per pixel any tile gets.
    #[arg(long, value_name = "N", default_value_t = kestrel_core::adaptive::DEFAULT_MAX_SPP)]
    pub max_spp: u64,
}

impl AdaptiveArgs {
    /// The adaptive controls, if the flags make the render adaptive.
    pub fn controls(&self) -> Option<kestrel_core::adaptive::Controls> {
        let c = kestrel_core::adaptive::Controls {
            target_error: self.target_error,
            time_budget: self.time_budget,
            max_spp: self.max_spp,
        };
        c.is_adaptive().then_some(c)
    }
}

/// What to render of a scene, shared by `kestrel` and `kestrel-coord submit`.
#[derive(clap::Args, Debug, Clone)]
pub struct JobArgs {
    /// Integrator: path, volpath, guided, direct or direct_bsdf (replaces the scene's).
    #[arg(short, long)]
    pub integrator: Option<String>,
    /// Samples per pixel (replaces the scene's sample_count).
    #[arg(short = 's', long = "spp")]
    pub spp: Option<u32>,
    /// Scene parameter, overriding a <default>: -D name=value (repeatable).
    #[arg(short = 'D', value_name = "KEY=VALUE")]
    pub defines: Vec<String>,
    /// Random seed (replaces the sampler's seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Sampler: independent or sobol (replaces the scene's).
    #[arg(long)]
    pub sampler: Option<String>,
    #[command(flatten)]
    pub adaptive: AdaptiveArgs,
}

impl JobArgs {
    /// The job options these flags ask for, checked.
    pub fn options(&self) -> anyhow::Result<kestrel_core::job::JobOptions> {
        let o = kestrel_core::job::JobOptions {
            defines: parse_defines(&self.defines)?,
            integrator: self.integrator.clone(),
            spp: self.spp,
            seed: self.seed,
            sampler: self.sampler.clone(),
            adaptive: self.adaptive.controls(),
        };
        o.validate()?;
        Ok(o)
    }
}
