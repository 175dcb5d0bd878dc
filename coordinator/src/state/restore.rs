//! Bringing jobs back from the durable store after a restart.

use super::{FarmState, Job, JobState, UnitState};
use crate::db::StoredJob;
use kestrel_core::film::{Block, Rect};

impl FarmState {
    /// Bring back a job from the durable store: its committed units are done and their
    /// partials merged (read by `partial`; for jobs that keep no sums only checked by
    /// `present`), the rest will be leased again.
    pub fn restore_job(
        &mut self,
        stored: StoredJob,
        partial: impl Fn(u32) -> Result<Block, String>,
        present: impl Fn(u32, Rect) -> bool,
    ) -> Result<(), String> {
        let StoredJob { id, seq, spec, files, state, error, committed, rounds } = stored;
        let (mut units, mut adaptive) = self.initial_units(&spec);
        // Later rounds exactly as they were planned.
        if let Some(a) = adaptive.as_mut() {
            for round in &rounds {
                for u in round {
                    if u.index as usize != units.len() {
                        return Err(format!("job {id}: stored round out of order at unit {}", u.index));
                    }
                    units.push(u.clone());
                }
                let ranges: Vec<_> = round.iter().map(|u| (u.tile, u.samples.clone())).collect();
                a.planner
                    .replay_round(&ranges)
                    .map_err(|e| format!("job {id}: stored unit on an unknown tile: {e}"))?;
            }
        }
        let n = units.len();
        let state = JobState::from_stored(&state);
        // A job that ended needs neither its rounds nor its sums again.
        let adaptive = if state.is_final() { None } else { adaptive };
        let mut job = Job::new(id.clone(), seq, spec, files, units, adaptive, self.clock.now());
        job.state = state;
        job.error = error;
        job.leasable = n;
        if !job.state.is_final() {
            for &u in &committed {
                let u = u as usize;
                if u >= n || job.unit_state[u] == UnitState::Done {
                    continue;
                }
                match job.accum.as_mut() {
                    Some(accum) => accum.merge(&partial(u as u32)?),
                    None => {
                        // Only its presence matters now; it is read when the image is made.
                        if !present(u as u32, job.expected_block(u)) {
                            tracing::warn!(
                                job = %id,
                                unit = u,
                                "committed unit's partial is missing or damaged; it will be rendered again"
                            );
                            continue;
                        }
                    }
                }
                job.unit_state[u] = UnitState::Done;
                job.units_done += 1;
                job.samples_done += job.unit_samples(u);
            }
            if let Some(a) = job.adaptive.as_mut() {
                a.samples_at_start = job.samples_done;
            }
            job.requeued = (0..n).filter(|&u| job.unit_state[u] == UnitState::Pending).collect();
            job.cursor = n;
            if job.settled() && job.adaptive.is_none() {
                job.state = JobState::Finishing;
            } else if job.units_done > 0 {
                job.state = JobState::Running;
            }
        }
        tracing::info!(job = %id, state = job.state.name(), units = n, committed = job.units_done, "job restored");
        self.insert_job(job);
        Ok(())
    }
}
