//! Protobuf messages to and from the coordinator's domain types, at the gRPC boundary
//! (and for the durable store, which keeps a job's header in its wire encoding).

use crate::model::{BundleFile, JobStatus, LeaseGrant, PartialMeta, Status, WorkerStatus};
use kestrel_core::job::JobSpec;
use kestrel_proto::v1;

impl From<&v1::BundleFile> for BundleFile {
    fn from(f: &v1::BundleFile) -> Self {
        BundleFile { path: f.path.clone(), sha256: f.sha256.clone(), size: f.size }
    }
}

impl From<&BundleFile> for v1::BundleFile {
    fn from(f: &BundleFile) -> Self {
        v1::BundleFile { path: f.path.clone(), sha256: f.sha256.clone(), size: f.size }
    }
}

/// A submission's header as a job and its files.
pub fn submit_header(h: &v1::SubmitHeader) -> Result<(JobSpec, Vec<BundleFile>), String> {
    let spec = h.job.as_ref().ok_or("the header has no job")?;
    let spec = JobSpec::try_from(spec).map_err(|e| e.to_string())?;
    Ok((spec, h.files.iter().map(BundleFile::from).collect()))
}

pub fn to_submit_header(spec: &JobSpec, files: &[BundleFile]) -> v1::SubmitHeader {
    v1::SubmitHeader { job: Some(spec.into()), files: files.iter().map(v1::BundleFile::from).collect() }
}

impl From<&LeaseGrant> for v1::Lease {
    fn from(l: &LeaseGrant) -> Self {
        v1::Lease {
            lease_id: l.lease_id,
            unit: Some(v1::WorkUnit {
                job_id: l.job_id.clone(),
                unit_index: l.unit.index,
                tile: Some(l.unit.tile.into()),
                sample_start: l.unit.samples.start,
                sample_end: l.unit.samples.end,
            }),
            job: Some(l.spec.as_ref().into()),
            files: l.files.iter().map(v1::BundleFile::from).collect(),
            deadline_seconds: l.deadline_seconds,
            guide_rounds: l.guide_rounds.iter().map(v1::BundleFile::from).collect(),
        }
    }
}

pub fn partial_meta(h: &v1::PartialHeader) -> Result<PartialMeta, String> {
    Ok(PartialMeta {
        worker_id: h.worker_id.clone(),
        lease_id: h.lease_id,
        job_id: h.job_id.clone(),
        unit_index: h.unit_index,
        block: h.block.ok_or("the partial names no block rectangle")?.into(),
        samples: h.samples,
        render_seconds: h.render_seconds,
        payload_bytes: h.payload_bytes,
        sample_end: (h.sample_end != 0).then_some(h.sample_end),
        guide_stats_bytes: h.guide_stats_bytes,
    })
}

impl From<JobStatus> for v1::JobStatus {
    fn from(j: JobStatus) -> Self {
        v1::JobStatus {
            job_id: j.job_id,
            state: j.state.into(),
            units_total: j.units_total,
            units_done: j.units_done,
            samples_done: j.samples_done,
            samples_total: j.samples_total,
            error: j.error,
            elapsed_seconds: j.elapsed_seconds,
            scene_path: j.scene_path,
            priority: j.priority,
            rounds: j.rounds,
            estimated_error: j.estimated_error,
            samples_received: j.samples_received,
        }
    }
}

impl From<WorkerStatus> for v1::WorkerStatus {
    fn from(w: WorkerStatus) -> Self {
        v1::WorkerStatus {
            worker_id: w.worker_id,
            name: w.name,
            threads: w.threads,
            units_done: w.units_done,
            samples_per_second: w.samples_per_second,
            seconds_since_heartbeat: w.seconds_since_heartbeat,
            state: w.state.into(),
        }
    }
}

impl From<Status> for v1::StatusResponse {
    fn from(s: Status) -> Self {
        v1::StatusResponse {
            jobs: s.jobs.into_iter().map(Into::into).collect(),
            workers: s.workers.into_iter().map(Into::into).collect(),
            jobs_total: s.jobs_total,
        }
    }
}
