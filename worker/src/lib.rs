//! The kestrel render farm worker: registers with a coordinator, pulls work units,
//! fetches the scene files it lacks by content hash, renders each unit with the same
//! kestrel-core function as `kestrel` (on rayon), and returns the exact partial sums.
//! The async runtime only moves messages.

pub mod cache;

use futures::StreamExt;
use kestrel_core::film::Rect;
use kestrel_core::guiding::Guide;
use kestrel_core::{integrator, loader, render, Scene};
use kestrel_proto::auth::Token;
use kestrel_proto::v1::*;
use kestrel_proto::FarmClient;
use kestrel_proto::{CHUNK_BYTES, PROTOCOL_VERSION};
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub struct WorkerOptions {
    pub coordinator: String,
    pub threads: usize,
    pub name: String,
    pub cache_dir: PathBuf,
    pub token: Token,
    /// PEM certificate of the CA that signed the coordinator's TLS certificate
    /// (for `https://` coordinators).
    pub tls_ca: Option<Vec<u8>>,
    /// Stop after this many units (tests); None: run until killed.
    pub max_units: Option<u64>,
    /// Most bytes the cache keeps (files of jobs no longer in hand are evicted, least
    /// recently used first).
    pub cache_max_bytes: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    #[error(transparent)]
    Connect(#[from] kestrel_proto::ConnectError),
    #[error("coordinator refused: {0}")]
    Refused(String),
    #[error("{0}")]
    Io(String),
}

/// The scene of the job in hand, loaded once and reused for all its units; `key` is
/// its content key (`kestrel_proto::job_content_key`), not its id.
struct LoadedJob {
    key: String,
    scene: Arc<Scene>,
    integ: Arc<dyn integrator::Integrator>,
    /// A guided job's guides rebuilt so far, round by round (the first from the scene's
    /// bounds), and the statistics files (by hash) each later one was built from.
    guides: Vec<Arc<Guide>>,
    guide_files: Vec<String>,
}

/// `guides` extended to the guide that follows `files` (the merged statistics of each
/// round before the unit's, read from the cache), each checked against the guide it
/// was recorded with.
fn extend_guides(
    cache: &Path,
    mut guides: Vec<Arc<Guide>>,
    files: &[BundleFile],
) -> Result<Vec<Arc<Guide>>, WorkerError> {
    for f in &files[guides.len() - 1..] {
        let bytes = std::fs::read(blob_path(cache, &f.sha256)?).map_err(|e| WorkerError::Io(e.to_string()))?;
        let last = guides.last().expect("the first guide");
        let stats = kestrel_core::guiding::wire::decode(&bytes, last)
            .map_err(|e| WorkerError::Refused(format!("{}: {e}", f.path)))?;
        guides.push(Arc::new(last.next(&stats)));
    }
    Ok(guides)
}

fn blob_path(cache: &Path, sha256: &str) -> Result<PathBuf, WorkerError> {
    cache::blob_path(cache, sha256).map_err(WorkerError::Refused)
}

fn safe_join(root: &Path, rel: &str) -> Result<PathBuf, WorkerError> {
    cache::safe_join(root, rel).map_err(WorkerError::Refused)
}

pub struct Worker {
    opts: WorkerOptions,
    client: FarmClient,
    id: String,
    /// The id the heartbeat task uses (changes when the worker registers again).
    shared_id: Arc<Mutex<String>>,
    pool: Arc<rayon::ThreadPool>,
    current: Option<LoadedJob>,
    have: HashSet<String>,
    active: Arc<Mutex<Vec<u64>>>,
    /// Set to drain: the unit in hand stops at its next sample pass and returns what it
    /// finished, then the worker stops.
    drain: Arc<AtomicBool>,
}

impl Worker {
    pub async fn register(opts: WorkerOptions) -> Result<Self, WorkerError> {
        let mut client = kestrel_proto::connect(&opts.coordinator, &opts.token, opts.tls_ca.as_deref()).await?;
        let r = client
            .register(RegisterRequest {
                protocol_version: PROTOCOL_VERSION,
                name: opts.name.clone(),
                threads: opts.threads as u32,
            })
            .await
            .map_err(|s| WorkerError::Refused(s.message().to_string()))?
            .into_inner();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(opts.threads.max(1))
            .thread_name(|i| format!("kestrel-render-{i}"))
            .build()
            .map_err(|e| WorkerError::Io(e.to_string()))?;
        tokio::fs::create_dir_all(opts.cache_dir.join("blobs")).await.map_err(|e| WorkerError::Io(e.to_string()))?;
        tracing::info!(worker = %r.worker_id, coordinator = %opts.coordinator, threads = opts.threads, "registered");
        let active = Arc::new(Mutex::new(Vec::new()));
        let shared_id = Arc::new(Mutex::new(r.worker_id.clone()));
        let drain = Arc::new(AtomicBool::new(false));
        spawn_heartbeat(client.clone(), shared_id.clone(), active.clone(), drain.clone(), r.heartbeat_seconds.max(0.2));
        spawn_attach(client.clone(), shared_id.clone());
        Ok(Worker {
            opts,
            client,
            id: r.worker_id,
            shared_id,
            pool: Arc::new(pool),
            drain,
            current: None,
            have: HashSet::new(),
            active,
        })
    }

    /// Register again (the coordinator restarted and no longer knows this worker).
    async fn reregister(&mut self) -> Result<(), tonic::Status> {
        let r = self
            .client
            .register(RegisterRequest {
                protocol_version: PROTOCOL_VERSION,
                name: self.opts.name.clone(),
                threads: self.opts.threads as u32,
            })
            .await?
            .into_inner();
        tracing::info!(old = %self.id, new = %r.worker_id, "registered again");
        self.id = r.worker_id.clone();
        *self.shared_id.lock().unwrap() = r.worker_id;
        Ok(())
    }

    pub fn id(&self) -> &str {
        &self.id
    }

    /// Setting it drains the worker (SIGTERM, or the coordinator's drain request).
    pub fn drain_handle(&self) -> Arc<AtomicBool> {
        self.drain.clone()
    }

    /// Lease and render until `max_units`, until drained, or forever.
    pub async fn run(mut self) -> Result<(), WorkerError> {
        let mut done = 0u64;
        let mut idle = Duration::from_millis(5);
        loop {
            if self.opts.max_units.is_some_and(|m| done >= m) {
                return Ok(());
            }
            if self.drain.load(Ordering::Relaxed) {
                tracing::info!(worker = %self.id, "drained");
                return Ok(());
            }
            let lease = match self.client.lease(LeaseRequest { worker_id: self.id.clone() }).await {
                Ok(r) => r.into_inner().lease,
                Err(s) => match s.code() {
                    // Refusals that waiting cannot cure.
                    tonic::Code::Unauthenticated | tonic::Code::PermissionDenied | tonic::Code::InvalidArgument => {
                        return Err(WorkerError::Refused(s.message().to_string()))
                    }
                    tonic::Code::NotFound => {
                        if let Err(e) = self.reregister().await {
                            tracing::warn!(error = %e.message(), "cannot register again yet");
                            tokio::time::sleep(Duration::from_millis(250)).await;
                        }
                        continue;
                    }
                    // The coordinator is away (restarting, network): try again shortly.
                    _ => {
                        tracing::debug!(error = %s.message(), "coordinator unreachable, retrying");
                        tokio::time::sleep(Duration::from_millis(250)).await;
                        continue;
                    }
                },
            };
            // The coordinator holds an empty answer back until it has work or a second
            // has passed, so an empty answer needs no long wait here.
            let Some(lease) = lease else {
                tokio::time::sleep(idle).await;
                idle = (idle * 2).min(Duration::from_millis(100));
                continue;
            };
            idle = Duration::from_millis(5);
            let lease_id = lease.lease_id;
            self.active.lock().unwrap().push(lease_id);
            let outcome = self.work(lease).await;
            self.active.lock().unwrap().retain(|&l| l != lease_id);
            if let Err(e) = outcome {
                tracing::warn!(lease = lease_id, error = %e, "unit failed");
                let _ = self
                    .client
                    .fail(FailRequest { worker_id: self.id.clone(), lease_id, error: e.to_string(), released: false })
                    .await;
            }
            done += 1;
        }
    }

    async fn fetch(&mut self, f: &BundleFile) -> Result<(), WorkerError> {
        let blob = blob_path(&self.opts.cache_dir, &f.sha256)?;
        if self.have.contains(&f.sha256) || tokio::fs::metadata(&blob).await.is_ok() {
            self.have.insert(f.sha256.clone());
            return Ok(());
        }
        let mut stream = self
            .client
            .fetch_file(FetchFileRequest { sha256: f.sha256.clone() })
            .await
            .map_err(|s| WorkerError::Refused(s.message().to_string()))?
            .into_inner();
        let mut data = Vec::with_capacity(f.size as usize);
        while let Some(chunk) = stream.next().await {
            data.extend_from_slice(&chunk.map_err(|s| WorkerError::Refused(s.message().to_string()))?.data);
            if data.len() as u64 > f.size {
                return Err(WorkerError::Refused(format!("{} is larger than announced", f.path)));
            }
        }
        let data = tokio::task::spawn_blocking(move || {
            let h = kestrel_proto::sha256_hex(&data);
            (h, data)
        })
        .await
        .map_err(|e| WorkerError::Io(e.to_string()))?;
        if data.0 != f.sha256 {
            return Err(WorkerError::Refused(format!("{}: content hashes to {}, not {}", f.path, data.0, f.sha256)));
        }
        let tmp = kestrel_core::imageio::temp_sibling(&blob);
        tokio::fs::write(&tmp, &data.1).await.map_err(|e| WorkerError::Io(e.to_string()))?;
        tokio::fs::rename(&tmp, &blob).await.map_err(|e| WorkerError::Io(e.to_string()))?;
        self.have.insert(f.sha256.clone());
        Ok(())
    }

    /// Lay the job's files out under cache/jobs/KEY (its content key, hex) as the scene
    /// expects them: a folder holds one set of contents, so nothing in it is stale.
    async fn materialize(&mut self, key: &str, files: &[BundleFile]) -> Result<PathBuf, WorkerError> {
        let root = self.opts.cache_dir.join("jobs").join(key);
        for f in files {
            self.fetch(f).await?;
            let dst = safe_join(&root, &f.path)?;
            if let Some(dir) = dst.parent() {
                tokio::fs::create_dir_all(dir).await.map_err(|e| WorkerError::Io(e.to_string()))?;
            }
            if tokio::fs::metadata(&dst).await.is_err() {
                let src = blob_path(&self.opts.cache_dir, &f.sha256)?;
                tokio::task::spawn_blocking(move || cache::link_or_copy(&src, &dst))
                    .await
                    .map_err(|e| WorkerError::Io(e.to_string()))?
                    .map_err(|e| WorkerError::Io(e.to_string()))?;
            }
        }
        // Mark it used, then keep the cache under its cap (never evicting this job).
        let (dir, keep, cap) = (self.opts.cache_dir.clone(), key.to_string(), self.opts.cache_max_bytes);
        let root2 = root.clone();
        let removed = tokio::task::spawn_blocking(move || {
            let _ = cache::touch_job(&root2);
            cache::evict(&dir, &keep, cap)
        })
        .await
        .map_err(|e| WorkerError::Io(e.to_string()))?;
        for h in removed {
            self.have.remove(&h);
        }
        Ok(root)
    }

    /// For a guided job's unit, the integrator following the unit's round's guide
    /// (rebuilt from `files`, fetching those not cached); None for any other job.
    async fn guided_integrator(
        &mut self,
        files: &[BundleFile],
    ) -> Result<Option<Arc<dyn integrator::Integrator>>, WorkerError> {
        let job = self.current.as_ref().expect("a loaded job");
        if job.guides.is_empty() {
            return match files.is_empty() {
                true => Ok(None),
                false => Err(WorkerError::Refused("guide statistics for a job that is not guided".into())),
            };
        }
        // Keep the guides built from the same files; rebuild the rest.
        let same = job.guide_files.iter().zip(files).take_while(|(a, b)| **a == b.sha256).count();
        let mut guides = job.guides.clone();
        guides.truncate(same + 1);
        if guides.len() <= files.len() {
            for f in &files[same..] {
                self.fetch(f).await?;
            }
            let (tx, rx) = tokio::sync::oneshot::channel();
            let (cache, files2) = (self.opts.cache_dir.clone(), files.to_vec());
            self.pool.spawn(move || {
                let _ = tx.send(extend_guides(&cache, guides, &files2));
            });
            guides = rx.await.map_err(|_| WorkerError::Io("guide task vanished".into()))??;
        }
        let job = self.current.as_mut().unwrap();
        job.guide_files = files.iter().map(|f| f.sha256.clone()).collect();
        let guide = guides[files.len()].clone();
        job.guides = guides;
        let integ = job.integ.guided_by(guide).expect("a guided job's integrator learns");
        Ok(Some(Arc::from(integ)))
    }

    async fn work(&mut self, lease: Lease) -> Result<(), WorkerError> {
        let unit = lease.unit.ok_or_else(|| WorkerError::Refused("lease without a unit".into()))?;
        let spec = lease.job.ok_or_else(|| WorkerError::Refused("lease without a job".into()))?;
        let key = kestrel_proto::job_content_key(&spec, &lease.files);
        if self.current.as_ref().map(|j| j.key != key).unwrap_or(true) {
            let root = self.materialize(&key, &lease.files).await?;
            let scene_file = safe_join(&root, &spec.scene_path)?;
            let job = kestrel_core::job::JobSpec::try_from(&spec).map_err(|e| WorkerError::Refused(e.to_string()))?;
            let opts = job.load_options().map_err(|e| WorkerError::Refused(e.to_string()))?;
            let (tx, rx) = tokio::sync::oneshot::channel();
            self.pool.spawn(move || {
                let _ = tx.send(loader::load_file(&scene_file, &opts).map(|s| {
                    let s = Arc::new(s);
                    let i: Arc<dyn integrator::Integrator> = Arc::from(integrator::create(&s));
                    (s, i)
                }));
            });
            let (scene, integ) = rx
                .await
                .map_err(|_| WorkerError::Io("loader vanished".into()))?
                .map_err(|e| WorkerError::Refused(e.to_string()))?;
            job.check_loaded(&scene).map_err(|e| WorkerError::Refused(e.to_string()))?;
            // A guided job's first guide is the one the scene's bounds make, which
            // check_loaded proved are the job's.
            let guides: Vec<Arc<Guide>> = integ.guide().into_iter().collect();
            self.current = Some(LoadedJob { key, scene, integ, guides, guide_files: Vec::new() });
        }
        let guided = self.guided_integrator(&lease.guide_rounds).await?;
        let job = self.current.as_ref().unwrap();
        let scene = job.scene.clone();
        let integ = guided.unwrap_or_else(|| job.integ.clone());
        let tile: Rect = unit.tile.ok_or_else(|| WorkerError::Refused("unit without a tile".into()))?.into();
        let crop = scene.film.crop;
        if tile.x0 + tile.w > crop.w || tile.y0 + tile.h > crop.h || unit.sample_end <= unit.sample_start {
            return Err(WorkerError::Refused(format!(
                "unit {tile:?} x {}..{} does not fit the image",
                unit.sample_start, unit.sample_end
            )));
        }
        let samples = unit.sample_start..unit.sample_end;
        let seed = scene.seed;
        let (tx, rx) = tokio::sync::oneshot::channel();
        let drain = self.drain.clone();
        let start = samples.start;
        let rendering = integ.clone();
        self.pool.spawn(move || {
            let t = Instant::now();
            let (block, stats, end) =
                render::render_rect_until(&scene, rendering.as_ref(), tile, samples, seed, &drain);
            let _ = tx.send((block, stats, end, t.elapsed().as_secs_f64()));
        });
        let (block, stats, end, secs) = rx.await.map_err(|_| WorkerError::Io("render task vanished".into()))?;
        if end == start {
            // Drained before any of it was rendered: give it back, not a failure.
            tracing::info!(lease = lease.lease_id, "draining: unit given back");
            let release = FailRequest {
                worker_id: self.id.clone(),
                lease_id: lease.lease_id,
                error: "draining".into(),
                released: true,
            };
            self.client.fail(release).await.map_err(|s| WorkerError::Refused(s.message().to_string()))?;
            return Ok(());
        }
        if end < unit.sample_end {
            tracing::info!(
                lease = lease.lease_id,
                done = end - start,
                of = unit.sample_end - start,
                "draining: returning the samples finished"
            );
        }
        let mut payload = kestrel_core::film::wire::encode(&block);
        let payload_bytes = payload.len() as u64;
        // A guided unit's records follow its sums.
        let guide_stats = integ.recorded().map(|s| kestrel_core::guiding::wire::encode(&s)).unwrap_or_default();
        payload.extend_from_slice(&guide_stats);
        let header = PartialHeader {
            worker_id: self.id.clone(),
            lease_id: lease.lease_id,
            job_id: unit.job_id.clone(),
            unit_index: unit.unit_index,
            block: Some(block.rect.into()),
            samples: stats.samples,
            nonfinite: stats.nonfinite,
            rays: stats.rays + stats.shadow_rays,
            render_seconds: secs,
            payload_bytes,
            sample_end: if end < unit.sample_end { end } else { 0 },
            guide_stats_bytes: guide_stats.len() as u64,
        };
        let mut msgs = vec![CompleteRequest { part: Some(complete_request::Part::Header(header)) }];
        for c in payload.chunks(CHUNK_BYTES) {
            msgs.push(CompleteRequest { part: Some(complete_request::Part::Data(c.to_vec())) });
        }
        let resp = self
            .client
            .complete(futures::stream::iter(msgs))
            .await
            .map_err(|s| WorkerError::Refused(s.message().to_string()))?
            .into_inner();
        if !resp.accepted {
            // Not an error of ours to retry: the coordinator already decided about the unit.
            tracing::warn!(lease = lease.lease_id, reason = %resp.reason, "result not accepted");
        } else {
            tracing::debug!(lease = lease.lease_id, unit = unit.unit_index, secs, "unit done");
        }
        Ok(())
    }
}

/// Hold the Attach stream open for as long as this process lives (re-opening it after a
/// coordinator restart), so that the coordinator notices at once if this worker dies.
fn spawn_attach(mut client: FarmClient, id: Arc<Mutex<String>>) {
    tokio::spawn(async move {
        loop {
            let worker_id = id.lock().unwrap().clone();
            if let Ok(r) = client.attach(AttachRequest { worker_id }).await {
                let mut stream = r.into_inner();
                while let Some(Ok(_)) = stream.next().await {}
            }
            tokio::time::sleep(Duration::from_millis(250)).await;
        }
    });
}

fn spawn_heartbeat(
    mut client: FarmClient,
    id: Arc<Mutex<String>>,
    active: Arc<Mutex<Vec<u64>>>,
    drain: Arc<AtomicBool>,
    every: f64,
) {
    tokio::spawn(async move {
        let mut tick = tokio::time::interval(Duration::from_secs_f64(every));
        loop {
            tick.tick().await;
            let lease_ids = active.lock().unwrap().clone();
            let worker_id = id.lock().unwrap().clone();
            match client.heartbeat(HeartbeatRequest { worker_id: worker_id.clone(), lease_ids }).await {
                Ok(r) if r.get_ref().drain && !drain.swap(true, Ordering::Relaxed) => {
                    tracing::info!(worker = %worker_id, "the coordinator asks this worker to drain");
                }
                Ok(_) => {}
                Err(_) => tracing::debug!(worker = %worker_id, "heartbeat failed"),
            }
        }
    });
}
