//! Bringing jobs back from the durable store after a restart.

use super::{FarmState, Job, JobState, UnitState};
use crate::db::StoredJob;
use crate::plan::UnitSpec;
use kestrel_core::film::{Block, Rect};

impl FarmState {
    /// Bring back a job from the durable store: its committed units are done and their
    /// partials merged (read by `partial`; for jobs that keep no sums only checked by
    /// `present`; a guided job's statistics read by `guide_stats`), the rest will be
    /// leased again.
    ///
    /// A job that cannot be brought back (its rounds unreadable) comes back failed, with
    /// the reason; a damaged partial only sends its unit back to be rendered again.
    pub fn restore_job(
        &mut self,
        stored: StoredJob,
        partial: impl Fn(u32) -> Result<Block, String>,
        present: impl Fn(u32, Rect) -> bool,
        guide_stats: impl Fn(u32) -> Result<Vec<u8>, String>,
    ) {
        let (id, seq) = (stored.id.clone(), stored.seq);
        let (spec, files) = (stored.spec.clone(), stored.files.clone());
        if let Err(e) = self.try_restore(stored, partial, present, &guide_stats) {
            tracing::error!(job = %id, error = %e, "job cannot be restored; it is marked failed");
            let mut job = Job::new(id.clone(), seq, spec, files, Vec::new(), None, self.clock.now());
            job.state = JobState::Failed;
            job.error = format!("cannot be restored after a restart: {e}");
            job.finished = Some(self.clock.now());
            self.failed_jobs.push((id, job.error.clone()));
            self.insert_job(job);
        }
    }

    fn try_restore(
        &mut self,
        stored: StoredJob,
        partial: impl Fn(u32) -> Result<Block, String>,
        present: impl Fn(u32, Rect) -> bool,
        guide_stats: &dyn Fn(u32) -> Result<Vec<u8>, String>,
    ) -> Result<(), String> {
        let StoredJob { id, seq, spec, files, state, error, committed, rounds, splits } = stored;
        let state = JobState::from_stored(&state);
        let (mut units, mut adaptive, mut sizing, mut guiding) = self.initial_units(&spec);
        // A guided job's units' rounds: a stored round is the next; a cut's rest is in
        // its unit's.
        let mut unit_round = vec![0u32; units.len()];
        // Later rounds and cuts exactly as they were made, in the order of the units they
        // added.
        if !state.is_final() {
            let rounds = if adaptive.is_some() || sizing.is_some() || guiding.is_some() { rounds? } else { Vec::new() };
            let (mut rounds, mut splits) = (rounds.into_iter().peekable(), splits.into_iter().peekable());
            loop {
                let next = units.len() as u32;
                if let Some((unit, at, _)) = splits.next_if(|s| s.2 == next) {
                    let u = units.get_mut(unit as usize).filter(|u| u.samples.start < at && at < u.samples.end);
                    let u = u.ok_or_else(|| format!("stored cut of unit {unit} at {at} does not fit it"))?;
                    let piece = UnitSpec { index: next, tile: u.tile, samples: at..u.samples.end };
                    u.samples.end = at;
                    units.push(piece);
                    unit_round.push(unit_round[unit as usize]);
                } else if let Some(round) = rounds.next_if(|r| r.first().is_some_and(|u| u.index == next)) {
                    for u in &round {
                        if u.index as usize != units.len() {
                            return Err(format!("stored round out of order at unit {}", u.index));
                        }
                        units.push(u.clone());
                    }
                    let round_number = unit_round.last().map_or(0, |r| r + 1);
                    unit_round.extend(std::iter::repeat_n(round_number, round.len()));
                    match (adaptive.as_mut(), sizing.as_mut()) {
                        // A fixed-spp guided job's rounds follow its learning rounds
                        // (checked when its guides are rebuilt).
                        (None, _) if guiding.is_some() => {}
                        (Some(a), _) => {
                            let ranges: Vec<_> = round.iter().map(|u| (u.tile, u.samples.clone())).collect();
                            a.planner
                                .replay_round(&ranges)
                                .map_err(|e| format!("stored unit on an unknown tile: {e}"))?;
                        }
                        // A sized job's one stored round is the rest of its image.
                        (None, Some(s)) if !s.rest_planned => s.rest_planned = true,
                        _ => return Err("a stored round the job cannot have".into()),
                    }
                } else {
                    break;
                }
            }
            if rounds.peek().is_some() || splits.peek().is_some() {
                return Err("stored rounds or cuts out of order".into());
            }
        }
        let n = units.len();
        if let Some(g) = guiding.as_mut() {
            g.unit_round = unit_round;
        }
        // A job that ended needs neither its rounds nor its sums again.
        let adaptive = if state.is_final() { None } else { adaptive };
        let mut job = Job::new(id.clone(), seq, spec, files, units, adaptive, self.clock.now());
        job.sizing = sizing;
        job.guiding = if state.is_final() { None } else { guiding };
        job.state = state;
        job.error = error;
        // Retention counts from the restart for jobs that ended before it.
        job.finished = state.is_final().then(|| self.clock.now());
        job.unrecorded.clear();
        if !job.state.is_final() {
            for &u in &committed {
                let u = u as usize;
                if u >= n || job.unit_state[u] == UnitState::Done {
                    continue;
                }
                let expect = job.expected_block(u);
                let whole = match job.accum.is_some() {
                    // Merged now, so it must be the unit's block with sums it can hold.
                    true => partial(u as u32)
                        .and_then(|b| {
                            let bounds = job.partial_bounds(u, job.units[u].samples.end);
                            (b.rect == expect).then_some(()).ok_or("wrong block")?;
                            b.check_plausible(&bounds).map_err(|e| e.to_string())?;
                            Ok(b)
                        })
                        .map(|b| job.accum.as_mut().unwrap().merge(&b))
                        .map_err(|e| e.to_string()),
                    // Only its presence matters now; it is read when the image is made.
                    false => present(u as u32, expect).then_some(()).ok_or_else(|| "missing or truncated".to_string()),
                };
                if let Err(e) = whole {
                    tracing::warn!(job = %id, unit = u, error = %e, "committed unit's partial is damaged; it will be rendered again");
                    continue;
                }
                job.unit_state[u] = UnitState::Done;
                job.units_done += 1;
                job.samples_done += job.unit_samples(u);
            }
            if job.guiding.is_some() {
                let files = super::guiding::restore_guides(&mut job, guide_stats)?;
                self.restored_files.extend(files);
            }
            if let Some(a) = job.adaptive.as_mut() {
                a.samples_at_start = job.samples_done;
            }
            job.requeued = (0..n).filter(|&u| job.unit_state[u] == UnitState::Pending).collect();
            job.cursor = n;
            // A sized job whose pilot is in but not its rest is sized by `resume_settled`.
            // A guided one by `resume_settled` too (its next guide may be due).
            if job.settled() && job.adaptive.is_none() && !job.awaits_rest() && job.guiding.is_none() {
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
