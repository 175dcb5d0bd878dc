//! Handing units out and taking results back: leases, heartbeats, expiry, partials,
//! failures and cancelling.

use super::{Committed, FarmState, JobState, Reject, UnitRef, UnitState};
use crate::model::{LeaseGrant, PartialMeta};
use crate::plan::UnitSpec;
use kestrel_core::film::{Block, Rect};
use kestrel_core::guiding::GuideStats;
use std::time::Duration;

impl FarmState {
    /// The next unit for this worker: highest priority first, then first submitted.
    pub fn lease(&mut self, worker: &str) -> Result<Option<LeaseGrant>, Reject> {
        let w = self.seen(worker)?;
        if w.quarantined || w.draining {
            return Ok(None);
        }
        let mut order: Vec<(i32, u64)> =
            self.jobs.values().filter(|j| j.state.is_live()).map(|j| (-j.spec.schedule.priority, j.seq)).collect();
        order.sort_unstable();
        let others: Vec<String> = self.others(worker).into_iter().cloned().collect();
        let others: Vec<&String> = others.iter().collect();
        let deadline = self.clock.now() + Duration::from_secs_f64(self.config.lease_seconds);
        for (_, seq) in order {
            let job = self.jobs.get_mut(&seq).expect("listed");
            let Some(ui) = job.next_pending(worker, &others) else { continue };
            let lease = self.next_lease;
            self.next_lease += 1;
            job.unit_state[ui] = UnitState::Leased { lease, worker: worker.to_string(), deadline };
            job.attempts[ui] += 1;
            job.state = JobState::Running;
            self.leases.insert(lease, UnitRef { job: seq, unit: ui });
            self.counters.leases_granted += 1;
            tracing::info!(job = %job.id, unit = ui, lease, worker, attempt = job.attempts[ui], "unit leased");
            return Ok(Some(LeaseGrant {
                lease_id: lease,
                job_id: job.id.clone(),
                unit: job.units[ui].clone(),
                spec: job.spec.clone(),
                files: job.files.clone(),
                deadline_seconds: self.config.lease_seconds,
                guide_rounds: job.unit_guide_files(ui),
            }));
        }
        Ok(None)
    }

    /// The unit a lease currently holds, if `worker` holds it.
    fn held(&self, lease: u64, worker: &str) -> Option<UnitRef> {
        let r = *self.leases.get(&lease)?;
        match &self.jobs.get(&r.job)?.unit_state[r.unit] {
            UnitState::Leased { lease: l, worker: w, .. } if *l == lease && w == worker => Some(r),
            _ => None,
        }
    }

    /// Check a partial's header against its lease before its payload is read. Returns
    /// the block its payload must cover.
    pub fn check_header(&self, h: &PartialMeta) -> Result<Rect, Reject> {
        let r = self.held(h.lease_id, &h.worker_id).ok_or(Reject::StaleLease(h.lease_id))?;
        let job = &self.jobs[&r.job];
        if job.id != h.job_id || r.unit as u32 != h.unit_index {
            return Err(Reject::Invalid(format!(
                "lease {} is for {} unit {}, not {} unit {}",
                h.lease_id, job.id, r.unit, h.job_id, h.unit_index
            )));
        }
        let expect = job.expected_block(r.unit);
        if h.block != expect {
            return Err(Reject::Invalid(format!("block {:?}, expected {expect:?}", h.block)));
        }
        let u = &job.units[r.unit];
        let end = h.sample_end.unwrap_or(u.samples.end);
        if end <= u.samples.start || end > u.samples.end {
            return Err(Reject::Invalid(format!(
                "samples up to {end}, outside the unit's {}..{}",
                u.samples.start, u.samples.end
            )));
        }
        let samples = u.tile.area() * (end - u.samples.start);
        if h.samples != samples {
            return Err(Reject::Invalid(format!("{} samples, expected {samples}", h.samples)));
        }
        if Some(h.payload_bytes) != kestrel_core::film::wire::payload_bytes(expect.area(), job.spec.alpha) {
            return Err(Reject::Invalid(format!(
                "payload of {} bytes for a {}x{} block",
                h.payload_bytes, expect.w, expect.h
            )));
        }
        let most = job.unit_guide(r.unit).map_or(0, |g| kestrel_core::guiding::wire::max_bytes(&g));
        if (most > 0) != (h.guide_stats_bytes > 0) || h.guide_stats_bytes > most {
            return Err(Reject::Invalid(format!(
                "{} bytes of guide statistics for a unit that takes {}",
                h.guide_stats_bytes,
                if most > 0 { format!("1 to {most}") } else { "none".into() }
            )));
        }
        Ok(expect)
    }

    /// Check a decoded partial's sums (and a guided unit's statistics, still encoded)
    /// before it is made durable. An invalid one sends its unit back to be rendered again
    /// (a failed attempt). Returns the statistics decoded.
    pub fn validate_partial(
        &mut self,
        h: &PartialMeta,
        block: &Block,
        guide_stats: &[u8],
    ) -> Result<Option<GuideStats>, Reject> {
        let checked = self.check_header(h).and_then(|_| {
            let r = self.leases[&h.lease_id];
            let job = &self.jobs[&r.job];
            let bounds = job.partial_bounds(r.unit, h.sample_end.unwrap_or(job.units[r.unit].samples.end));
            block.check_plausible(&bounds).map_err(|e| Reject::Invalid(e.to_string()))?;
            let Some(guide) = job.unit_guide(r.unit) else { return Ok(None) };
            let invalid = |e: kestrel_core::guiding::wire::StatsError| Reject::Invalid(e.to_string());
            let stats = kestrel_core::guiding::wire::decode(guide_stats, &guide).map_err(invalid)?;
            kestrel_core::guiding::wire::check_plausible(&stats, &guide, h.samples).map_err(invalid)?;
            Ok(Some(stats))
        });
        match &checked {
            Err(Reject::Invalid(why)) => {
                self.counters.partials_rejected += 1;
                self.fail(&h.worker_id, h.lease_id, &format!("invalid partial: {why}"))
            }
            Err(_) => {}
            Ok(_) => {
                let r = self.leases[&h.lease_id];
                self.jobs.get_mut(&r.job).unwrap().samples_received += h.samples;
            }
        }
        checked
    }

    /// A drained worker's partial covers its unit only up to `h.sample_end`: the unit
    /// is cut there and the rest becomes a new unit, not leasable until the cut is
    /// recorded. Returns (unit, cut, new unit), or None if the partial covers it all.
    pub fn split_unit(&mut self, h: &PartialMeta) -> Result<Option<(u32, u64, u32)>, Reject> {
        self.check_header(h)?;
        let r = self.leases[&h.lease_id];
        let job = self.jobs.get_mut(&r.job).unwrap();
        let Some(at) = h.sample_end.filter(|&at| at < job.units[r.unit].samples.end) else { return Ok(None) };
        let new = job.units.len() as u32;
        let u = &mut job.units[r.unit];
        let rest = UnitSpec { index: new, tile: u.tile, samples: at..u.samples.end };
        u.samples.end = at;
        job.extend(std::slice::from_ref(&rest));
        tracing::info!(job = %job.id, unit = r.unit, at, new, "unit cut short by a draining worker");
        Ok(Some((r.unit as u32, at, new)))
    }

    /// Commit a unit's partial: validate, merge exactly, mark done. A stale result is
    /// dropped; an invalid one sends its unit back to be rendered again (a failed attempt).
    pub fn complete(&mut self, h: &PartialMeta, block: &Block, guide_stats: &[u8]) -> Result<Committed, Reject> {
        let stats = self.validate_partial(h, block, guide_stats)?;
        self.complete_validated(h, block, stats.as_ref())
    }

    /// `complete` for a partial that passed `validate_partial` and is durable (its sums
    /// cannot have changed; the lease is checked again, it may have lapsed meanwhile).
    /// A guided unit's statistics are merged here, so exactly once per committed unit.
    pub fn complete_validated(
        &mut self,
        h: &PartialMeta,
        block: &Block,
        guide_stats: Option<&GuideStats>,
    ) -> Result<Committed, Reject> {
        self.check_header(h)?;
        let job = &self.jobs[&self.leases[&h.lease_id].job];
        let unit = self.leases[&h.lease_id].unit;
        if let Some(g) = job.guiding.as_ref() {
            // Its round is the one being rendered (no later round is planned before this
            // one settles), and its statistics are of that round's guide.
            let fits = guide_stats.is_some_and(|s| s.fits(&g.guides[g.current_round()]));
            if g.unit_round[unit] as usize != g.current_round() || !fits || g.learning {
                return Err(Reject::Invalid("guide statistics of another round".into()));
            }
        }
        let r = self.leases.remove(&h.lease_id).expect("checked");
        self.count_unit(&h.worker_id, h.samples, h.render_seconds);
        let job = self.jobs.get_mut(&r.job).expect("checked");
        if let Some(accum) = job.accum.as_mut() {
            accum.merge(block);
        }
        if let (Some(g), Some(s)) = (job.guiding.as_mut(), guide_stats) {
            g.current.merge(s);
        }
        job.unit_state[r.unit] = UnitState::Done;
        job.units_done += 1;
        job.samples_done += h.samples;
        self.counters.units_committed += 1;
        self.counters.samples_committed += h.samples;
        if h.render_seconds.is_finite() && h.render_seconds > 0.0 {
            job.measured.samples += h.samples;
            job.measured.seconds += h.render_seconds;
        }
        tracing::info!(
            job = %job.id,
            unit = r.unit,
            lease = h.lease_id,
            worker = %h.worker_id,
            samples = h.samples,
            render_seconds = h.render_seconds,
            "unit committed"
        );
        if job.settled() {
            return Ok(match self.advance(r.job) {
                super::Advance::Complete(id) => Committed::JobComplete(id),
                round => Committed::Round(round),
            });
        }
        Ok(Committed::Unit)
    }

    /// A draining worker gives a unit back unrendered: requeued, not a failure.
    pub fn release(&mut self, worker: &str, lease: u64) {
        let Some(r) = self.held(lease, worker) else { return };
        self.leases.remove(&lease);
        let job = self.jobs.get_mut(&r.job).unwrap();
        job.attempts[r.unit] = job.attempts[r.unit].saturating_sub(1);
        job.requeue(r.unit);
        tracing::info!(job = %job.id, unit = r.unit, lease, worker, "unit given back by a draining worker");
    }

    /// A worker reports that it could not render a unit (or its partial was refused).
    pub fn fail(&mut self, worker: &str, lease: u64, error: &str) {
        let Some(r) = self.held(lease, worker) else { return };
        self.leases.remove(&lease);
        self.count_failure(worker);
        let (max, now) = (self.config.max_attempts, self.clock.now());
        let job = self.jobs.get_mut(&r.job).expect("held");
        let ui = r.unit;
        if !job.failed_on[ui].iter().any(|w| w == worker) {
            job.failed_on[ui].push(worker.to_string());
        }
        tracing::warn!(job = %job.id, unit = ui, lease, worker, error, attempt = job.attempts[ui], "unit failed");
        if job.attempts[ui] >= max {
            job.state = JobState::Failed;
            job.error = format!("unit {ui} failed {} times; last error (from {worker}): {error}", job.attempts[ui]);
            job.finished = Some(now);
            self.failed_jobs.push((job.id.clone(), job.error.clone()));
            self.release_job(r.job);
        } else {
            job.requeue(ui);
            self.counters.units_retried += 1;
        }
    }

    /// Renew the deadlines of a worker's leases; returns the leases it should drop and
    /// whether it should drain.
    pub fn heartbeat(&mut self, worker: &str, leases: &[u64]) -> Result<(Vec<u64>, bool), Reject> {
        let drain = self.seen(worker)?.draining;
        let deadline = self.clock.now() + Duration::from_secs_f64(self.config.lease_seconds);
        let mut revoked = Vec::new();
        for &l in leases {
            match self.held(l, worker) {
                Some(r) => {
                    if let UnitState::Leased { deadline: d, .. } =
                        &mut self.jobs.get_mut(&r.job).unwrap().unit_state[r.unit]
                    {
                        *d = deadline;
                    }
                }
                None => revoked.push(l),
            }
        }
        Ok((revoked, drain))
    }

    /// Hand back units whose lease deadline passed. Returns how many.
    pub fn expire(&mut self) -> usize {
        let now = self.clock.now();
        let expired: Vec<(u64, UnitRef)> = self
            .leases
            .iter()
            .filter(|(_, r)| matches!(&self.jobs[&r.job].unit_state[r.unit], UnitState::Leased { deadline, .. } if *deadline <= now))
            .map(|(&l, &r)| (l, r))
            .collect();
        for &(l, r) in &expired {
            self.leases.remove(&l);
            let job = self.jobs.get_mut(&r.job).unwrap();
            if let UnitState::Leased { worker, .. } = &job.unit_state[r.unit] {
                tracing::warn!(job = %job.id, unit = r.unit, lease = l, worker = %worker, "lease expired, unit re-queued");
            }
            job.requeue(r.unit);
        }
        self.counters.leases_expired += expired.len() as u64;
        expired.len()
    }

    /// Every lease held by a worker goes back to the queue (its connection broke).
    pub fn drop_worker_leases(&mut self, worker: &str) -> usize {
        let held: Vec<u64> = self.leases.keys().copied().filter(|&l| self.held(l, worker).is_some()).collect();
        for l in &held {
            let r = self.leases.remove(l).unwrap();
            let job = self.jobs.get_mut(&r.job).unwrap();
            job.requeue(r.unit);
            tracing::warn!(job = %job.id, unit = r.unit, lease = l, worker, "lease dropped with its worker, unit re-queued");
        }
        self.counters.leases_dropped += held.len() as u64;
        held.len()
    }

    /// A job that ended early gives back every lease it had out.
    fn release_job(&mut self, seq: u64) {
        self.leases.retain(|_, r| r.job != seq);
        let job = self.jobs.get_mut(&seq).unwrap();
        for u in 0..job.unit_state.len() {
            if matches!(job.unit_state[u], UnitState::Leased { .. }) {
                job.requeue(u);
            }
        }
    }

    /// Change a job's priority; returns its spec and files to record.
    pub fn set_priority(
        &mut self,
        id: &str,
        priority: i32,
    ) -> Result<(kestrel_core::job::JobSpec, std::sync::Arc<[crate::model::BundleFile]>), Reject> {
        let job = self.job_mut(id).ok_or_else(|| Reject::UnknownJob(id.into()))?;
        if job.state.is_final() {
            return Err(Reject::BadJob(format!("job {id} is {}", job.state.name())));
        }
        std::sync::Arc::make_mut(&mut job.spec).schedule.priority = priority;
        tracing::info!(job = id, priority, "priority changed");
        Ok((job.spec.as_ref().clone(), job.files.clone()))
    }

    /// Cancel a job; false if it had ended already.
    pub fn cancel(&mut self, id: &str) -> Result<bool, Reject> {
        let now = self.clock.now();
        let seq = *self.ids.get(id).ok_or_else(|| Reject::UnknownJob(id.into()))?;
        let job = self.jobs.get_mut(&seq).unwrap();
        if job.state.is_final() {
            return Ok(false);
        }
        job.state = JobState::Cancelled;
        job.finished = Some(now);
        self.release_job(seq);
        tracing::info!(job = id, "job cancelled");
        Ok(true)
    }
}
