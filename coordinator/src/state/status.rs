//! What `status` reports about jobs and workers.

use super::{FarmState, Job, Reject, UnitState};
use crate::model::{JobStatus, Status, WorkerStatus};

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
            rounds: j.adaptive.as_ref().map_or(0, |a| a.planner.rounds()),
            estimated_error: j.adaptive.as_ref().map_or(0.0, |a| a.planner.estimated_error()),
            samples_received: j.samples_received,
        }
    }

    /// One job (or every job, for an empty id) and every worker.
    pub fn status(&self, id: &str) -> Result<Status, Reject> {
        let jobs = if id.is_empty() {
            self.jobs.values().map(|j| self.job_status(j)).collect()
        } else {
            vec![self.job_status(self.job(id).ok_or_else(|| Reject::UnknownJob(id.into()))?)]
        };
        let now = self.clock.now();
        let mut busy = std::collections::HashSet::new();
        for r in self.leases.values() {
            if let UnitState::Leased { worker, .. } = &self.jobs[&r.job].unit_state[r.unit] {
                busy.insert(worker.as_str());
            }
        }
        let mut workers: Vec<WorkerStatus> = self
            .workers
            .values()
            .map(|w| {
                let since = (now - w.last_heartbeat).as_secs_f64();
                let state = if w.quarantined {
                    "quarantined"
                } else if w.draining {
                    "draining"
                } else if since > self.config.lease_seconds {
                    "lost"
                } else if busy.contains(w.id.as_str()) {
                    "busy"
                } else {
                    "idle"
                };
                WorkerStatus {
                    worker_id: w.id.clone(),
                    name: w.name.clone(),
                    threads: w.threads,
                    units_done: w.units_done,
                    samples_per_second: if w.busy_seconds > 0.0 { w.samples_done as f64 / w.busy_seconds } else { 0.0 },
                    seconds_since_heartbeat: since,
                    state,
                }
            })
            .collect();
        workers.sort_by(|a, b| a.worker_id.cmp(&b.worker_id));
        Ok(Status { jobs, workers })
    }
}
