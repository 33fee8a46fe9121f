//! Calibrations: find ϑ and ξ of a beam spec's quasi-brittle law so that its run hits a target
//! peak load and CMOD at the peak (`dlsm calibrate`, the search of [`dlsm::calibrate`]).
//!
//! A calibration is a job like any other (a row of `jobs` of kind `calibration`): queued,
//! claimed under a lease, cancelled and given back on a graceful stop as a run is; its runner
//! does the trials one after another on the job's thread, each a full run of the spec, and
//! writes the trials so far to the row after each one. Its result (`summary`) is the search's
//! [`Calibration`] as JSON.

use super::error::{ApiError, ApiResult, ErrorBody};
use super::extract::{invalid, object_body, CalibrationId, Id, JsonBody};
use super::jobs::{check_queue_room, checked_spec, job_row, PageQuery};
use crate::jobs::calibrate::Request;
use crate::store::{now_ms, JobKind, JobRow, JobStatus, NewJob};
use crate::AppState;
use axum::extract::{Query, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use dlsm::calibrate::{with_factors, Options, Targets};
use dlsm::spec::FieldError;
use dlsm::Spec;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use utoipa::ToSchema;

/// The body of `POST /api/calibrations`, as sent; [`parse_request`] checks it.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
struct CalibrationBody {
    #[serde(default)]
    spec: Option<Value>,
    #[serde(default)]
    target_peak_load_kN: Option<f64>,
    #[serde(default)]
    target_cmod_at_peak_mm: Option<f64>,
    #[serde(default)]
    start: Option<FactorsBody>,
    #[serde(default)]
    bounds: Option<BoundsBody>,
    #[serde(default)]
    tolerance: Option<f64>,
    #[serde(default)]
    max_trials: Option<u64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FactorsBody {
    #[serde(default)]
    theta: Option<f64>,
    #[serde(default)]
    xi: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BoundsBody {
    #[serde(default)]
    theta: Option<[f64; 2]>,
    #[serde(default)]
    xi: Option<[f64; 2]>,
}

/// Spec errors name their field under `spec.` (the body's field).
fn under_spec(e: ApiError) -> ApiError {
    match e {
        ApiError::InvalidSpec(mut errs) => {
            for f in &mut errs {
                f.field = format!("spec.{}", f.field);
            }
            ApiError::InvalidSpec(errs)
        }
        other => other,
    }
}

/// A positive number, when given.
fn positive(v: Option<f64>, field: &str) -> ApiResult<Option<f64>> {
    match v {
        Some(x) if !(x > 0.0 && x.is_finite()) => {
            Err(invalid(field, format!("must be positive; got {x}")))
        }
        x => Ok(x),
    }
}

/// `[low, high]` with 0 < low < high, when given.
fn bounds(v: Option<[f64; 2]>, field: &str) -> ApiResult<Option<(f64, f64)>> {
    match v {
        None => Ok(None),
        Some([lo, hi]) if lo > 0.0 && lo < hi && hi.is_finite() => Ok(Some((lo, hi))),
        Some([lo, hi]) => Err(invalid(
            field,
            format!("must be [low, high] with 0 < low < high; got [{lo}, {hi}]"),
        )),
    }
}

/// Parse and check a calibration request: the spec's text (as stored and run), the spec, and
/// what the runner needs. Every refusal is 422 naming its field: the body's shape is checked as
/// a spec's is ([`dlsm::error::from_json_named`]), then its values.
pub fn parse_request(sent: &JsonBody, state: &AppState) -> ApiResult<(String, Spec, Request)> {
    object_body(
        sent,
        "must be an object with `spec`, `target_peak_load_kN` and `target_cmod_at_peak_mm`",
    )?;
    let body: CalibrationBody = dlsm::error::from_json_named(&sent.text, "body", &[])?;
    let spec_value = body
        .spec
        .filter(|v| v.is_object())
        .ok_or_else(|| invalid("spec", "required: a spec object as for POST /api/jobs"))?;
    let targets = Targets {
        peak_load_kN: positive(body.target_peak_load_kN, "target_peak_load_kN")?
            .ok_or_else(|| invalid("target_peak_load_kN", "required: the target peak load, kN"))?,
        cmod_at_peak_mm: positive(body.target_cmod_at_peak_mm, "target_cmod_at_peak_mm")?
            .ok_or_else(|| {
                invalid(
                    "target_cmod_at_peak_mm",
                    "required: the target CMOD at the peak, mm",
                )
            })?,
    };
    let d = Options::default();
    let (bt, bx) = body.bounds.map(|b| (b.theta, b.xi)).unwrap_or_default();
    let theta_bounds = bounds(bt, "bounds.theta")?.unwrap_or(d.theta_bounds);
    let xi_bounds = bounds(bx, "bounds.xi")?.unwrap_or(d.xi_bounds);
    let (st, sx) = body.start.map(|f| (f.theta, f.xi)).unwrap_or_default();
    let start = (
        positive(st, "start.theta")?.unwrap_or(d.start.0),
        positive(sx, "start.xi")?.unwrap_or(d.start.1),
    );
    for (field, v, (lo, hi)) in [
        ("start.theta", start.0, theta_bounds),
        ("start.xi", start.1, xi_bounds),
    ] {
        if v < lo || v > hi {
            return Err(invalid(
                field,
                format!("{v} is outside the bounds [{lo}, {hi}]"),
            ));
        }
    }
    let tolerance = positive(body.tolerance, "tolerance")?.unwrap_or(d.tolerance);
    if tolerance >= 1.0 {
        return Err(invalid(
            "tolerance",
            format!("must be below 1 (a relative error); got {tolerance}"),
        ));
    }
    let max = state.config.limits.max_calibration_trials;
    let max_trials = match body.max_trials {
        None => d.max_trials,
        Some(n) if n >= 1 && n <= max as u64 => n as usize,
        Some(n) => {
            return Err(invalid(
                "max_trials",
                format!("must be a whole number from 1 to {max} (the server's limit); got {n}"),
            ))
        }
    };
    let text = spec_value.to_string();
    let spec = checked_spec(&text, state).map_err(under_spec)?;
    let limits = state.config.limits.core();
    dlsm::calibrate::check_spec(&spec, &limits).map_err(|e| under_spec(ApiError::from(e)))?;
    // Every trial's spec is valid: the corners of the bounds are (each factor is checked alone).
    for (t, x) in [(theta_bounds.0, xi_bounds.0), (theta_bounds.1, xi_bounds.1)] {
        let s = with_factors(&spec, t, x).map_err(|e| under_spec(ApiError::from(e)))?;
        if let Err(e) = s.validate(&limits) {
            let errs = e
                .errors
                .into_iter()
                .map(|f| match f.field.as_str() {
                    "law.theta" => FieldError {
                        field: "bounds.theta".into(),
                        message: f.message,
                    },
                    "law.xi" => FieldError {
                        field: "bounds.xi".into(),
                        message: f.message,
                    },
                    _ => FieldError {
                        field: format!("spec.{}", f.field),
                        message: f.message,
                    },
                })
                .collect();
            return Err(ApiError::InvalidSpec(errs));
        }
    }
    let options = Options {
        start,
        theta_bounds,
        xi_bounds,
        tolerance,
        max_trials,
        ..d
    };
    Ok((text, spec, Request { targets, options }))
}

#[derive(Serialize, ToSchema)]
pub struct CalibrationCreated {
    pub id: String,
    pub status: JobStatus,
}

#[derive(Serialize, ToSchema)]
#[allow(non_snake_case)]
pub struct TargetsView {
    pub peak_load_kN: f64,
    pub cmod_at_peak_mm: f64,
}

#[derive(Serialize, ToSchema)]
pub struct Factors {
    pub theta: f64,
    pub xi: f64,
}

#[derive(Serialize, ToSchema)]
pub struct BoundsView {
    pub theta: [f64; 2],
    pub xi: [f64; 2],
}

#[derive(Serialize, ToSchema)]
pub struct OptionsView {
    pub start: Factors,
    pub bounds: BoundsView,
    pub tolerance: f64,
    pub max_trials: usize,
}

/// A calibration as the API shows it. Numbers that are not finite (the error of a failed trial)
/// are `null`.
#[derive(Serialize, ToSchema)]
pub struct CalibrationView {
    pub id: String,
    pub status: JobStatus,
    /// 0–1: trials done (and the running one's share) of `max_trials`; 1 once done (the search
    /// usually ends before `max_trials`).
    pub progress: f64,
    /// Trials run so far.
    pub trials_done: usize,
    pub max_trials: usize,
    pub created_ms: i64,
    pub elapsed_s: Option<f64>,
    pub error: Option<String>,
    /// Times the calibration was started (more than 1 after a restart or a dead worker; each
    /// start runs the search again from its start).
    pub attempts: i64,
    pub targets: TargetsView,
    pub options: OptionsView,
    /// The trial with the smallest error so far (failed trials left out), `null` before one.
    #[schema(value_type = Object)]
    pub best: Value,
    /// Once done: `theta`, `xi`, `peak_load_kN`, `cmod_at_peak_mm` (of the best trial), `error`,
    /// `converged`, `message`; `null` before.
    #[schema(value_type = Object)]
    pub result: Value,
    /// Every trial so far, in order: `index`, `purpose` (`start`, `jacobian`, `step`,
    /// `backtrack`), `theta`, `xi`, `peak_load_kN`, `cmod_at_peak_mm`, `error` (max of the two
    /// relative log-errors), `failed`. Not in the list of calibrations.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Option<Vec<Object>>)]
    pub trials: Option<Vec<Value>>,
}

#[derive(Serialize, ToSchema)]
pub struct CalibrationPage {
    pub calibrations: Vec<CalibrationView>,
    pub total: i64,
    pub limit: i64,
    pub offset: i64,
}

/// The view of a calibration's row; `with_trials` reads its trials (and result) from the store.
async fn view(state: &AppState, j: &JobRow, with_trials: bool) -> ApiResult<CalibrationView> {
    let request: Request = serde_json::from_str(j.request.as_deref().unwrap_or(""))
        .map_err(|e| ApiError::Internal(format!("calibration {}: stored request: {e}", j.id)))?;
    let parse = |t: Option<String>| -> Value {
        t.and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or(Value::Null)
    };
    let mut result = match j.status.is_finished() {
        true => parse(state.store.summary(&j.id).await?),
        false => Value::Null,
    };
    // A finished search's trials are in its result; before (or when it was stopped), the
    // trials so far are.
    let trials = match result.as_object_mut().and_then(|m| m.remove("trials")) {
        Some(t) => t,
        None => parse(state.store.trials(&j.id).await?),
    };
    if let Some(m) = result.as_object_mut() {
        m.remove("targets");
    }
    let trials: Vec<Value> = match trials {
        Value::Array(a) => a,
        _ => Vec::new(),
    };
    let best = trials
        .iter()
        .filter(|t| t["failed"].is_null())
        .filter_map(|t| t["error"].as_f64().map(|e| (e, t)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, t)| t.clone())
        .unwrap_or(Value::Null);
    let o = &request.options;
    Ok(CalibrationView {
        id: j.id.clone(),
        status: j.status,
        progress: if j.status == JobStatus::Done {
            1.0
        } else {
            j.progress
        },
        trials_done: trials.len(),
        max_trials: o.max_trials,
        created_ms: j.created_ms,
        elapsed_s: j
            .started_ms
            .map(|s| (j.finished_ms.unwrap_or_else(now_ms) - s).max(0) as f64 / 1e3),
        error: j.error.clone(),
        attempts: j.attempts,
        targets: TargetsView {
            peak_load_kN: request.targets.peak_load_kN,
            cmod_at_peak_mm: request.targets.cmod_at_peak_mm,
        },
        options: OptionsView {
            start: Factors {
                theta: o.start.0,
                xi: o.start.1,
            },
            bounds: BoundsView {
                theta: [o.theta_bounds.0, o.theta_bounds.1],
                xi: [o.xi_bounds.0, o.xi_bounds.1],
            },
            tolerance: o.tolerance,
            max_trials: o.max_trials,
        },
        best,
        result,
        trials: with_trials.then_some(trials),
    })
}

async fn calibration_row(state: &AppState, id: &str) -> ApiResult<JobRow> {
    let not_found = || ApiError::NotFound(format!("calibration {id}"));
    let job = job_row(state, id).await.map_err(|e| match e {
        ApiError::NotFound(_) => not_found(),
        other => other,
    })?;
    match job.kind {
        JobKind::Calibration => Ok(job),
        JobKind::Run => Err(not_found()),
    }
}

/// Start a calibration: `{"spec": {…}, "target_peak_load_kN": P, "target_cmod_at_peak_mm": C}`,
/// optionally `start` (`{"theta", "xi"}`), `bounds` (`{"theta": [lo, hi], "xi": [lo, hi]}`),
/// `tolerance` and `max_trials`. The spec must be a `three_point_bending` beam with the
/// quasi-brittle law; each trial is a full run of it with other ϑ, ξ.
#[utoipa::path(post, path = "/api/calibrations", tag = "calibrations",
    request_body(content = Object, description = "`spec`, the two targets, optional search options",
        content_type = "application/json"),
    responses(
        (status = 201, description = "Accepted and stored", body = CalibrationCreated,
            headers(("Location" = String))),
        (status = 400, description = "Malformed JSON", body = ErrorBody),
        (status = 413, description = "Body too large", body = ErrorBody),
        (status = 415, description = "Not `Content-Type: application/json`", body = ErrorBody),
        (status = 422, description = "Invalid request, with the fields", body = ErrorBody),
        (status = 503, description = "Queue full or shutting down (`Retry-After`)", body = ErrorBody)))]
pub async fn create_calibration(
    State(state): State<AppState>,
    sent: JsonBody,
) -> ApiResult<Response> {
    let (spec_json, _, request) = parse_request(&sent, &state)?;
    check_queue_room(&state, 1).await?;
    let id = uuid::Uuid::new_v4().to_string();
    let request = serde_json::to_string(&request).map_err(|e| ApiError::Internal(e.to_string()))?;
    state
        .store
        .insert_jobs(&[NewJob {
            id: id.clone(),
            kind: JobKind::Calibration,
            spec_json,
            request: Some(request),
            sweep_id: None,
            sweep_values: None,
        }])
        .await?;
    state.runner.wake.notify_one();
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, format!("/api/calibrations/{id}"))],
        Json(CalibrationCreated {
            id,
            status: JobStatus::Queued,
        }),
    )
        .into_response())
}

/// Calibrations, newest first (without their trials).
#[utoipa::path(get, path = "/api/calibrations", tag = "calibrations", params(PageQuery),
    responses((status = 200, body = CalibrationPage)))]
pub async fn list_calibrations(
    State(state): State<AppState>,
    Query(q): Query<PageQuery>,
) -> ApiResult<Json<CalibrationPage>> {
    let limit = q.limit.unwrap_or(50).clamp(1, 500);
    let offset = q.offset.unwrap_or(0).max(0);
    let rows = state
        .store
        .list_jobs(Some(JobKind::Calibration), limit, offset)
        .await?;
    let mut calibrations = Vec::with_capacity(rows.len());
    for r in &rows {
        calibrations.push(view(&state, r, false).await?);
    }
    Ok(Json(CalibrationPage {
        calibrations,
        total: state.store.count_jobs(Some(JobKind::Calibration)).await?,
        limit,
        offset,
    }))
}

/// A calibration: status, progress (trials done, the best so far), every trial, the result.
#[utoipa::path(get, path = "/api/calibrations/{id}", tag = "calibrations",
    params(("id" = String, Path)),
    responses((status = 200, body = CalibrationView), (status = 404, body = ErrorBody)))]
pub async fn get_calibration(
    State(state): State<AppState>,
    Id(id, _): CalibrationId,
) -> ApiResult<Json<CalibrationView>> {
    let job = calibration_row(&state, &id).await?;
    Ok(Json(view(&state, &job, true).await?))
}

/// Cancel a queued or running calibration (a running one within a batch of steps of its
/// current trial); as `DELETE /api/jobs/{id}`.
#[utoipa::path(delete, path = "/api/calibrations/{id}", tag = "calibrations",
    params(("id" = String, Path)),
    responses((status = 200, body = CalibrationView), (status = 404, body = ErrorBody),
        (status = 409, description = "Already finished", body = ErrorBody)))]
pub async fn cancel_calibration(
    State(state): State<AppState>,
    Id(id, _): CalibrationId,
) -> ApiResult<Json<CalibrationView>> {
    let job = calibration_row(&state, &id).await?;
    if job.status.is_finished() {
        return Err(ApiError::Conflict(format!(
            "calibration {id} is already {}",
            job.status.as_str()
        )));
    }
    state.store.cancel(&id).await?;
    state.runner.live.cancel(&id);
    let job = calibration_row(&state, &id).await?;
    Ok(Json(view(&state, &job, true).await?))
}
