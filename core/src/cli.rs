//! What every kestrel binary does the same way: logging to stderr, filtered by
//! `KESTREL_LOG`, and a one-line `error: ...` with a failing exit code.

/// Log to stderr at `default` level unless `KESTREL_LOG` says otherwise.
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
