//! One error type for every handler; each variant is one HTTP answer with a JSON body.

use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use dlsm::spec::FieldError;
use serde::Serialize;
use utoipa::ToSchema;

#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    #[error("malformed JSON: {0}")]
    MalformedJson(String),
    #[error("the spec is invalid")]
    InvalidSpec(Vec<FieldError>),
    #[error("the request body is larger than {limit_bytes} bytes")]
    PayloadTooLarge { limit_bytes: usize },
    #[error("{0}")]
    BadRequest(String),
    #[error("{0} not found")]
    NotFound(String),
    #[error("{0}")]
    Conflict(String),
    #[error("{0}")]
    TooMany(String),
    /// The server cannot take this now (queue full, shutting down, overloaded): 503 with
    /// `Retry-After`.
    #[error("{0}")]
    Unavailable(String),
    #[error("{0}")]
    UnsupportedMediaType(String),
    #[error("internal error: {0}")]
    Internal(String),
}

/// The body of every error answer. `fields` only with 422.
#[derive(Serialize, ToSchema)]
pub struct ErrorBody {
    pub error: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fields: Option<Vec<FieldErrorBody>>,
}

#[derive(Serialize, ToSchema)]
pub struct FieldErrorBody {
    /// Dotted path of the refused field, e.g. `scenario.notch_depth_mm`.
    pub field: String,
    /// What is wrong and the allowed range.
    pub message: String,
}

impl ApiError {
    pub fn status(&self) -> StatusCode {
        match self {
            ApiError::MalformedJson(_) | ApiError::BadRequest(_) => StatusCode::BAD_REQUEST,
            ApiError::InvalidSpec(_) => StatusCode::UNPROCESSABLE_ENTITY,
            ApiError::PayloadTooLarge { .. } => StatusCode::PAYLOAD_TOO_LARGE,
            ApiError::NotFound(_) => StatusCode::NOT_FOUND,
            ApiError::Conflict(_) => StatusCode::CONFLICT,
            ApiError::TooMany(_) => StatusCode::TOO_MANY_REQUESTS,
            ApiError::Unavailable(_) => StatusCode::SERVICE_UNAVAILABLE,
            ApiError::UnsupportedMediaType(_) => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            ApiError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }
}

impl From<dlsm::SpecError> for ApiError {
    fn from(e: dlsm::SpecError) -> Self {
        ApiError::InvalidSpec(e.errors)
    }
}

impl From<sqlx::Error> for ApiError {
    fn from(e: sqlx::Error) -> Self {
        ApiError::Internal(format!("database: {e}"))
    }
}

impl From<std::io::Error> for ApiError {
    fn from(e: std::io::Error) -> Self {
        ApiError::Internal(format!("i/o: {e}"))
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = self.status();
        // An internal error's text (a database's or the file system's message) stays in the log;
        // the client gets a reference to find it there.
        let reference = matches!(self, ApiError::Internal(_)).then(uuid::Uuid::new_v4);
        if let Some(r) = reference {
            tracing::error!(reference = %r, "{self}");
        } else if status.is_server_error() {
            tracing::error!("{self}");
        }
        let fields = match &self {
            ApiError::InvalidSpec(errs) => Some(
                errs.iter()
                    .map(|e| FieldErrorBody {
                        field: e.field.clone(),
                        message: e.message.clone(),
                    })
                    .collect(),
            ),
            _ => None,
        };
        let error = match &self {
            ApiError::InvalidSpec(errs) => {
                let list: Vec<String> = errs
                    .iter()
                    .map(|e| format!("{}: {}", e.field, e.message))
                    .collect();
                format!("invalid spec: {}", list.join("; "))
            }
            ApiError::Internal(_) => format!(
                "internal error (reference {}): the server's log has the details",
                reference.unwrap_or_default()
            ),
            other => other.to_string(),
        };
        let mut r = (status, Json(ErrorBody { error, fields })).into_response();
        if matches!(self, ApiError::TooMany(_) | ApiError::Unavailable(_)) {
            r.headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(RETRY_AFTER_SECONDS));
        }
        r
    }
}

/// What `Retry-After` says on 429 and 503: a limit's answer, to be tried again later.
pub const RETRY_AFTER_SECONDS: u64 = 5;

pub type ApiResult<T> = Result<T, ApiError>;

#[cfg(test)]
mod tests {
    use super::*;

    /// A 500 names no internals (here a database's message), only a reference into the log.
    #[tokio::test]
    async fn an_internal_error_answers_a_reference_not_its_text() {
        let r = ApiError::Internal("database: no such table: jobs".into()).into_response();
        assert_eq!(r.status(), StatusCode::INTERNAL_SERVER_ERROR);
        let body = axum::body::to_bytes(r.into_body(), 1 << 16).await.unwrap();
        let text = String::from_utf8(body.to_vec()).unwrap();
        assert!(!text.contains("no such table"), "{text}");
        assert!(!text.contains("database"), "{text}");
        assert!(text.contains("internal error (reference "), "{text}");
    }
}
