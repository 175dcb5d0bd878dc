//! Client side of the farm: turning a scene into a job and a content-addressed bundle,
//! submitting it, following it, fetching the image. Used by `kestrel-coord` and tests.

use futures::StreamExt;
use kestrel_core::job::{JobOptions, Schedule};
use kestrel_proto::auth::Token;
use kestrel_proto::v1::*;
use kestrel_proto::FarmClient;
use kestrel_proto::{sha256_hex, CHUNK_BYTES};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A scene file, what the user asks of it, and how the farm should schedule it.
#[derive(Debug, Clone, Default)]
pub struct SubmitOptions {
    pub scene: PathBuf,
    pub options: JobOptions,
    pub schedule: Schedule,
}

#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error(transparent)]
    Scene(#[from] kestrel_core::Error),
    #[error(transparent)]
    Contract(#[from] kestrel_core::job::JobError),
    #[error("{0}")]
    Bundle(String),
    #[error("coordinator: {0}")]
    Rpc(String),
    #[error("job {0} {1}")]
    Job(String, String),
}

fn rpc(s: tonic::Status) -> ClientError {
    ClientError::Rpc(s.message().to_string())
}

/// A resolved job and the bundle of files it reads.
pub struct Prepared {
    pub spec: kestrel_core::job::JobSpec,
    pub files: Vec<(BundleFile, Vec<u8>)>,
}

/// Load the scene here (so errors surface at submit, with file:line) and collect every
/// file it read as a bundle, paths relative to the scene's folder.
pub fn prepare(o: &SubmitOptions) -> Result<Prepared, ClientError> {
    o.options.validate()?;
    let opts = o.options.load_options()?;
    let scene = kestrel_core::load_file(&o.scene, &opts)?;
    let scene_dir = o.scene.parent().map(Path::to_path_buf).unwrap_or_default();
    let root = std::fs::canonicalize(if scene_dir.as_os_str().is_empty() { Path::new(".") } else { &scene_dir })
        .map_err(|e| ClientError::Bundle(format!("{}: {e}", scene_dir.display())))?;
    let main_file =
        std::fs::canonicalize(&o.scene).map_err(|e| ClientError::Bundle(format!("{}: {e}", o.scene.display())))?;
    let mut files = Vec::new();
    let mut scene_path = String::new();
    for f in &scene.files {
        let abs = std::fs::canonicalize(f).map_err(|e| ClientError::Bundle(format!("{}: {e}", f.display())))?;
        let rel = abs.strip_prefix(&root).map_err(|_| {
            ClientError::Bundle(format!(
                "{} is outside the scene's folder {}: a farm job ships only that folder",
                f.display(),
                root.display()
            ))
        })?;
        let rel = rel
            .to_str()
            .ok_or_else(|| ClientError::Bundle(format!("{}: not a UTF-8 path", f.display())))?
            .replace('\\', "/");
        kestrel_proto::check_bundle_path(&rel).map_err(|e| ClientError::Bundle(e.to_string()))?;
        let bytes = std::fs::read(&abs).map_err(|e| ClientError::Bundle(format!("{}: {e}", f.display())))?;
        if abs == main_file {
            scene_path = rel.clone();
        }
        let bf = BundleFile { path: rel, sha256: sha256_hex(&bytes), size: bytes.len() as u64 };
        files.push((bf, bytes));
    }
    let spec = kestrel_core::job::JobSpec::resolve(&scene, scene_path, o.options.clone(), o.schedule.clone());
    spec.validate()?;
    Ok(Prepared { spec, files })
}

pub async fn connect(url: &str, token: &Token, tls_ca: Option<&[u8]>) -> Result<FarmClient, ClientError> {
    kestrel_proto::connect(url, token, tls_ca).await.map_err(|e| ClientError::Rpc(e.to_string()))
}

/// Send the job header, then every file in chunks. Returns the job id and unit count.
pub async fn submit(client: &mut FarmClient, p: Prepared) -> Result<(String, u32), ClientError> {
    let header = SubmitHeader { job: Some((&p.spec).into()), files: p.files.iter().map(|(f, _)| f.clone()).collect() };
    let mut msgs = vec![SubmitRequest { part: Some(submit_request::Part::Header(header)) }];
    for (f, bytes) in p.files {
        for c in bytes.chunks(CHUNK_BYTES) {
            msgs.push(SubmitRequest {
                part: Some(submit_request::Part::Chunk(FileChunk { sha256: f.sha256.clone(), data: c.to_vec() })),
            });
        }
    }
    let r = client.submit(futures::stream::iter(msgs)).await.map_err(rpc)?.into_inner();
    Ok((r.job_id, r.units))
}

pub async fn job_status(client: &mut FarmClient, job: &str) -> Result<JobStatus, ClientError> {
    let r =
        client.status(StatusRequest { job_id: job.to_string(), ..Default::default() }).await.map_err(rpc)?.into_inner();
    r.jobs.into_iter().next().ok_or_else(|| ClientError::Job(job.into(), "is unknown".into()))
}

/// Whether a failed call may succeed if repeated: anything but a definite refusal
/// (a coordinator that is restarting answers with connection errors of several codes).
fn transient(e: &tonic::Status) -> bool {
    use tonic::Code::*;
    !matches!(
        e.code(),
        NotFound | Unauthenticated | PermissionDenied | InvalidArgument | FailedPrecondition | ResourceExhausted
    )
}

/// Repeat an idempotent call while the coordinator is away, for up to two minutes.
async fn retrying<T, F, Fut>(mut call: F) -> Result<T, tonic::Status>
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = Result<T, tonic::Status>>,
{
    let start = std::time::Instant::now();
    loop {
        match call().await {
            Err(e) if transient(&e) && start.elapsed() < Duration::from_secs(120) => {
                tracing::debug!(error = %e.message(), "coordinator unavailable, retrying");
                tokio::time::sleep(Duration::from_millis(250)).await;
            }
            other => return other,
        }
    }
}

/// Poll until the job ends; `progress` sees every status on the way. A coordinator that
/// is away for a while (a restart) is waited for.
pub async fn wait(
    client: &mut FarmClient,
    job: &str,
    mut progress: impl FnMut(&JobStatus),
) -> Result<JobStatus, ClientError> {
    loop {
        let r = retrying(|| {
            let mut c = client.clone();
            let job_id = job.to_string();
            // Held by the coordinator until the job ends or half a second passes.
            async move { c.status(StatusRequest { job_id, wait_seconds: 0.5, ..Default::default() }).await }
        })
        .await
        .map_err(rpc)?;
        let s =
            r.into_inner().jobs.into_iter().next().ok_or_else(|| ClientError::Job(job.into(), "is unknown".into()))?;
        progress(&s);
        match s.state.as_str() {
            "done" => return Ok(s),
            "failed" => return Err(ClientError::Job(job.into(), format!("failed: {}", s.error))),
            "cancelled" => return Err(ClientError::Job(job.into(), "was cancelled".into())),
            _ => tokio::time::sleep(Duration::from_millis(10)).await,
        }
    }
}

pub async fn fetch_result(client: &mut FarmClient, job: &str) -> Result<Vec<u8>, ClientError> {
    retrying(|| {
        let mut c = client.clone();
        let job_id = job.to_string();
        async move {
            let mut stream = c.result(ResultRequest { job_id }).await?.into_inner();
            let mut out = Vec::new();
            while let Some(chunk) = stream.next().await {
                out.extend_from_slice(&chunk?.data);
            }
            Ok(out)
        }
    })
    .await
    .map_err(rpc)
}

/// Fetch a finished job's image into `out`: an `.exr` is streamed straight to disk (it
/// may be larger than memory), anything else is converted.
pub async fn save_result(client: &mut FarmClient, job: &str, out: &Path) -> Result<(), ClientError> {
    let is_exr = out.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if !is_exr {
        let bytes = fetch_result(client, job).await?;
        return write_output(&bytes, out);
    }
    let tmp = kestrel_core::imageio::temp_sibling(out);
    let io = |e: std::io::Error| ClientError::Bundle(format!("{}: {e}", out.display()));
    retrying(|| {
        let mut c = client.clone();
        let (job_id, tmp) = (job.to_string(), tmp.clone());
        async move {
            use tokio::io::AsyncWriteExt;
            let mut stream = c.result(ResultRequest { job_id }).await?.into_inner();
            let mut file = tokio::fs::File::create(&tmp).await.map_err(|e| tonic::Status::internal(e.to_string()))?;
            while let Some(chunk) = stream.next().await {
                file.write_all(&chunk?.data).await.map_err(|e| tonic::Status::internal(e.to_string()))?;
            }
            file.sync_all().await.map_err(|e| tonic::Status::internal(e.to_string()))?;
            Ok(())
        }
    })
    .await
    .map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        rpc(e)
    })?;
    std::fs::rename(&tmp, out).map_err(io)
}

/// Write a fetched EXR to `out`, converting to PNG when the name asks for it.
pub fn write_output(exr: &[u8], out: &Path) -> Result<(), ClientError> {
    let img = kestrel_core::imageio::decode(exr, Path::new("result.exr"), true)?;
    kestrel_core::imageio::write_image(out, &img)?;
    Ok(())
}
