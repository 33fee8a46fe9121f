//! Typed extractors: the API's request bodies with the API's own errors.

use crate::error::{ApiError, ApiResult};
use crate::AppState;
use axum::body::Bytes;
use axum::extract::{FromRequest, Request};
use axum::http::{header, HeaderMap, StatusCode};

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
