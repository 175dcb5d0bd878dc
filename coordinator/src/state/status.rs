//! What `status` reports about jobs and workers.

use super::{FarmState, Job, Reject, UnitState};
use crate::metrics::{Gauges, JOB_STATES, WORKER_STATES};
use crate::model::{JobQuery, JobStatus, Status, WorkerStatus};
use std::time::Instant;

impl FarmState {
    fn job_status(&self, j: &Job) -> JobStatus {
        let now = self.clock.now();
        JobStatus {
            job_id: j.id.clone(),
            state: j.state.name(),
            units_total: j.units.len() as u32,
            units_done: j.units_done,
            samples_done: j.samples_done,
            samples_total: match &j.adaptive {
                Some(_) => (0..j.units.len()).map(|u| j.unit_samples(u)).sum(),
                None => j.spec.width as u64 * j.spec.height as u64 * j.spec.spp as u64,
            },
            error: j.error.clone(),
            elapsed_seconds: (j.finished.unwrap_or(now) - j.submitted).as_secs_f64(),
            scene_path: j.spec.scene_path.clone(),
            priority: j.spec.schedule.priority,
            rounds: match (&j.adaptive, &j.guiding) {
                (Some(a), _) => a.planner.rounds(),
                (None, Some(g)) => g.guides.len() as u32,
                (None, None) => 0,
            },
            estimated_error: j.adaptive.as_ref().map_or(0.0, |a| a.planner.estimated_error()),
            samples_received: j.samples_received,
        }
    }

    /// One job and every worker.
    pub fn status(&self, id: &str) -> Result<Status, Reject> {
        if id.is_empty() {
            return self.status_of(&JobQuery { limit: u32::MAX, ..Default::default() });
        }
        let jobs = vec![self.job_status(self.job(id).ok_or_else(|| Reject::UnknownJob(id.into()))?)];
        Ok(Status { jobs, jobs_total: 1, workers: self.worker_status() })
    }

    /// A page of jobs (newest first) and every worker.
    pub fn status_of(&self, q: &JobQuery) -> Result<Status, Reject> {
        if let Some(s) = &q.state {
            const STATES: [&str; 6] = ["queued", "running", "finishing", "done", "failed", "cancelled"];
            if !STATES.contains(&s.as_str()) {
                return Err(Reject::BadJob(format!("no job state '{s}' ({})", STATES.join(", "))));
            }
        }
        let limit = match q.limit {
            0 => JobQuery::DEFAULT_LIMIT,
            l => l,
        };
        let matching = self.jobs.values().rev().filter(|j| q.state.as_deref().is_none_or(|s| j.state.name() == s));
        let total = matching.clone().count() as u32;
        let jobs = matching.skip(q.offset as usize).take(limit as usize).map(|j| self.job_status(j)).collect();
        Ok(Status { jobs, jobs_total: total, workers: self.worker_status() })
    }

    /// The tiles of a job's units out on lease.
    pub fn leased_tiles(&self, id: &str) -> Vec<kestrel_core::film::Rect> {
        let Some(&seq) = self.ids.get(id) else { return Vec::new() };
        self.leases.values().filter(|r| r.job == seq).map(|r| self.jobs[&seq].units[r.unit].tile).collect()
    }

    /// Workers holding a lease.
    fn busy_workers(&self) -> std::collections::HashSet<&str> {
        let mut busy = std::collections::HashSet::new();
        for r in self.leases.values() {
            if let UnitState::Leased { worker, .. } = &self.jobs[&r.job].unit_state[r.unit] {
                busy.insert(worker.as_str());
            }
        }
        busy
    }

    /// One of [`crate::metrics::WORKER_STATES`].
    fn worker_state(&self, w: &super::Worker, busy: &std::collections::HashSet<&str>, now: Instant) -> &'static str {
        if w.quarantined {
            "quarantined"
        } else if w.draining {
            "draining"
        } else if (now - w.last_heartbeat).as_secs_f64() > self.config.lease_seconds {
            "lost"
        } else if busy.contains(w.id.as_str()) {
            "busy"
        } else {
            "idle"
        }
    }

    fn worker_status(&self) -> Vec<WorkerStatus> {
        let now = self.clock.now();
        let busy = self.busy_workers();
        let mut workers: Vec<WorkerStatus> = self
            .workers
            .values()
            .map(|w| WorkerStatus {
                worker_id: w.id.clone(),
                name: w.name.clone(),
                threads: w.threads,
                units_done: w.units_done,
                samples_per_second: if w.busy_seconds > 0.0 { w.samples_done as f64 / w.busy_seconds } else { 0.0 },
                seconds_since_heartbeat: (now - w.last_heartbeat).as_secs_f64(),
                state: self.worker_state(w, &busy, now),
            })
            .collect();
        workers.sort_by(|a, b| a.worker_id.cmp(&b.worker_id));
        workers
    }

    /// Jobs and workers by state, and the units waiting and out, in O(jobs + workers +
    /// leases).
    pub fn gauges(&self) -> Gauges {
        let mut g = Gauges::default();
        let mut live_units = 0u64;
        for j in self.jobs.values() {
            let k = JOB_STATES.iter().position(|&s| s == j.state.name()).expect("a known state");
            g.jobs[k] += 1;
            if j.state.is_live() {
                live_units += (j.units.len() as u64).saturating_sub(j.units_done as u64 + j.units_skipped as u64);
            }
        }
        // Leases are only ever held on live jobs' units.
        g.units_leased = self.leases.len() as u64;
        g.units_queued = live_units.saturating_sub(g.units_leased);
        let (now, busy) = (self.clock.now(), self.busy_workers());
        for w in self.workers.values() {
            let state = self.worker_state(w, &busy, now);
            g.workers[WORKER_STATES.iter().position(|&s| s == state).expect("a known state")] += 1;
            if state != "lost" {
                g.worker_threads += w.threads as u64;
            }
        }
        g
    }
}
