//! The gRPC face of the coordinator: decodes messages, calls `FarmState`, encodes.
//! CPU work (merging partials, writing images) runs on rayon, never on tokio's threads.

use crate::state::{Advance, Committed, FarmConfig, FarmState, Reject};
use crate::store::Store;
use futures::StreamExt;
use kestrel_proto::v1::farm_server::Farm;
use kestrel_proto::v1::{self, *};
use kestrel_proto::{CHUNK_BYTES, PROTOCOL_VERSION};
use std::collections::HashMap;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::time::Instant;
use tonic::{Request, Response, Status, Streaming};

pub type ByteStream<T> = Pin<Box<dyn futures::Stream<Item = Result<T, Status>> + Send>>;

#[derive(Debug, Clone)]
pub struct Limits {
    /// Largest scene bundle accepted, in bytes.
    pub max_bundle_bytes: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { max_bundle_bytes: 4 << 30 }
    }
}

#[derive(Clone)]
pub struct FarmService {
    pub state: Arc<Mutex<FarmState>>,
    pub store: Store,
    pub limits: Limits,
    pub db: crate::db::Db,
    /// Woken whenever units may have become leasable, for workers waiting in `lease`.
    pub work: Arc<tokio::sync::Notify>,
    /// Woken whenever a job ends, for clients waiting in `status`.
    pub job_ended: Arc<tokio::sync::Notify>,
}

/// How long a `lease` call waits for work before answering "nothing now".
const LEASE_WAIT: std::time::Duration = std::time::Duration::from_secs(1);

fn reject(r: Reject) -> Status {
    match r {
        Reject::UnknownWorker(_) => Status::not_found(r.to_string()),
        Reject::StaleLease(_) => Status::failed_precondition(r.to_string()),
        Reject::Invalid(_) | Reject::BadJob(_) => Status::invalid_argument(r.to_string()),
    }
}

async fn blocking<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> Result<T, Status> {
    tokio::task::spawn_blocking(f).await.map_err(|e| Status::internal(format!("background task: {e}")))
}

impl FarmService {
    /// Open the durable state in `data_dir` and restore every job it holds.
    pub async fn open(config: FarmConfig, data_dir: &std::path::Path, limits: Limits) -> Result<Self, String> {
        let store = Store::open(data_dir).await.map_err(|e| format!("{}: {e}", data_dir.display()))?;
        let dir = data_dir.to_path_buf();
        let (db, state) = tokio::task::spawn_blocking(move || -> Result<_, String> {
            let db = crate::db::Db::open(&dir)?;
            let boot = db.next_boot()?;
            let mut state = FarmState::with_boot(config, boot);
            for j in db.load()? {
                let (db2, id) = (db.clone(), j.id.clone());
                let alpha = j.header.job.as_ref().is_some_and(|s| s.alpha);
                state.restore_job(
                    &j.id,
                    j.seq,
                    j.header,
                    &j.state,
                    &j.error,
                    &j.committed,
                    &j.rounds,
                    |u| db2.read_partial(&id, u),
                    |u, rect| db2.partial_is_whole(&id, u, rect, alpha),
                )?;
            }
            Ok((db, state))
        })
        .await
        .map_err(|e| e.to_string())??;
        let svc = FarmService {
            state: Arc::new(Mutex::new(state)),
            store,
            limits,
            db,
            work: Default::default(),
            job_ended: Default::default(),
        };
        let finishing = svc.state.lock().unwrap().finishing_jobs();
        for j in finishing {
            svc.finish_job(j);
        }
        let resumed = svc.state.lock().unwrap().resume_settled();
        for a in resumed {
            svc.handle_advance(a).await;
        }
        Ok(svc)
    }

    /// Carry out what a settled job needs: make its new round durable and open it for
    /// leasing, or write its image.
    async fn handle_advance(&self, advance: Advance) {
        match advance {
            Advance::Complete(job) => self.finish_job(job),
            Advance::Round { job, round, units } => {
                let (db, id) = (self.db.clone(), job.clone());
                let stored = blocking(move || db.insert_round(&id, round, &units))
                    .await
                    .map_err(|s| s.message().to_string())
                    .and_then(|r| r);
                match stored {
                    Ok(()) => {
                        self.state.lock().unwrap().activate(&job);
                        self.work.notify_waiters();
                    }
                    Err(e) => {
                        tracing::error!(job = %job, round, error = %e, "cannot record a round");
                        self.state.lock().unwrap().mark_done(&job, Err(format!("cannot record round {round}: {e}")));
                        self.job_ended.notify_waiters();
                        let db = self.db.clone();
                        let _ = blocking(move || db.set_state(&job, "failed", &e)).await;
                    }
                }
            }
        }
    }

    /// Record jobs that failed in the durable store.
    async fn persist_failures(&self) {
        let failed: Vec<(String, String)> = std::mem::take(&mut self.state.lock().unwrap().failed_jobs);
        if !failed.is_empty() {
            self.job_ended.notify_waiters();
        }
        for (job, error) in failed {
            let db = self.db.clone();
            if let Ok(Err(e)) = blocking(move || db.set_state(&job, "failed", &error)).await {
                tracing::error!(error = %e, "cannot record a failed job");
            }
        }
    }

    /// Re-queue expired leases once a second, until the process ends.
    /// Also ends the rounds of budgeted jobs whose deadline passed.
    pub fn spawn_expiry(&self) {
        let svc = self.clone();
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(std::time::Duration::from_millis(100));
            loop {
                tick.tick().await;
                let (expired, advances) = {
                    let mut st = svc.state.lock().unwrap();
                    (st.expire(Instant::now()), st.enforce_deadlines(crate::state::unix_ms()))
                };
                if expired > 0 {
                    svc.work.notify_waiters();
                }
                for a in advances {
                    svc.handle_advance(a).await;
                }
            }
        });
    }

    /// Develop a finished job's image and write it, on rayon: from the sums in memory
    /// for an adaptive job (which it then no longer holds), otherwise band by band from
    /// the stored partials.
    fn finish_job(&self, job_id: String) {
        let source = {
            let mut st = self.state.lock().unwrap();
            st.jobs.iter_mut().find(|j| j.id == job_id).map(|j| {
                let units: Vec<(u32, kestrel_core::film::Rect, kestrel_core::film::Rect)> = (0..j.units.len())
                    .filter(|&u| j.unit_state[u] == crate::state::UnitState::Done)
                    .map(|u| (u as u32, j.units[u].tile, FarmState::expected_block(j, u)))
                    .collect();
                // Taken, not copied: nothing reads a finishing job's sums again, and an
                // adaptive job's can be gigabytes.
                (j.accum.take(), units, j.spec.width, j.spec.height, j.spec.alpha)
            })
        };
        let Some((accum, units, width, height, alpha)) = source else { return };
        let path = self.store.result_path(&job_id);
        let state = self.state.clone();
        let db = self.db.clone();
        let ended = self.job_ended.clone();
        rayon::spawn(move || {
            let res = match accum {
                Some(block) => kestrel_core::imageio::write_exr(&path, &block.develop()).map_err(|e| e.to_string()),
                None => crate::develop::write_from_partials(&db, &job_id, width, height, &units, alpha, &path),
            };
            // The image is durable before the job is recorded as done, then partials go.
            let recorded = match &res {
                Ok(()) => db.set_state(&job_id, "done", ""),
                Err(e) => db.set_state(&job_id, "failed", e),
            };
            if let Err(e) = &recorded {
                tracing::error!(job = %job_id, error = %e, "cannot record the finished job");
            } else if res.is_ok() {
                db.drop_partials(&job_id);
            }
            state.lock().unwrap().mark_done(&job_id, res);
            ended.notify_waiters();
        });
    }
}

#[tonic::async_trait]
impl Farm for FarmService {
    async fn submit(&self, req: Request<Streaming<SubmitRequest>>) -> Result<Response<SubmitResponse>, Status> {
        let mut stream = req.into_inner();
        let Some(first) = stream.next().await.transpose()? else {
            return Err(Status::invalid_argument("empty submission"));
        };
        let Some(submit_request::Part::Header(header)) = first.part else {
            return Err(Status::invalid_argument("a submission starts with its header"));
        };
        let job = header.job.ok_or_else(|| Status::invalid_argument("the header has no job"))?;
        let mut total: u64 = 0;
        let mut wanted: HashMap<String, u64> = HashMap::new();
        for f in &header.files {
            kestrel_proto::check_bundle_path(&f.path).map_err(|e| Status::invalid_argument(e.to_string()))?;
            if !crate::store::is_hash(&f.sha256) {
                return Err(Status::invalid_argument(format!("{}: '{}' is not a sha256", f.path, f.sha256)));
            }
            total += f.size;
            if !self.store.has_blob(&f.sha256).await {
                wanted.insert(f.sha256.clone(), f.size);
            }
        }
        if total > self.limits.max_bundle_bytes {
            return Err(Status::resource_exhausted(format!(
                "the scene's files total {total} bytes, over the limit of {}",
                self.limits.max_bundle_bytes
            )));
        }
        let mut buffers: HashMap<String, Vec<u8>> = HashMap::new();
        while let Some(msg) = stream.next().await.transpose()? {
            let Some(submit_request::Part::Chunk(c)) = msg.part else {
                return Err(Status::invalid_argument("only file chunks may follow the header"));
            };
            let Some(&size) = wanted.get(&c.sha256) else { continue };
            let buf = buffers.entry(c.sha256.clone()).or_default();
            if buf.len() as u64 + c.data.len() as u64 > size {
                return Err(Status::invalid_argument(format!("file {} is larger than announced", c.sha256)));
            }
            buf.extend_from_slice(&c.data);
        }
        for (hash, size) in &wanted {
            let data = buffers.remove(hash).unwrap_or_default();
            if data.len() as u64 != *size {
                return Err(Status::invalid_argument(format!("file {hash}: {} of {size} bytes arrived", data.len())));
            }
            self.store.put_blob(hash, &data).await.map_err(Status::invalid_argument)?;
        }
        let files = header.files.clone();
        let (job_id, units) = self.state.lock().unwrap().submit(job, header.files, Instant::now()).map_err(reject)?;
        // Accepted means durable: the job is in the database before the client hears of
        // it, with the spec as the coordinator completed it (defaults, deadline).
        let (seq, stored) = {
            let st = self.state.lock().unwrap();
            let j = st.job(&job_id).expect("just submitted");
            (j.seq, SubmitHeader { job: Some(j.spec.clone()), files })
        };
        let (db, id) = (self.db.clone(), job_id.clone());
        if let Err(e) = blocking(move || db.insert_job(&id, seq, &stored)).await? {
            self.state.lock().unwrap().forget_job(&job_id);
            return Err(Status::internal(format!("cannot record the job: {e}")));
        }
        self.work.notify_waiters();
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
            let ended = self.job_ended.notified();
            tokio::pin!(ended);
            ended.as_mut().enable();
            {
                let st = self.state.lock().unwrap();
                if id.is_empty() {
                    return Ok(Response::new(st.status(&id, Instant::now())));
                }
                let job = st.job(&id).ok_or_else(|| Status::not_found(format!("no job {id}")))?;
                if job.state.is_final() || wait == 0.0 {
                    return Ok(Response::new(st.status(&id, Instant::now())));
                }
            }
            if tokio::time::timeout_at(deadline, ended).await.is_err() {
                return Ok(Response::new(self.state.lock().unwrap().status(&id, Instant::now())));
            }
        }
    }

    type ResultStream = ByteStream<ResultResponse>;

    async fn result(&self, req: Request<ResultRequest>) -> Result<Response<Self::ResultStream>, Status> {
        let id = req.into_inner().job_id;
        {
            let st = self.state.lock().unwrap();
            let job = st.job(&id).ok_or_else(|| Status::not_found(format!("no job {id}")))?;
            if job.state != crate::state::JobState::Done {
                return Err(Status::failed_precondition(format!("job {id} is {}", job.state.name())));
            }
        }
        // Streamed from the file a chunk at a time: an image may be larger than memory allows.
        let file =
            tokio::fs::File::open(self.store.result_path(&id)).await.map_err(|e| Status::internal(e.to_string()))?;
        let stream = futures::stream::unfold(Some(file), |file| async move {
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
            Some((Ok(ResultResponse { data: buf }), Some(file)))
        });
        Ok(Response::new(Box::pin(stream)))
    }

    async fn cancel(&self, req: Request<CancelRequest>) -> Result<Response<CancelResponse>, Status> {
        let id = req.into_inner().job_id;
        let cancelled = {
            let mut st = self.state.lock().unwrap();
            if st.job(&id).is_none() {
                return Err(Status::not_found(format!("no job {id}")));
            }
            st.cancel(&id)
        };
        if cancelled {
            self.job_ended.notify_waiters();
            let db = self.db.clone();
            blocking(move || db.set_state(&id, "cancelled", "")).await?.map_err(Status::internal)?;
        }
        Ok(Response::new(CancelResponse { cancelled }))
    }

    async fn register(&self, req: Request<RegisterRequest>) -> Result<Response<RegisterResponse>, Status> {
        let r = req.into_inner();
        if r.protocol_version != PROTOCOL_VERSION {
            return Err(Status::failed_precondition(format!(
                "protocol version {} is not this coordinator's {PROTOCOL_VERSION}: update the worker",
                r.protocol_version
            )));
        }
        let mut st = self.state.lock().unwrap();
        let id = st.register(&r.name, r.threads, Instant::now());
        // A new worker may take units that failed on every other one.
        self.work.notify_waiters();
        let heartbeat_seconds = st.config.heartbeat_seconds;
        Ok(Response::new(RegisterResponse { worker_id: id, protocol_version: PROTOCOL_VERSION, heartbeat_seconds }))
    }

    /// Waits up to a second for work, so that idle workers start the moment a job
    /// arrives instead of polling.
    async fn lease(&self, req: Request<LeaseRequest>) -> Result<Response<LeaseResponse>, Status> {
        let w = req.into_inner().worker_id;
        let deadline = tokio::time::Instant::now() + LEASE_WAIT;
        loop {
            // Registered before looking, so that work arriving in between is not missed.
            let notified = self.work.notified();
            tokio::pin!(notified);
            notified.as_mut().enable();
            let lease = self.state.lock().unwrap().lease(&w, Instant::now()).map_err(reject)?;
            if lease.is_some() || tokio::time::timeout_at(deadline, notified).await.is_err() {
                return Ok(Response::new(LeaseResponse { lease }));
            }
        }
    }

    type FetchFileStream = ByteStream<FetchFileResponse>;

    async fn fetch_file(&self, req: Request<FetchFileRequest>) -> Result<Response<Self::FetchFileStream>, Status> {
        let hash = req.into_inner().sha256;
        if !crate::store::is_hash(&hash) {
            return Err(Status::invalid_argument(format!("'{hash}' is not a sha256")));
        }
        let bytes = tokio::fs::read(self.store.blob_path(&hash))
            .await
            .map_err(|_| Status::not_found(format!("no file {hash}")))?;
        let chunks: Vec<Result<FetchFileResponse, Status>> =
            bytes.chunks(CHUNK_BYTES).map(|c| Ok(FetchFileResponse { data: c.to_vec() })).collect();
        Ok(Response::new(Box::pin(futures::stream::iter(chunks))))
    }

    async fn complete(&self, req: Request<Streaming<CompleteRequest>>) -> Result<Response<CompleteResponse>, Status> {
        let mut stream = req.into_inner();
        let Some(first) = stream.next().await.transpose()? else {
            return Err(Status::invalid_argument("empty result"));
        };
        let Some(complete_request::Part::Header(h)) = first.part else {
            return Err(Status::invalid_argument("a result starts with its header"));
        };
        // Refuse before reading a payload that cannot be accepted.
        let checked = self.state.lock().unwrap().check_header(&h);
        let rect = match checked {
            Ok(r) => r,
            Err(e) => {
                if let Reject::Invalid(why) = &e {
                    self.state.lock().unwrap().fail(&h.worker_id, h.lease_id, &format!("invalid partial: {why}"));
                    self.persist_failures().await;
                }
                tracing::warn!(lease = h.lease_id, worker = %h.worker_id, error = %e, "partial rejected");
                return Ok(Response::new(CompleteResponse { accepted: false, reason: e.to_string() }));
            }
        };
        let mut payload = Vec::with_capacity(h.payload_bytes as usize);
        while let Some(msg) = stream.next().await.transpose()? {
            let Some(complete_request::Part::Data(d)) = msg.part else {
                return Err(Status::invalid_argument("only data may follow the header"));
            };
            if payload.len() + d.len() > h.payload_bytes as usize {
                return Err(Status::invalid_argument("payload larger than its header says"));
            }
            payload.extend_from_slice(&d);
        }
        let (state, db) = (self.state.clone(), self.db.clone());
        // Decode, check, make durable, merge: blocking work, off the async threads.
        let out = blocking(move || -> Result<Committed, Reject> {
            let block = match kestrel_core::film::wire::decode(rect, &payload) {
                Ok(b) => b,
                Err(e) => {
                    state.lock().unwrap().fail(&h.worker_id, h.lease_id, &format!("invalid partial: {e}"));
                    return Err(Reject::Invalid(e.to_string()));
                }
            };
            state.lock().unwrap().validate_partial(&h, &block)?;
            // If the lease lapses meanwhile, the unit's next render is the same bits, so a
            // partial recorded here is never wrong, only early.
            db.commit_payload(&h.job_id, h.unit_index, rect, &payload)
                .map_err(|e| Reject::BadJob(format!("cannot store the partial: {e}")))?;
            state.lock().unwrap().complete_validated(&h, &block, Instant::now())
        })
        .await?;
        self.persist_failures().await;
        match out {
            Ok(Committed::Unit) => Ok(Response::new(CompleteResponse { accepted: true, reason: String::new() })),
            Ok(Committed::JobComplete(job)) => {
                self.finish_job(job);
                Ok(Response::new(CompleteResponse { accepted: true, reason: String::new() }))
            }
            Ok(Committed::Round(advance)) => {
                self.handle_advance(advance).await;
                Ok(Response::new(CompleteResponse { accepted: true, reason: String::new() }))
            }
            Err(e) => {
                tracing::warn!(error = %e, "partial rejected");
                Ok(Response::new(CompleteResponse { accepted: false, reason: e.to_string() }))
            }
        }
    }

    async fn fail(&self, req: Request<FailRequest>) -> Result<Response<FailResponse>, Status> {
        let r = req.into_inner();
        self.state.lock().unwrap().fail(&r.worker_id, r.lease_id, &r.error);
        self.work.notify_waiters();
        self.persist_failures().await;
        Ok(Response::new(FailResponse {}))
    }

    type AttachStream = ByteStream<AttachResponse>;

    async fn attach(&self, req: Request<AttachRequest>) -> Result<Response<Self::AttachStream>, Status> {
        let worker = req.into_inner().worker_id;
        if !self.state.lock().unwrap().workers.contains_key(&worker) {
            return Err(Status::not_found(format!("unknown worker {worker}")));
        }
        let (tx, rx) = tokio::sync::mpsc::channel::<Result<AttachResponse, Status>>(1);
        let (state, work) = (self.state.clone(), self.work.clone());
        tokio::spawn(async move {
            // A ping every 200 ms: when the worker's connection is gone the send fails.
            let mut tick = tokio::time::interval(std::time::Duration::from_millis(200));
            loop {
                tick.tick().await;
                if tx.send(Ok(AttachResponse {})).await.is_err() {
                    let n = state.lock().unwrap().drop_worker_leases(&worker);
                    work.notify_waiters();
                    tracing::warn!(worker = %worker, leases = n, "worker connection lost, its units re-queued");
                    break;
                }
            }
        });
        Ok(Response::new(Box::pin(tokio_stream::wrappers::ReceiverStream::new(rx))))
    }

    async fn heartbeat(&self, req: Request<HeartbeatRequest>) -> Result<Response<HeartbeatResponse>, Status> {
        let r = req.into_inner();
        let revoked =
            self.state.lock().unwrap().heartbeat(&r.worker_id, &r.lease_ids, Instant::now()).map_err(reject)?;
        Ok(Response::new(HeartbeatResponse { revoked }))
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
