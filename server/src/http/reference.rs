//! Reference answers: the grades' presets, the micro-parameters of the law, the server's health,
//! and the API's own 404.

use super::error::{ApiError, ApiResult, ErrorBody};
use super::extract::JsonBody;
use crate::AppState;
use axum::extract::State;
use axum::Json;
use dlsm::material::Grade;
use dlsm::Spec;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

#[derive(Serialize, ToSchema)]
pub struct Presets {
    /// Each grade with its macroscopic properties, named as a spec's `material` names them.
    pub grades: Vec<serde_json::Value>,
    /// Each scenario with its default spec, every field filled in.
    pub scenarios: Vec<serde_json::Value>,
}

/// Concrete grades and the scenarios with their default specs.
#[utoipa::path(get, path = "/api/presets", tag = "reference", responses((status = 200, body = Presets)))]
pub async fn presets() -> ApiResult<Json<Presets>> {
    let grades = Grade::ALL
        .iter()
        .map(|g| {
            // In the spec's own names and units (`E_GPa`, `nu`, `fracture_energy_N_m`, …): the
            // object is a spec's `material` as it stands.
            let properties = dlsm::spec::MaterialSpec {
                grade: Some(*g),
                ..dlsm::spec::MaterialSpec::empty()
            }
            .filled();
            serde_json::json!({"name": g.name(), "properties": properties})
        })
        .collect();
    let mut scenarios = Vec::new();
    for (kind, grade, d) in [
        ("uniaxial", "C20", 5.0),
        ("three_point_bending", "C20", 5.0),
        ("lining_test", "C60", 50.0),
        ("lining_in_rock", "C60", 100.0),
    ] {
        let text = serde_json::json!({
            "scenario": {"kind": kind}, "material": {"grade": grade}, "particle_size_mm": d
        })
        .to_string();
        let spec = Spec::from_json(&text)?.filled();
        scenarios.push(serde_json::json!({"kind": kind, "spec": spec}));
    }
    Ok(Json(Presets { grades, scenarios }))
}

#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ParamsRequest {
    #[serde(default = "default_grade")]
    pub grade: String,
    #[serde(default = "default_d")]
    pub particle_size_mm: f64,
    #[serde(default = "default_theta")]
    pub theta: f64,
    #[serde(default = "default_xi")]
    pub xi: f64,
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// `stress` or `strain`.
    #[serde(default = "default_plane")]
    pub plane: String,
    #[serde(default = "default_thickness")]
    pub thickness_mm: f64,
}
fn default_grade() -> String {
    "C20".into()
}
fn default_d() -> f64 {
    10.0
}
fn default_theta() -> f64 {
    1.5
}
fn default_xi() -> f64 {
    0.5
}
fn default_gamma() -> f64 {
    0.8
}
fn default_plane() -> String {
    "stress".into()
}
fn default_thickness() -> f64 {
    100.0
}

fn field_error(field: &str, message: String) -> ApiError {
    ApiError::InvalidSpec(vec![dlsm::spec::FieldError {
        field: field.into(),
        message,
    }])
}

/// The micro-parameter calculator (as `dlsm params --json`).
#[utoipa::path(post, path = "/api/params", tag = "reference", request_body = ParamsRequest,
    responses((status = 200, body = dlsm::params::ParamsReport), (status = 400, body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn params(
    JsonBody { value, .. }: JsonBody,
) -> ApiResult<Json<dlsm::params::ParamsReport>> {
    let r: ParamsRequest =
        serde_json::from_value(value).map_err(|e| field_error("body", e.to_string()))?;
    let q = dlsm::params::ParamsQuery {
        grade: &r.grade,
        particle_size_mm: r.particle_size_mm,
        theta: r.theta,
        xi: r.xi,
        gamma: r.gamma,
        plane: &r.plane,
        thickness_mm: r.thickness_mm,
    };
    let report = q.report().map_err(|e| ApiError::InvalidSpec(e.errors))?;
    Ok(Json(report))
}

#[derive(Serialize, ToSchema)]
pub struct Health {
    pub status: String,
    /// `sqlite` or `postgres`.
    pub store: String,
    pub running_here: usize,
}

/// Liveness and the store's reachability.
#[utoipa::path(get, path = "/api/health", tag = "reference",
    responses((status = 200, body = Health), (status = 500, body = ErrorBody)))]
pub async fn health(State(state): State<AppState>) -> ApiResult<Json<Health>> {
    state.store.ping().await?;
    Ok(Json(Health {
        status: "ok".into(),
        store: match state.store.backend {
            crate::store::Backend::Sqlite => "sqlite",
            crate::store::Backend::Postgres => "postgres",
        }
        .into(),
        running_here: state.runner.live.len(),
    }))
}

pub async fn api_not_found() -> ApiError {
    ApiError::NotFound("this API route".into())
}
