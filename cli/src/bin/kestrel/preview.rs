//! `kestrel scene.xml -o out.exr --preview ADDR`: the render runs through the farm's own
//! code in this process (a coordinator and one worker over loopback, as
//! `kestrel-coord submit --local`), so that the dashboard's job page can show it live at
//! ADDR. The image is the same, bit for bit, as without `--preview`.

use anyhow::Result;
use kestrel_coordinator::client::{self, SubmitOptions};
use kestrel_core::job::{JobOptions, Schedule};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Instant;

pub fn run(scene: PathBuf, output: PathBuf, threads: Option<usize>, job: JobOptions, at: SocketAddr) -> Result<()> {
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    runtime.block_on(async move {
        let (url, token, _farm, dashboard) = kestrel_cli::local::start_with(1, threads, Some(at)).await?;
        let opts = SubmitOptions { scene: scene.clone(), options: job, schedule: Schedule::default() };
        let prepared = tokio::task::spawn_blocking(move || client::prepare(&opts)).await??;
        let mut c = client::connect(&url, &token, None).await?;
        let t0 = Instant::now();
        let (job, _) = client::submit(&mut c, prepared).await?;
        let home = dashboard.expect("a dashboard was asked for");
        // The job's own page; signing in keeps the path and drops the token.
        let page = home.replacen("/?token=", &format!("/jobs/{job}?token="), 1);
        eprintln!("preview at {page}");
        let status = client::wait(&mut c, &job, |_| {}).await?;
        client::save_result(&mut c, &job, &output).await?;
        let secs = t0.elapsed().as_secs_f64();
        println!(
            "{}: {} samples in {secs:.2} s ({:.3} Msamples/s, with --preview) -> {}",
            scene.display(),
            status.samples_done,
            status.samples_done as f64 / secs / 1e6,
            output.display()
        );
        Ok(())
    })
}
