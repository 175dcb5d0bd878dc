//! What the coordinator counts for operators: plain numbers the state and the
//! application layer keep, and a snapshot of them that `/metrics` encodes (in
//! `http::metrics`) in Prometheus's text format. Every label set is bounded: states
//! and buckets, never job or worker ids.

/// Events since the coordinator started, kept by the state under its lock.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Counters {
    pub leases_granted: u64,
    /// Leases whose deadline passed without a heartbeat.
    pub leases_expired: u64,
    /// Leases handed back because their worker's connection broke.
    pub leases_dropped: u64,
    /// Units put back in the queue after a failed attempt (a retry follows).
    pub units_retried: u64,
    /// Partials refused as invalid (undecodable or implausible sums).
    pub partials_rejected: u64,
    pub quarantines: u64,
    pub units_committed: u64,
    pub samples_committed: u64,
}

/// A cumulative histogram with fixed bucket bounds, as Prometheus keeps them.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    pub bounds: &'static [f64],
    /// Observations at most each bound (not cumulative here; the encoder sums them).
    pub counts: Vec<u64>,
    pub sum: f64,
    pub count: u64,
}

impl Histogram {
    pub fn new(bounds: &'static [f64]) -> Self {
        Histogram { bounds, counts: vec![0; bounds.len()], sum: 0.0, count: 0 }
    }

    pub fn observe(&mut self, v: f64) {
        if let Some(i) = self.bounds.iter().position(|&b| v <= b) {
            self.counts[i] += 1;
        }
        self.sum += v;
        self.count += 1;
    }
}

/// Seconds from a partial's arrival to its unit counting (decode, checks, durable write).
pub const COMMIT_SECONDS_BOUNDS: &[f64] =
    &[0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0];

/// Job states, in the order `/metrics` lists them.
pub const JOB_STATES: [&str; 6] = ["queued", "running", "finishing", "done", "failed", "cancelled"];
/// Worker states, in the order `/metrics` lists them.
pub const WORKER_STATES: [&str; 5] = ["idle", "busy", "draining", "lost", "quarantined"];

/// The gauges the state can tell at one moment.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Gauges {
    /// Jobs in each of [`JOB_STATES`].
    pub jobs: [u64; 6],
    /// Units of live jobs waiting for a worker (including ones about to be recorded).
    pub units_queued: u64,
    pub units_leased: u64,
    /// Workers in each of [`WORKER_STATES`].
    pub workers: [u64; 5],
    /// Render threads of the workers not lost.
    pub worker_threads: u64,
}

/// Everything `/metrics` reports.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    pub gauges: Gauges,
    pub counters: Counters,
    /// Samples committed per second over the last few seconds.
    pub samples_per_second: f64,
    pub partial_bytes_received: u64,
    pub commit_seconds: Histogram,
}
