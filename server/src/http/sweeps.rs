//! Parameter sweeps: one job per combination of the listed values of some spec fields.

use super::error::{ApiError, ApiResult, ErrorBody};
use super::extract::{invalid, Id, JsonBody, SweepId};
use super::jobs::{check_queue_room, checked_spec, JobView};
use crate::store::{JobKind, JobStatus, NewJob};
use crate::AppState;
use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use utoipa::ToSchema;

/// Summary fields shown in a sweep's table (those a job's summary has).
const TABLE_FIELDS: &[&str] = &[
    "peak_load_kN",
    "failure_stress_MPa",
    "hinge_stress_MPa",
    "first_crack_stress_MPa",
    "tensile_strength_MPa",
    "compressive_strength_MPa",
    "E_GPa",
    "broken_bonds",
    "dissipated_energy_J",
    "steps",
    "wall_seconds",
];

#[derive(Serialize, ToSchema)]
pub struct SweepCreated {
    pub id: String,
    pub jobs: Vec<String>,
}

#[derive(Serialize, ToSchema)]
pub struct SweepJob {
    pub job: JobView,
    /// The varied fields' values of this job.
    pub values: Value,
}

#[derive(Serialize, ToSchema)]
pub struct SweepTable {
    pub columns: Vec<String>,
    /// One row per job, in the order of `jobs`; `null` where a value is missing.
    pub rows: Vec<Vec<Value>>,
}

#[derive(Serialize, ToSchema)]
pub struct SweepView {
    pub id: String,
    pub status: JobStatus,
    pub done: usize,
    pub total: usize,
    pub jobs: Vec<SweepJob>,
    pub table: SweepTable,
}

/// Where a varied field lives: a dotted path into the spec; a bare name that is not a field of
/// the spec itself is looked for in `scenario` (so `lambda` means `scenario.lambda`).
fn resolve_path(spec: &Value, name: &str) -> Vec<String> {
    let parts: Vec<String> = name.split('.').map(str::to_string).collect();
    let top_level = [
        "scenario",
        "material",
        "particle_size_mm",
        "law",
        "heterogeneity",
        "plane",
        "seed",
        "stop",
        "loading",
        "solver",
        "output",
    ];
    if parts.len() == 1 && !top_level.contains(&parts[0].as_str()) && spec.get(&parts[0]).is_none()
    {
        return vec!["scenario".into(), parts[0].clone()];
    }
    parts
}

fn set_path(spec: &mut Value, path: &[String], v: Value) -> Result<(), String> {
    let mut at = spec;
    for (i, p) in path.iter().enumerate() {
        let obj = at
            .as_object_mut()
            .ok_or_else(|| format!("{} is not an object", path[..i].join(".")))?;
        if i + 1 == path.len() {
            obj.insert(p.clone(), v);
            return Ok(());
        }
        at = obj
            .entry(p.clone())
            .or_insert_with(|| Value::Object(Map::new()));
    }
    Ok(())
}

/// The body of `POST /api/sweeps`, as sent.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepBody {
    #[serde(default)]
    spec: Option<Value>,
    /// Field → the list of its values.
    #[serde(default)]
    vary: Option<Map<String, Value>>,
}

/// Start a sweep: `{"spec": {…}, "vary": {"lambda": [0.5, 1, 2], "material.grade": ["C60", "C100"]}}`.
#[utoipa::path(post, path = "/api/sweeps", tag = "sweeps",
    request_body(content = Object, description = "`spec` and `vary` (field → list of values)"),
    responses((status = 201, body = SweepCreated, headers(("Location" = String))),
        (status = 400, body = ErrorBody), (status = 413, body = ErrorBody),
        (status = 415, body = ErrorBody), (status = 422, body = ErrorBody),
        (status = 503, description = "Queue full or shutting down (`Retry-After`)", body = ErrorBody)))]
pub async fn create_sweep(State(state): State<AppState>, sent: JsonBody) -> ApiResult<Response> {
    super::extract::object_body(&sent, "must be an object with `spec` and `vary`")?;
    let body: SweepBody = dlsm::error::from_json_named(&sent.text, "body", &[])?;
    let spec = body
        .spec
        .filter(Value::is_object)
        .ok_or_else(|| invalid("spec", "required: a spec object as for POST /api/jobs"))?;
    let vary = match body.vary {
        Some(m) if !m.is_empty() => m,
        _ => {
            return Err(invalid(
                "vary",
                "required: an object of field → non-empty list",
            ))
        }
    };
    let mut axes: Vec<(String, Vec<String>, Vec<Value>)> = Vec::new();
    let mut combos: usize = 1;
    for (name, values) in &vary {
        let Value::Array(vals) = values else {
            return Err(invalid(format!("vary.{name}"), "must be a list of values"));
        };
        if vals.is_empty() {
            return Err(invalid(format!("vary.{name}"), "must not be empty"));
        }
        combos = combos.saturating_mul(vals.len());
        axes.push((name.clone(), resolve_path(&spec, name), vals.clone()));
    }
    let max = state.config.limits.max_sweep_jobs;
    if combos > max {
        return Err(invalid(
            "vary",
            format!("{combos} combinations; at most {max} jobs per sweep"),
        ));
    }
    let sweep_id = uuid::Uuid::new_v4().to_string();
    let mut jobs = Vec::with_capacity(combos);
    for k in 0..combos {
        let mut s = spec.clone();
        let mut values = Map::new();
        let mut rest = k;
        // The last axis varies fastest.
        let mut picks = vec![0; axes.len()];
        for (i, (_, _, vals)) in axes.iter().enumerate().rev() {
            picks[i] = rest % vals.len();
            rest /= vals.len();
        }
        for ((name, path, vals), &pick) in axes.iter().zip(&picks) {
            set_path(&mut s, path, vals[pick].clone())
                .map_err(|e| invalid(format!("vary.{name}"), e))?;
            values.insert(name.clone(), vals[pick].clone());
        }
        let text = s.to_string();
        checked_spec(&text, &state).map_err(|e| match e {
            ApiError::InvalidSpec(mut errs) => {
                for f in &mut errs {
                    f.message = format!("{} (with {})", f.message, Value::Object(values.clone()));
                }
                ApiError::InvalidSpec(errs)
            }
            other => other,
        })?;
        jobs.push(NewJob {
            id: uuid::Uuid::new_v4().to_string(),
            kind: JobKind::Run,
            spec_json: text,
            request: None,
            sweep_id: Some(sweep_id.clone()),
            sweep_values: Some(Value::Object(values).to_string()),
        });
    }
    check_queue_room(&state, jobs.len() as u64).await?;
    state
        .store
        .insert_sweep(
            &sweep_id,
            &spec.to_string(),
            &Value::Object(vary).to_string(),
            &jobs,
        )
        .await?;
    state.runner.wake.notify_one();
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, format!("/api/sweeps/{sweep_id}"))],
        Json(SweepCreated {
            id: sweep_id,
            jobs: jobs.into_iter().map(|j| j.id).collect(),
        }),
    )
        .into_response())
}

/// A sweep's jobs and the table of their summaries.
#[utoipa::path(get, path = "/api/sweeps/{id}", tag = "sweeps", params(("id" = String, Path)),
    responses((status = 200, body = SweepView), (status = 404, body = ErrorBody)))]
pub async fn get_sweep(
    State(state): State<AppState>,
    Id(id, _): SweepId,
) -> ApiResult<Json<SweepView>> {
    let not_found = || ApiError::NotFound(format!("sweep {id}"));
    let (_, vary) = state.store.sweep(&id).await?.ok_or_else(not_found)?;
    let vary: Map<String, Value> = serde_json::from_str(&vary).unwrap_or_default();
    let rows = state.store.sweep_jobs(&id).await?;
    let mut columns: Vec<String> = vec!["job".into(), "status".into()];
    columns.extend(vary.keys().cloned());
    columns.extend(TABLE_FIELDS.iter().map(|s| s.to_string()));
    let mut table_rows = Vec::new();
    let mut jobs = Vec::new();
    for r in &rows {
        let values: Value = r
            .sweep_values
            .as_deref()
            .and_then(|v| serde_json::from_str(v).ok())
            .unwrap_or(Value::Null);
        let summary: Value = if r.status == JobStatus::Done {
            state
                .store
                .summary(&r.id)
                .await?
                .and_then(|t| serde_json::from_str(&t).ok())
                .unwrap_or(Value::Null)
        } else {
            Value::Null
        };
        let mut row = vec![json_str(&r.id), json_str(r.status.as_str())];
        row.extend(
            vary.keys()
                .map(|k| values.get(k).cloned().unwrap_or(Value::Null)),
        );
        row.extend(
            TABLE_FIELDS
                .iter()
                .map(|f| summary.get(*f).cloned().unwrap_or(Value::Null)),
        );
        table_rows.push(row);
        jobs.push(SweepJob {
            job: JobView::from(r),
            values,
        });
    }
    let done = rows.iter().filter(|r| r.status == JobStatus::Done).count();
    let status = if rows.iter().all(|r| r.status.is_finished()) {
        if done == rows.len() {
            JobStatus::Done
        } else {
            JobStatus::Failed
        }
    } else if rows.iter().any(|r| r.status == JobStatus::Running) {
        JobStatus::Running
    } else {
        JobStatus::Queued
    };
    Ok(Json(SweepView {
        id: id.clone(),
        status,
        done,
        total: rows.len(),
        jobs,
        table: SweepTable {
            columns,
            rows: table_rows,
        },
    }))
}

fn json_str(s: &str) -> Value {
    Value::String(s.to_string())
}
