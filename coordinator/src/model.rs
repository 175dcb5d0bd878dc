//! The coordinator's domain types: what its state and application layer speak. The
//! protobuf messages of `kestrel.v1` are converted to and from these at the gRPC
//! boundary (`convert.rs`) and nowhere else.

use crate::plan::UnitSpec;
use kestrel_core::film::Rect;
use kestrel_core::job::JobSpec;
use std::sync::Arc;

/// One file of a job's bundle: its place in the scene folder and its content hash.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BundleFile {
    pub path: String,
    pub sha256: String,
    pub size: u64,
}

/// A unit handed to a worker, with what it needs to render it.
#[derive(Debug, Clone)]
pub struct LeaseGrant {
    pub lease_id: u64,
    pub job_id: String,
    pub unit: UnitSpec,
    pub spec: Arc<JobSpec>,
    pub files: Arc<[BundleFile]>,
    /// Seconds the lease lasts without a heartbeat.
    pub deadline_seconds: f64,
    /// A guided unit: the merged statistics of the rounds before its own, in order.
    pub guide_rounds: Vec<BundleFile>,
}

/// What a worker says about the partial it returns, before its payload.
#[derive(Debug, Clone, PartialEq)]
pub struct PartialMeta {
    pub worker_id: String,
    pub lease_id: u64,
    pub job_id: String,
    pub unit_index: u32,
    /// The pixels its sums cover: the unit's tile grown by the filter margin.
    pub block: Rect,
    pub samples: u64,
    pub render_seconds: f64,
    pub payload_bytes: u64,
    /// Set when a drained worker covers only the unit's samples up to here.
    pub sample_end: Option<u64>,
    /// A guided unit's statistics, after the payload's sums (0 for other units).
    pub guide_stats_bytes: u64,
}

/// A job as `status` reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct JobStatus {
    pub job_id: String,
    pub state: &'static str,
    pub units_total: u32,
    pub units_done: u32,
    pub samples_done: u64,
    pub samples_total: u64,
    pub error: String,
    pub elapsed_seconds: f64,
    pub scene_path: String,
    pub priority: i32,
    /// Adaptive jobs: rounds planned so far, and the image's estimated relative
    /// standard error after the last settled one (0 before); guided jobs at a fixed
    /// spp: their learning rounds planned so far.
    pub rounds: u32,
    pub estimated_error: f64,
    /// Samples of every partial that passed its checks: equal to `samples_done` when no
    /// unit was rendered twice.
    pub samples_received: u64,
}

/// A worker as `status` reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct WorkerStatus {
    pub worker_id: String,
    pub name: String,
    pub threads: u32,
    pub units_done: u32,
    pub samples_per_second: f64,
    pub seconds_since_heartbeat: f64,
    /// idle, busy, lost or quarantined.
    pub state: &'static str,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Status {
    pub jobs: Vec<JobStatus>,
    pub workers: Vec<WorkerStatus>,
    /// Jobs matching the query before paging.
    pub jobs_total: u32,
}

/// Which jobs a `status` of every job lists.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JobQuery {
    /// Only jobs in this state (`queued`, `running`, ..., by name).
    pub state: Option<String>,
    /// Newest first: skip this many ...
    pub offset: u32,
    /// ... and list at most this many (0: the default page).
    pub limit: u32,
}

impl JobQuery {
    pub const DEFAULT_LIMIT: u32 = 100;
    pub const MAX_LIMIT: u32 = 1000;
}

/// A job as the dashboard's job page shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct JobView {
    pub status: JobStatus,
    pub width: u32,
    pub height: u32,
    /// Tiles out on lease now.
    pub leased_tiles: Vec<Rect>,
    /// Adaptive jobs: (seconds since submission, estimated relative error) per round.
    pub error_history: Vec<(f64, f64)>,
    /// Partials merged into its preview (None: no preview yet), and image pixels per
    /// preview pixel.
    pub preview_version: Option<u64>,
    pub preview_scale: u32,
}
