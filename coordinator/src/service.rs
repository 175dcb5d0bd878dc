//! The gRPC face of the coordinator: converts messages to and from the domain types,
//! streams payloads, and calls the application layer (`app.rs`) on blocking threads.
//! No job logic lives here.

use crate::app::Farm;
use crate::convert;
use crate::state::Reject;
use futures::StreamExt;
use kestrel_proto::v1::farm_server::Farm as FarmRpc;
use kestrel_proto::v1::{self, *};
use kestrel_proto::{CHUNK_BYTES, PROTOCOL_VERSION};
use std::pin::Pin;
use std::sync::Arc;
use tonic::{Request, Response, Status, Streaming};

pub use crate::app::Limits;

pub type ByteStream<T> = Pin<Box<dyn futures::Stream<Item = Result<T, Status>> + Send>>;

#[derive(Clone)]
pub struct FarmService {
    pub farm: Arc<Farm>,
    /// Turns for submissions uploading files (`Limits::max_uploads`).
    uploads: Arc<tokio::sync::Semaphore>,
}

/// How long a submission waits for an upload turn.
const UPLOAD_WAIT: std::time::Duration = std::time::Duration::from_secs(60);

/// How long a `lease` call waits for work before answering "nothing now".
const LEASE_WAIT: std::time::Duration = std::time::Duration::from_secs(1);

fn reject(r: Reject) -> Status {
    match r {
        Reject::UnknownWorker(_) | Reject::UnknownJob(_) => Status::not_found(r.to_string()),
        Reject::StaleLease(_) => Status::failed_precondition(r.to_string()),
        Reject::Invalid(_) | Reject::BadJob(_) => Status::invalid_argument(r.to_string()),
        Reject::Storage(_) => Status::internal(r.to_string()),
    }
}

async fn blocking<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> Result<T, Status> {
    tokio::task::spawn_blocking(f).await.map_err(|e| Status::internal(format!("background task: {e}")))
}

impl FarmService {
    /// Open the durable state in `data_dir` and restore every job it holds.
    pub async fn open(
        config: crate::state::FarmConfig,
        data_dir: &std::path::Path,
        limits: Limits,
    ) -> Result<Self, String> {
        let dir = data_dir.to_path_buf();
        let uploads = Arc::new(tokio::sync::Semaphore::new(limits.max_uploads.max(1)));
        let farm = blocking(move || Farm::open(config, &dir, limits, Arc::new(crate::clock::SystemClock)))
            .await
            .map_err(|e| e.to_string())??;
        Ok(FarmService { farm, uploads })
    }

    /// Re-queue expired leases and end budgeted rounds, ten times a second, until the
    /// process ends.
    pub fn spawn_expiry(&self) {
        let farm = self.farm.clone();
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(std::time::Duration::from_millis(100));
            loop {
                tick.tick().await;
                let f = farm.clone();
                let _ = blocking(move || f.tick()).await;
            }
        });
    }
}

/// A file as a stream of chunks of at most `CHUNK_BYTES`, read as they are sent.
fn chunks_of(file: tokio::fs::File) -> impl futures::Stream<Item = Result<Vec<u8>, Status>> + Send {
    futures::stream::unfold(Some(file), |file| async move {
        use tokio::io::AsyncReadExt;
        let mut file = file?;
        let mut buf = vec![0u8; CHUNK_BYTES];
        let mut filled = 0;
        while filled < buf.len() {
            match file.read(&mut buf[filled..]).await {
                Ok(0) => break,
                Ok(n) => filled += n,
                Err(e) => return Some((Err(Status::internal(e.to_string())), None)),
            }
        }
        if filled == 0 {
            return None;
        }
        buf.truncate(filled);
        Some((Ok(buf), Some(file)))
    })
}

#[tonic::async_trait]
impl FarmRpc for FarmService {
    async fn submit(&self, req: Request<Streaming<SubmitRequest>>) -> Result<Response<SubmitResponse>, Status> {
        let mut stream = req.into_inner();
        let Some(first) = stream.next().await.transpose()? else {
            return Err(Status::invalid_argument("empty submission"));
        };
        let Some(submit_request::Part::Header(header)) = first.part else {
            return Err(Status::invalid_argument("a submission starts with its header"));
        };
        let (spec, files) = convert::submit_header(&header).map_err(Status::invalid_argument)?;
        let _turn = tokio::time::timeout(UPLOAD_WAIT, self.uploads.clone().acquire_owned())
            .await
            .map_err(|_| Status::resource_exhausted("too many submissions uploading at once; try again later"))?
            .map_err(|e| Status::internal(e.to_string()))?;
        let (farm, list) = (self.farm.clone(), files.clone());
        let mut upload = blocking(move || farm.begin_upload(&list)).await?.map_err(|e| match e {
            crate::bundle::BundleError::TooLarge(m) => Status::resource_exhausted(m),
            crate::bundle::BundleError::Invalid(m) => Status::invalid_argument(m),
        })?;
        while let Some(msg) = stream.next().await.transpose()? {
            let Some(submit_request::Part::Chunk(c)) = msg.part else {
                return Err(Status::invalid_argument("only file chunks may follow the header"));
            };
            // Written and hashed off the async threads.
            upload = blocking(move || upload.chunk(&c.sha256, &c.data).map(|()| upload))
                .await?
                .map_err(|e| Status::invalid_argument(e.to_string()))?;
        }
        let farm = self.farm.clone();
        let (job_id, units) = blocking(move || farm.submit(spec, files, upload)).await?.map_err(reject)?;
        Ok(Response::new(SubmitResponse { job_id, units }))
    }

    async fn status(&self, req: Request<StatusRequest>) -> Result<Response<StatusResponse>, Status> {
        let r = req.into_inner();
        let (id, wait) = (r.job_id, r.wait_seconds);
        if !wait.is_finite() || wait < 0.0 {
            return Err(Status::invalid_argument(format!("wait_seconds {wait} is not a duration")));
        }
        let deadline = tokio::time::Instant::now() + std::time::Duration::from_secs_f64(wait.min(10.0));
        loop {
            let ended = self.farm.job_ended.notified();
            tokio::pin!(ended);
            ended.as_mut().enable();
            if id.is_empty() {
                let q = crate::model::JobQuery {
                    state: (!r.state.is_empty()).then(|| r.state.clone()),
                    offset: r.offset,
                    limit: r.limit.min(crate::model::JobQuery::MAX_LIMIT),
                };
                return Ok(Response::new(self.farm.status_of(&q).map_err(reject)?.into()));
            }
            let settled = wait == 0.0 || self.farm.job_state(&id).map_err(reject)?.is_final();
            if settled || tokio::time::timeout_at(deadline, ended).await.is_err() {
                return Ok(Response::new(self.farm.status(&id).map_err(reject)?.into()));
            }
        }
    }

    type ResultStream = ByteStream<ResultResponse>;

    async fn result(&self, req: Request<ResultRequest>) -> Result<Response<Self::ResultStream>, Status> {
        let id = req.into_inner().job_id;
        let path = self.farm.result_path(&id).map_err(|e| match e {
            Reject::BadJob(m) => Status::failed_precondition(m),
            e => reject(e),
        })?;
        // Streamed from the file a chunk at a time: an image may be larger than memory allows.
        let file = tokio::fs::File::open(path).await.map_err(|e| Status::internal(e.to_string()))?;
        let stream = chunks_of(file).map(|c| c.map(|data| ResultResponse { data }));
        Ok(Response::new(Box::pin(stream)))
    }

    async fn cancel(&self, req: Request<CancelRequest>) -> Result<Response<CancelResponse>, Status> {
        let id = req.into_inner().job_id;
        let farm = self.farm.clone();
        let cancelled = blocking(move || farm.cancel(&id)).await?.map_err(reject)?;
        Ok(Response::new(CancelResponse { cancelled }))
    }

    async fn delete(&self, req: Request<DeleteRequest>) -> Result<Response<DeleteResponse>, Status> {
        let id = req.into_inner().job_id;
        let farm = self.farm.clone();
        blocking(move || farm.delete(&id)).await?.map_err(reject)?;
        Ok(Response::new(DeleteResponse {}))
    }

    async fn register(&self, req: Request<RegisterRequest>) -> Result<Response<RegisterResponse>, Status> {
        let r = req.into_inner();
        if r.protocol_version != PROTOCOL_VERSION {
            return Err(Status::failed_precondition(format!(
                "protocol version {} is not this coordinator's {PROTOCOL_VERSION}: update the worker",
                r.protocol_version
            )));
        }
        let worker_id = self.farm.register(&r.name, r.threads);
        let heartbeat_seconds = self.farm.heartbeat_seconds();
        Ok(Response::new(RegisterResponse { worker_id, protocol_version: PROTOCOL_VERSION, heartbeat_seconds }))
    }

    /// Waits up to a second for work, so that idle workers start the moment a job
    /// arrives instead of polling.
    async fn lease(&self, req: Request<LeaseRequest>) -> Result<Response<LeaseResponse>, Status> {
        let w = req.into_inner().worker_id;
        let deadline = tokio::time::Instant::now() + LEASE_WAIT;
        loop {
            // Registered before looking, so that work arriving in between is not missed.
            let notified = self.farm.work.notified();
            tokio::pin!(notified);
            notified.as_mut().enable();
            let lease = self.farm.lease(&w).map_err(reject)?;
            if lease.is_some() || tokio::time::timeout_at(deadline, notified).await.is_err() {
                return Ok(Response::new(LeaseResponse { lease: lease.as_ref().map(Into::into) }));
            }
        }
    }

    type FetchFileStream = ByteStream<FetchFileResponse>;

    async fn fetch_file(&self, req: Request<FetchFileRequest>) -> Result<Response<Self::FetchFileStream>, Status> {
        let hash = req.into_inner().sha256;
        if !crate::store::is_hash(&hash) {
            return Err(Status::invalid_argument(format!("'{hash}' is not a sha256")));
        }
        // A chunk at a time: a scene's meshes may be gigabytes.
        let file = tokio::fs::File::open(self.farm.store().blob_path(&hash))
            .await
            .map_err(|_| Status::not_found(format!("no file {hash}")))?;
        Ok(Response::new(Box::pin(chunks_of(file).map(|c| c.map(|data| FetchFileResponse { data })))))
    }

    async fn complete(&self, req: Request<Streaming<CompleteRequest>>) -> Result<Response<CompleteResponse>, Status> {
        let refused = |e: Reject| {
            tracing::warn!(error = %e, "partial rejected");
            Ok(Response::new(CompleteResponse { accepted: false, reason: e.to_string() }))
        };
        let mut stream = req.into_inner();
        let Some(first) = stream.next().await.transpose()? else {
            return Err(Status::invalid_argument("empty result"));
        };
        let Some(complete_request::Part::Header(h)) = first.part else {
            return Err(Status::invalid_argument("a result starts with its header"));
        };
        let h = match convert::partial_meta(&h) {
            Ok(h) => h,
            Err(e) => return refused(Reject::Invalid(e)),
        };
        // Refuse before reading a payload that cannot be accepted.
        let farm = self.farm.clone();
        let meta = h.clone();
        if let Err(e) = blocking(move || farm.check_partial(&meta)).await? {
            return refused(e);
        }
        // Both sizes are checked against the unit: the sums' exactly, the statistics'
        // against what the unit's guide can hold.
        let total = (h.payload_bytes + h.guide_stats_bytes) as usize;
        let mut payload = Vec::with_capacity(total);
        while let Some(msg) = stream.next().await.transpose()? {
            let Some(complete_request::Part::Data(d)) = msg.part else {
                return Err(Status::invalid_argument("only data may follow the header"));
            };
            if payload.len() + d.len() > total {
                return Err(Status::invalid_argument("payload larger than its header says"));
            }
            payload.extend_from_slice(&d);
        }
        let farm = self.farm.clone();
        match blocking(move || farm.complete(&h, &payload)).await? {
            Ok(()) => Ok(Response::new(CompleteResponse { accepted: true, reason: String::new() })),
            Err(e) => refused(e),
        }
    }

    async fn fail(&self, req: Request<FailRequest>) -> Result<Response<FailResponse>, Status> {
        let r = req.into_inner();
        let farm = self.farm.clone();
        blocking(move || match r.released {
            true => farm.release(&r.worker_id, r.lease_id),
            false => farm.fail(&r.worker_id, r.lease_id, &r.error),
        })
        .await?;
        Ok(Response::new(FailResponse {}))
    }

    type AttachStream = ByteStream<AttachResponse>;

    async fn attach(&self, req: Request<AttachRequest>) -> Result<Response<Self::AttachStream>, Status> {
        let worker = req.into_inner().worker_id;
        if !self.farm.knows_worker(&worker) {
            return Err(Status::not_found(format!("unknown worker {worker}")));
        }
        let (tx, rx) = tokio::sync::mpsc::channel::<Result<AttachResponse, Status>>(1);
        let farm = self.farm.clone();
        tokio::spawn(async move {
            // A ping every 200 ms: when the worker's connection is gone the send fails.
            let mut tick = tokio::time::interval(std::time::Duration::from_millis(200));
            loop {
                tick.tick().await;
                if tx.send(Ok(AttachResponse {})).await.is_err() {
                    let n = farm.drop_worker(&worker);
                    tracing::warn!(worker = %worker, leases = n, "worker connection lost, its units re-queued");
                    break;
                }
            }
        });
        Ok(Response::new(Box::pin(tokio_stream::wrappers::ReceiverStream::new(rx))))
    }

    async fn heartbeat(&self, req: Request<HeartbeatRequest>) -> Result<Response<HeartbeatResponse>, Status> {
        let r = req.into_inner();
        let (revoked, drain) = self.farm.heartbeat(&r.worker_id, &r.lease_ids).map_err(reject)?;
        Ok(Response::new(HeartbeatResponse { revoked, drain }))
    }

    async fn drain(&self, req: Request<DrainRequest>) -> Result<Response<DrainResponse>, Status> {
        self.farm.drain(&req.into_inner().worker_id).map_err(reject)?;
        Ok(Response::new(DrainResponse {}))
    }
}

/// Bind and serve. Returns the bound address and the server task.
pub async fn serve(
    listen: std::net::SocketAddr,
    service: FarmService,
    token: kestrel_proto::auth::Token,
    tls: Option<(Vec<u8>, Vec<u8>)>,
) -> std::io::Result<(std::net::SocketAddr, tokio::task::JoinHandle<Result<(), tonic::transport::Error>>)> {
    let listener = tokio::net::TcpListener::bind(listen).await?;
    let addr = listener.local_addr()?;
    service.spawn_expiry();
    let server =
        v1::farm_server::FarmServer::new(service).max_decoding_message_size(8 << 20).max_encoding_message_size(8 << 20);
    let server = tonic::service::interceptor::InterceptedService::new(server, kestrel_proto::auth::CheckToken(token));
    // Without TCP_NODELAY the server's small HTTP/2 frames (window updates, responses)
    // wait out the peer's delayed ACK: 40 ms per uploaded partial.
    let incoming = tokio_stream::wrappers::TcpListenerStream::new(listener).map(|s| {
        if let Ok(s) = &s {
            let _ = s.set_nodelay(true);
        }
        s
    });
    let mut builder = tonic::transport::Server::builder()
        .initial_stream_window_size(Some(4 << 20))
        .initial_connection_window_size(Some(16 << 20));
    if let Some((cert, key)) = tls {
        let identity = tonic::transport::Identity::from_pem(cert, key);
        builder = builder
            .tls_config(tonic::transport::ServerTlsConfig::new().identity(identity))
            .map_err(|e| std::io::Error::other(format!("TLS: {e}")))?;
    }
    let task = tokio::spawn(builder.add_service(server).serve_with_incoming(incoming));
    Ok((addr, task))
}
