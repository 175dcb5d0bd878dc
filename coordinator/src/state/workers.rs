//! The worker registry: who is there, what they did, and quarantine after failures.

use super::{FarmState, Reject};
use std::time::Instant;

pub struct Worker {
    pub id: String,
    pub name: String,
    pub threads: u32,
    pub last_heartbeat: Instant,
    pub units_done: u32,
    pub samples_done: u64,
    pub busy_seconds: f64,
    pub failures: u32,
    pub quarantined: bool,
    /// Asked to drain: it gets no more units, and its heartbeats tell it so.
    pub draining: bool,
}

impl FarmState {
    pub fn register(&mut self, name: &str, threads: u32) -> String {
        let id = format!("worker-{}-{}", self.boot, self.next_worker);
        self.next_worker += 1;
        self.workers.insert(
            id.clone(),
            Worker {
                id: id.clone(),
                name: name.to_string(),
                threads,
                last_heartbeat: self.clock.now(),
                units_done: 0,
                samples_done: 0,
                busy_seconds: 0.0,
                failures: 0,
                quarantined: false,
                draining: false,
            },
        );
        tracing::info!(worker = %id, name, threads, "worker registered");
        id
    }

    /// Ask a worker to drain; false if it is unknown.
    pub fn drain(&mut self, worker: &str) -> bool {
        match self.workers.get_mut(worker) {
            Some(w) => {
                w.draining = true;
                tracing::info!(worker, "worker asked to drain");
                true
            }
            None => false,
        }
    }

    /// A known worker, its heartbeat renewed.
    pub(super) fn seen(&mut self, worker: &str) -> Result<&mut Worker, Reject> {
        let now = self.clock.now();
        let w = self.workers.get_mut(worker).ok_or_else(|| Reject::UnknownWorker(worker.into()))?;
        w.last_heartbeat = now;
        Ok(w)
    }

    /// Workers other than `worker` that may take units.
    pub(super) fn others(&self, worker: &str) -> Vec<&String> {
        self.workers.values().filter(|w| !w.quarantined && w.id != worker).map(|w| &w.id).collect()
    }

    /// A failure on `worker`'s account; quarantined at the configured count.
    pub(super) fn count_failure(&mut self, worker: &str) {
        let limit = self.config.quarantine_after;
        if let Some(w) = self.workers.get_mut(worker) {
            w.failures += 1;
            if w.failures >= limit && !w.quarantined {
                w.quarantined = true;
                self.counters.quarantines += 1;
                tracing::warn!(worker, failures = w.failures, "worker quarantined");
            }
        }
    }

    /// A committed unit on `worker`'s account.
    pub(super) fn count_unit(&mut self, worker: &str, samples: u64, render_seconds: f64) {
        let now = self.clock.now();
        if let Some(w) = self.workers.get_mut(worker) {
            w.units_done += 1;
            w.samples_done += samples;
            w.busy_seconds += render_seconds;
            w.last_heartbeat = now;
        }
    }
}
