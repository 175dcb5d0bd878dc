//! The dashboard: two pages (jobs and workers; one job with its image), their static
//! files embedded in the binary, JSON pushed to them as server-sent events whenever
//! the farm changes, the preview image, and the few actions an operator takes.
//!
//! - `GET /`, `GET /jobs/{id}`: the pages.
//! - `GET /api/events`: every job (newest first, at most [`JOBS_SHOWN`]) and worker.
//! - `GET /api/jobs/{id}/events`: one job, its leased tiles and its error history.
//! - `GET /api/jobs/{id}/preview.png?ev=E`: its image as it stands, 2^E exposure.
//! - `POST /api/jobs/{id}/cancel | delete`, `POST /api/jobs/{id}/priority?value=N`,
//!   `POST /api/workers/{id}/drain`.
//!
//! Events are sent when something changed, at most every [`MIN_EVENT_GAP`], and at
//! least every [`MAX_EVENT_GAP`] (heartbeat ages move on their own).

use super::{text, Http};
use crate::model::{JobStatus, JobView, Status, WorkerStatus};
use crate::state::Reject;
use axum::extract::{Path, Query, State};
use axum::http::{header, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use axum::Router;
use serde::Serialize;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const JOBS_SHOWN: u32 = 200;
const MIN_EVENT_GAP: Duration = Duration::from_millis(250);
const MAX_EVENT_GAP: Duration = Duration::from_secs(2);
/// A job's preview is encoded at most this often, whatever the number of viewers.
const MIN_ENCODE_GAP: Duration = Duration::from_millis(300);

const INDEX_HTML: &str = include_str!("assets/index.html");
const JOB_HTML: &str = include_str!("assets/job.html");
const APP_JS: &str = include_str!("assets/app.js");
const STYLE_CSS: &str = include_str!("assets/style.css");

pub fn routes() -> Router<Arc<Http>> {
    Router::new()
        .route("/", get(|| async { Html(INDEX_HTML) }))
        .route("/jobs/{id}", get(|| async { Html(JOB_HTML) }))
        .route("/static/app.js", get(|| async { ([(header::CONTENT_TYPE, "text/javascript")], APP_JS) }))
        .route("/static/style.css", get(|| async { ([(header::CONTENT_TYPE, "text/css")], STYLE_CSS) }))
        .route("/api/events", get(farm_events))
        .route("/api/jobs/{id}/events", get(job_events))
        .route("/api/jobs/{id}/preview.png", get(preview))
        .route("/api/jobs/{id}/cancel", post(cancel))
        .route("/api/jobs/{id}/delete", post(delete))
        .route("/api/jobs/{id}/priority", post(priority))
        .route("/api/workers/{id}/drain", post(drain))
}

#[derive(Serialize)]
struct JobJson<'a> {
    id: &'a str,
    state: &'a str,
    scene: &'a str,
    units_done: u32,
    units_total: u32,
    samples_done: u64,
    samples_total: u64,
    samples_per_second: f64,
    /// Seconds left at the job's rate so far (None: not running, or adaptive).
    eta_seconds: Option<f64>,
    elapsed_seconds: f64,
    priority: i32,
    adaptive: bool,
    rounds: u32,
    estimated_error: f64,
    error: &'a str,
}

impl<'a> From<&'a JobStatus> for JobJson<'a> {
    fn from(j: &'a JobStatus) -> Self {
        let rate = if j.elapsed_seconds > 0.0 { j.samples_done as f64 / j.elapsed_seconds } else { 0.0 };
        let adaptive = j.rounds > 0;
        let eta = (j.state == "running" && !adaptive && rate > 0.0)
            .then(|| j.samples_total.saturating_sub(j.samples_done) as f64 / rate);
        JobJson {
            id: &j.job_id,
            state: j.state,
            scene: &j.scene_path,
            units_done: j.units_done,
            units_total: j.units_total,
            samples_done: j.samples_done,
            samples_total: j.samples_total,
            samples_per_second: rate,
            eta_seconds: eta,
            elapsed_seconds: j.elapsed_seconds,
            priority: j.priority,
            adaptive,
            rounds: j.rounds,
            estimated_error: j.estimated_error,
            error: &j.error,
        }
    }
}

#[derive(Serialize)]
struct WorkerJson<'a> {
    id: &'a str,
    name: &'a str,
    state: &'a str,
    threads: u32,
    units_done: u32,
    samples_per_second: f64,
    seconds_since_heartbeat: f64,
}

impl<'a> From<&'a WorkerStatus> for WorkerJson<'a> {
    fn from(w: &'a WorkerStatus) -> Self {
        WorkerJson {
            id: &w.worker_id,
            name: &w.name,
            state: w.state,
            threads: w.threads,
            units_done: w.units_done,
            samples_per_second: w.samples_per_second,
            seconds_since_heartbeat: w.seconds_since_heartbeat,
        }
    }
}

fn farm_json(s: &Status) -> String {
    #[derive(Serialize)]
    struct FarmJson<'a> {
        jobs: Vec<JobJson<'a>>,
        jobs_total: u32,
        workers: Vec<WorkerJson<'a>>,
    }
    let json = FarmJson {
        jobs: s.jobs.iter().map(JobJson::from).collect(),
        jobs_total: s.jobs_total,
        workers: s.workers.iter().map(WorkerJson::from).collect(),
    };
    serde_json::to_string(&json).expect("plain data serializes")
}

fn job_json(v: &JobView) -> String {
    #[derive(Serialize)]
    struct JobViewJson<'a> {
        job: JobJson<'a>,
        width: u32,
        height: u32,
        /// [x0, y0, w, h] in image pixels.
        leased_tiles: Vec<[u32; 4]>,
        error_history: &'a [(f64, f64)],
        preview_version: Option<u64>,
    }
    let json = JobViewJson {
        job: JobJson::from(&v.status),
        width: v.width,
        height: v.height,
        leased_tiles: v.leased_tiles.iter().map(|r| [r.x0, r.y0, r.w, r.h]).collect(),
        error_history: &v.error_history,
        preview_version: v.preview_version,
    };
    serde_json::to_string(&json).expect("plain data serializes")
}

fn reject(e: Reject) -> Response {
    let code = match &e {
        Reject::UnknownJob(_) | Reject::UnknownWorker(_) => StatusCode::NOT_FOUND,
        Reject::BadJob(_) | Reject::Invalid(_) | Reject::StaleLease(_) => StatusCode::CONFLICT,
        Reject::Storage(_) => StatusCode::INTERNAL_SERVER_ERROR,
    };
    text(code, format!("{e}\n"))
}

/// Run `f` on the farm off the async runtime (it takes the state's lock, maybe disk).
async fn on_farm<T: Send + 'static>(
    http: &Arc<Http>,
    f: impl FnOnce(&crate::app::Farm) -> T + Send + 'static,
) -> Result<T, Response> {
    let farm = http.farm.clone();
    tokio::task::spawn_blocking(move || f(&farm))
        .await
        .map_err(|e| text(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))
}

/// A stream of events: `make` run whenever the farm changed (within the gaps above),
/// sent when its answer differs from the last; ends when `make` fails.
fn pushed(
    http: Arc<Http>,
    make: impl Fn(&crate::app::Farm) -> Option<String> + Send + Sync + 'static,
) -> Sse<impl futures::Stream<Item = Result<Event, std::convert::Infallible>>> {
    let make = Arc::new(make);
    let rx = http.farm.changed.subscribe();
    let stream = futures::stream::unfold((http, rx, None::<String>, true), move |(http, mut rx, last, first)| {
        let make = make.clone();
        async move {
            loop {
                if !first || last.is_some() {
                    tokio::time::sleep(MIN_EVENT_GAP).await;
                    let _ = tokio::time::timeout(MAX_EVENT_GAP, rx.changed()).await;
                }
                rx.mark_unchanged();
                let m = make.clone();
                let json = on_farm(&http, move |f| m(f)).await.ok().flatten()?;
                if last.as_deref() != Some(&json) {
                    let event = Event::default().data(json.clone());
                    return Some((Ok(event), (http, rx, Some(json), false)));
                }
            }
        }
    });
    Sse::new(stream).keep_alive(KeepAlive::default())
}

async fn farm_events(State(http): State<Arc<Http>>) -> impl IntoResponse {
    pushed(http, |f| {
        let q = crate::model::JobQuery { limit: JOBS_SHOWN, ..Default::default() };
        f.status_of(&q).ok().map(|s| farm_json(&s))
    })
}

async fn job_events(State(http): State<Arc<Http>>, Path(id): Path<String>) -> Response {
    let check = id.clone();
    match on_farm(&http, move |f| f.job_state(&check)).await {
        Ok(Ok(_)) => pushed(http, move |f| f.job_view(&id).ok().map(|v| job_json(&v))).into_response(),
        Ok(Err(e)) => reject(e),
        Err(r) => r,
    }
}

/// The last PNG encoded of a job's preview.
struct Encoded {
    exposure: f32,
    when: Instant,
    png: Arc<Vec<u8>>,
}

/// Each job's last encoded preview.
#[derive(Default)]
pub struct Previews(Mutex<HashMap<String, Encoded>>);

#[derive(serde::Deserialize)]
struct Exposure {
    #[serde(default)]
    ev: f32,
}

async fn preview(State(http): State<Arc<Http>>, Path(id): Path<String>, Query(q): Query<Exposure>) -> Response {
    let ev = if q.ev.is_finite() { q.ev.clamp(-20.0, 20.0) } else { 0.0 };
    let png = |b: Arc<Vec<u8>>| {
        ([(header::CONTENT_TYPE, "image/png"), (header::CACHE_CONTROL, "no-store")], b.as_ref().clone()).into_response()
    };
    {
        let cache = http.previews.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(e) = cache.get(&id) {
            if e.exposure == ev && e.when.elapsed() < MIN_ENCODE_GAP {
                return png(e.png.clone());
            }
        }
    }
    let job = id.clone();
    match on_farm(&http, move |f| f.preview_png(&job, ev)).await {
        Ok(Ok(Some(bytes))) => {
            let bytes = Arc::new(bytes);
            let mut cache = http.previews.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            // Jobs deleted meanwhile leave entries behind: bounded by dropping all.
            if cache.len() > 64 {
                cache.clear();
            }
            cache.insert(id, Encoded { exposure: ev, when: Instant::now(), png: bytes.clone() });
            png(bytes)
        }
        Ok(Ok(None)) => text(StatusCode::NOT_FOUND, "no partial of this job has arrived yet\n"),
        Ok(Err(e)) => reject(e),
        Err(r) => r,
    }
}

/// Run an action on the farm and answer with `done(its result)` or its refusal.
async fn act<T: Send + 'static>(
    http: &Arc<Http>,
    f: impl FnOnce(&crate::app::Farm) -> Result<T, Reject> + Send + 'static,
    done: impl FnOnce(T) -> &'static str,
) -> Response {
    match on_farm(http, f).await {
        Ok(Ok(v)) => text(StatusCode::OK, done(v)),
        Ok(Err(e)) => reject(e),
        Err(r) => r,
    }
}

async fn cancel(State(http): State<Arc<Http>>, Path(id): Path<String>) -> Response {
    act(&http, move |f| f.cancel(&id), |c| if c { "cancelled\n" } else { "already finished\n" }).await
}

async fn delete(State(http): State<Arc<Http>>, Path(id): Path<String>) -> Response {
    act(&http, move |f| f.delete(&id), |()| "deleted\n").await
}

#[derive(serde::Deserialize)]
struct Priority {
    value: i32,
}

async fn priority(State(http): State<Arc<Http>>, Path(id): Path<String>, Query(p): Query<Priority>) -> Response {
    act(&http, move |f| f.set_priority(&id, p.value), |()| "priority set\n").await
}

async fn drain(State(http): State<Arc<Http>>, Path(id): Path<String>) -> Response {
    act(&http, move |f| f.drain(&id), |()| "draining\n").await
}
