//! The HTTP API under `/api`: small handlers, typed extractors, one error type.

use super::error::{ApiError, ApiResult, ErrorBody};
use super::extract::{uuid_or_404, Id, JobId, JsonBody};
use crate::files::{FrameReader, JobFiles};
use crate::store::{now_ms, JobKind, JobRow, JobStatus, NewJob};
use crate::AppState;
use axum::body::Body;
use axum::extract::{Path, Query, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use dlsm::Spec;
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

/// A job as the API shows it.
#[derive(Serialize, ToSchema)]
pub struct JobView {
    pub id: String,
    /// `run`, or `calibration` (many runs; its result is at `/api/calibrations/{id}`).
    pub kind: JobKind,
    pub status: JobStatus,
    /// 0–1.
    pub progress: f64,
    pub step: i64,
    pub created_ms: i64,
    pub elapsed_s: Option<f64>,
    pub eta_s: Option<f64>,
    pub error: Option<String>,
    /// Frames stored so far (`/frames/{n}` for n below it).
    pub frames: i64,
    /// Times the job was started (more than 1 after a restart or a dead worker).
    pub attempts: i64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sweep_id: Option<String>,
}

impl From<&JobRow> for JobView {
    fn from(j: &JobRow) -> JobView {
        let elapsed_s = j
            .started_ms
            .map(|s| (j.finished_ms.unwrap_or_else(now_ms) - s).max(0) as f64 / 1e3);
        JobView {
            id: j.id.clone(),
            kind: j.kind,
            status: j.status,
            progress: if j.status == JobStatus::Done {
                1.0
            } else {
                j.progress
            },
            step: j.step,
            created_ms: j.created_ms,
            elapsed_s,
            eta_s: match j.status {
                JobStatus::Running => j.eta_s,
                JobStatus::Queued => None,
                _ => Some(0.0),
            },
            error: j.error.clone(),
            frames: j.frames,
            attempts: j.attempts,
            sweep_id: j.sweep_id.clone(),
        }
    }
}

/// One job as `GET /api/jobs/{id}` shows it: the job, and the spec it was submitted with (for a
/// calibration, the `spec` of its request). The list and the other answers leave the spec out (a
/// spec can be as large as a request body, and a page of jobs holds up to 500).
#[derive(Serialize, ToSchema)]
pub struct JobDetail {
    #[serde(flatten)]
    pub job: JobView,
    /// The spec as it was submitted (its JSON, defaults not filled in): a watch link needs no
    /// more than the job's id.
    #[schema(value_type = Object)]
    pub spec: serde_json::Value,
}

impl JobDetail {
    fn of(row: &JobRow) -> ApiResult<JobDetail> {
        let spec = serde_json::from_str(&row.spec).map_err(|e| {
            ApiError::Internal(format!(
                "the stored spec of job {} is not JSON: {e}",
                row.id
            ))
        })?;
        Ok(JobDetail {
            job: JobView::from(row),
            spec,
        })
    }
}

#[derive(Serialize, ToSchema)]
pub struct Created {
    pub id: String,
    pub status: JobStatus,
}

#[derive(Serialize, ToSchema)]
pub struct JobPage {
    pub jobs: Vec<JobView>,
    pub total: i64,
    pub limit: i64,
    pub offset: i64,
}

#[derive(Deserialize, IntoParams)]
pub struct PageQuery {
    /// Jobs per page (1–500, default 50).
    pub limit: Option<i64>,
    pub offset: Option<i64>,
}

/// Parse and validate a spec under the server's limits (422 with the fields otherwise).
pub fn checked_spec(text: &str, state: &AppState) -> ApiResult<Spec> {
    let spec = Spec::from_json(text)?;
    spec.validate(&state.config.limits.core())?;
    Ok(spec)
}

/// New work is refused (503 with `Retry-After`) while the server shuts down or its queue is
/// full: it does not accept work it will not run.
pub async fn check_queue_room(state: &AppState, more: u64) -> ApiResult<()> {
    if state.shutdown.is_cancelled() {
        return Err(ApiError::Unavailable(
            "the server is shutting down: submit the job again once it is back".into(),
        ));
    }
    let queued = state.store.count_queued().await? as u64;
    let max = state.config.limits.max_queued_jobs;
    if queued + more > max {
        return Err(ApiError::Unavailable(format!(
            "the queue is full: {queued} jobs queued, at most {max}{}; try again later",
            if more > 1 {
                format!(" (this request adds {more})")
            } else {
                String::new()
            }
        )));
    }
    Ok(())
}

/// The job's row; `id` was checked to be a UUID (the path's [`JobId`]).
pub async fn job_row(state: &AppState, id: &str) -> ApiResult<JobRow> {
    state
        .store
        .job(id)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("job {id}")))
}

/// A calibration has no frames, curves or stream of its own (its trials are runs it does not
/// keep): 409 pointing at its result.
pub fn one_run(job: &JobRow, what: &str) -> ApiResult<()> {
    match job.kind {
        JobKind::Run => Ok(()),
        JobKind::Calibration => Err(ApiError::Conflict(format!(
            "job {} is a calibration: it has no {what}; its trials and result are at \
             /api/calibrations/{}",
            job.id, job.id
        ))),
    }
}

fn finished_result(job: &JobRow, what: &str) -> ApiResult<()> {
    match job.status {
        JobStatus::Done => Ok(()),
        s => Err(ApiError::Conflict(format!(
            "job {} is {}: its {what} exists only once it is done",
            job.id,
            s.as_str()
        ))),
    }
}

/// Submit a job: the same JSON spec as `dlsm run`.
#[utoipa::path(post, path = "/api/jobs", tag = "jobs",
    request_body(content = Object, description = "A spec, as for `dlsm run`", content_type = "application/json"),
    responses(
        (status = 201, description = "Accepted and stored", body = Created, headers(("Location" = String))),
        (status = 400, description = "Malformed JSON", body = ErrorBody),
        (status = 413, description = "Body too large", body = ErrorBody),
        (status = 415, description = "Not `Content-Type: application/json`", body = ErrorBody),
        (status = 422, description = "Invalid spec, with the fields", body = ErrorBody),
        (status = 503, description = "Queue full or shutting down (`Retry-After`)", body = ErrorBody)))]
pub async fn create_job(
    State(state): State<AppState>,
    JsonBody { text, .. }: JsonBody,
) -> ApiResult<Response> {
    checked_spec(&text, &state)?;
    check_queue_room(&state, 1).await?;
    let id = uuid::Uuid::new_v4().to_string();
    // The spec text itself is stored, so the run parses exactly what `dlsm run` would.
    state
        .store
        .insert_jobs(&[NewJob::run(id.clone(), text)])
        .await?;
    state.runner.wake.notify_one();
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, format!("/api/jobs/{id}"))],
        Json(Created {
            id,
            status: JobStatus::Queued,
        }),
    )
        .into_response())
}

/// Jobs, newest first.
#[utoipa::path(get, path = "/api/jobs", tag = "jobs", params(PageQuery),
    responses((status = 200, body = JobPage)))]
pub async fn list_jobs(
    State(state): State<AppState>,
    Query(q): Query<PageQuery>,
) -> ApiResult<Json<JobPage>> {
    let limit = q.limit.unwrap_or(50).clamp(1, 500);
    let offset = q.offset.unwrap_or(0).max(0);
    let rows = state.store.list_jobs(None, limit, offset).await?;
    Ok(Json(JobPage {
        jobs: rows.iter().map(JobView::from).collect(),
        total: state.store.count_jobs(None).await?,
        limit,
        offset,
    }))
}

/// A job's status, progress and timing, and the spec it was submitted with.
#[utoipa::path(get, path = "/api/jobs/{id}", tag = "jobs", params(("id" = String, Path)),
    responses((status = 200, body = JobDetail), (status = 404, body = ErrorBody)))]
pub async fn get_job(
    State(state): State<AppState>,
    Id(id, _): JobId,
) -> ApiResult<Json<JobDetail>> {
    Ok(Json(JobDetail::of(&job_row(&state, &id).await?)?))
}

/// Cancel a queued or running job.
#[utoipa::path(delete, path = "/api/jobs/{id}", tag = "jobs", params(("id" = String, Path)),
    responses((status = 200, body = JobView), (status = 404, body = ErrorBody),
        (status = 409, description = "Already finished", body = ErrorBody)))]
pub async fn cancel_job(
    State(state): State<AppState>,
    Id(id, _): JobId,
) -> ApiResult<Json<JobView>> {
    let job = job_row(&state, &id).await?;
    if job.status.is_finished() {
        return Err(ApiError::Conflict(format!(
            "job {id} is already {}",
            job.status.as_str()
        )));
    }
    state.store.cancel(&id).await?;
    // A job running here stops within one batch; elsewhere at its worker's next heartbeat.
    state.runner.live.cancel(&id);
    Ok(Json(JobView::from(&job_row(&state, &id).await?)))
}

/// The `summary.json` of a finished job (as `dlsm run` writes it).
#[utoipa::path(get, path = "/api/jobs/{id}/summary", tag = "results", params(("id" = String, Path)),
    responses((status = 200, body = Object), (status = 404, body = ErrorBody),
        (status = 409, description = "Not done", body = ErrorBody)))]
pub async fn job_summary(State(state): State<AppState>, Id(id, _): JobId) -> ApiResult<Response> {
    let job = job_row(&state, &id).await?;
    let text = state.store.summary(&id).await?;
    match text {
        Some(t) => Ok(([(header::CONTENT_TYPE, "application/json")], t).into_response()),
        None => {
            finished_result(&job, "summary")?;
            Err(ApiError::NotFound(format!("summary of job {id}")))
        }
    }
}

/// The recorded curves of a finished job as CSV (columns with units).
#[utoipa::path(get, path = "/api/jobs/{id}/curves.csv", tag = "results", params(("id" = String, Path)),
    responses((status = 200, content_type = "text/csv", body = String), (status = 404, body = ErrorBody),
        (status = 409, body = ErrorBody)))]
pub async fn job_curves(State(state): State<AppState>, Id(id, _): JobId) -> ApiResult<Response> {
    let job = job_row(&state, &id).await?;
    one_run(&job, "curves")?;
    finished_result(&job, "curves")?;
    let text = state
        .store
        .curves_csv(&id)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("curves of job {id}")))?;
    Ok(([(header::CONTENT_TYPE, "text/csv")], text).into_response())
}

/// Frame `n` as a keyframe in the core's binary encoding (docs/stream.md).
#[utoipa::path(get, path = "/api/jobs/{id}/frames/{n}", tag = "results",
    params(("id" = String, Path), ("n" = u64, Path, description = "0 ≤ n < frames")),
    responses((status = 200, content_type = "application/octet-stream", body = Vec<u8>),
        (status = 404, body = ErrorBody)))]
pub async fn job_frame(
    State(state): State<AppState>,
    Path((id, n)): Path<(String, String)>,
) -> ApiResult<Response> {
    uuid_or_404(&id, "job")?;
    let job = job_row(&state, &id).await?;
    one_run(&job, "frames")?;
    let n: u64 = n
        .parse()
        .map_err(|_| ApiError::NotFound(format!("frame {n} of job {id}")))?;
    if n >= job.frames as u64 {
        return Err(ApiError::NotFound(format!(
            "frame {n} of job {id} (it has {} frames)",
            job.frames
        )));
    }
    let files = JobFiles::new(&state.config.jobs_dir(), &id);
    let bytes = tokio::task::spawn_blocking(move || -> std::io::Result<Vec<u8>> {
        Ok(FrameReader::open(&files)?.snapshot(n)?.encode_keyframe())
    })
    .await
    .map_err(|e| ApiError::Internal(e.to_string()))??;
    Ok(([(header::CONTENT_TYPE, "application/octet-stream")], bytes).into_response())
}

/// A ParaView series (.vtp per frame and frames.pvd) of a finished job, zipped.
#[utoipa::path(get, path = "/api/jobs/{id}/vtk.zip", tag = "results", params(("id" = String, Path)),
    responses((status = 200, content_type = "application/zip", body = Vec<u8>),
        (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
pub async fn job_vtk(State(state): State<AppState>, Id(id, _): JobId) -> ApiResult<Response> {
    let job = job_row(&state, &id).await?;
    one_run(&job, "VTK series")?;
    finished_result(&job, "VTK series")?;
    let files = JobFiles::new(&state.config.jobs_dir(), &id);
    let path = files.vtk_zip();
    if !path.exists() {
        let frames = job.frames as u64;
        let spec = job.spec.clone();
        tokio::task::spawn_blocking(move || crate::vtk::write_zip(&files, &spec, frames))
            .await
            .map_err(|e| ApiError::Internal(e.to_string()))??;
    }
    // Streamed from the file: the archive may be large.
    let file = tokio::fs::File::open(&path).await?;
    let body = Body::from_stream(tokio_util::io::ReaderStream::new(file));
    Ok((
        [
            (header::CONTENT_TYPE, "application/zip".to_string()),
            (
                header::CONTENT_DISPOSITION,
                format!("attachment; filename=\"{id}-vtk.zip\""),
            ),
        ],
        body,
    )
        .into_response())
}
