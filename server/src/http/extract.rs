//! Typed extractors: the API's request bodies and ids with the API's own errors.

use super::error::{ApiError, ApiResult};
use crate::AppState;
use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Path, Request};
use axum::http::request::Parts;
use axum::http::{header, HeaderMap, StatusCode};
use dlsm::spec::FieldError;
use std::marker::PhantomData;

/// A refusal of one field of a request body (422).
pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> ApiError {
    ApiError::InvalidSpec(vec![FieldError {
        field: field.into(),
        message: message.into(),
    }])
}

/// A body that must be one JSON object (serde would read a list as a struct's fields in order).
pub fn object_body(body: &JsonBody, what: &str) -> ApiResult<()> {
    match body.value.is_object() {
        true => Ok(()),
        false => Err(invalid("body", what)),
    }
}

/// Ids are UUIDs: anything else cannot name a job or a sweep, and is answered 404 before the
/// store is asked.
pub fn uuid_or_404(id: &str, what: &str) -> ApiResult<()> {
    match uuid::Uuid::parse_str(id) {
        Ok(_) => Ok(()),
        Err(_) => Err(ApiError::NotFound(format!("{what} {id}"))),
    }
}

/// What an id in the path names, for its 404.
pub trait Named {
    const WHAT: &'static str;
}
pub struct OfJob;
pub struct OfSweep;
pub struct OfCalibration;
impl Named for OfJob {
    const WHAT: &'static str = "job";
}
impl Named for OfSweep {
    const WHAT: &'static str = "sweep";
}
impl Named for OfCalibration {
    const WHAT: &'static str = "calibration";
}

/// The `{id}` of the path, checked to be a UUID ([`uuid_or_404`]).
pub struct Id<K>(pub String, pub PhantomData<K>);
pub type JobId = Id<OfJob>;
pub type SweepId = Id<OfSweep>;
pub type CalibrationId = Id<OfCalibration>;

impl<K: Named, S: Send + Sync> FromRequestParts<S> for Id<K> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ApiError> {
        let Path(id) = Path::<String>::from_request_parts(parts, state)
            .await
            .map_err(|r| ApiError::BadRequest(r.body_text()))?;
        uuid_or_404(&id, K::WHAT)?;
        Ok(Id(id, PhantomData))
    }
}

/// The body of a request must be declared JSON: a browser cannot send `application/json`
/// from a plain HTML form to another origin, so this also keeps cross-site form posts out.
pub fn require_json(headers: &HeaderMap) -> ApiResult<()> {
    let ct = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let essence = ct.split(';').next().unwrap_or("").trim();
    if essence.eq_ignore_ascii_case("application/json") {
        Ok(())
    } else {
        Err(ApiError::UnsupportedMediaType(format!(
            "the body must be JSON sent with `Content-Type: application/json`; got {}",
            if ct.is_empty() {
                "no Content-Type".to_string()
            } else {
                format!("{ct:?}")
            }
        )))
    }
}

/// A JSON request body, as the text that was sent (a job stores it as is) and parsed. Not declared
/// JSON is 415, over the server's limit 413, not valid JSON 400 (nesting deeper than serde_json's
/// limit of 128 levels included): the rejection is an [`ApiError`], never axum's own text.
pub struct JsonBody {
    pub text: String,
    pub value: serde_json::Value,
}

impl FromRequest<AppState> for JsonBody {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &AppState) -> Result<Self, ApiError> {
        require_json(req.headers())?;
        let limit_bytes = state.config.limits.max_body_bytes;
        let bytes = Bytes::from_request(req, state).await.map_err(|r| {
            if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ApiError::PayloadTooLarge { limit_bytes }
            } else {
                ApiError::BadRequest(r.body_text())
            }
        })?;
        let text = String::from_utf8(bytes.to_vec())
            .map_err(|e| ApiError::MalformedJson(e.to_string()))?;
        let value =
            serde_json::from_str(&text).map_err(|e| ApiError::MalformedJson(e.to_string()))?;
        Ok(JsonBody { text, value })
    }
}
