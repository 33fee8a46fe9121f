//! Who may do what: the bearer token for writes (and, with `private_reads`, reads) under `/api`,
//! and the security headers of every answer.
//!
//! No CORS layer is added: browsers keep other origins out of the API (closed by default).

use super::error::ErrorBody;
use crate::AppState;
use axum::extract::{Request, State};
use axum::http::{header, HeaderName, HeaderValue, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::{Json, Router};
use tower_http::set_header::SetResponseHeaderLayer;

/// A content-security policy that lets the page run its WASM (`wasm-unsafe-eval`), its module
/// worker, its websocket and the inline styles it sets, and nothing from elsewhere.
pub const CONTENT_SECURITY_POLICY: &str =
    "default-src 'self'; script-src 'self' 'wasm-unsafe-eval'; \
    worker-src 'self' blob:; connect-src 'self' ws: wss:; img-src 'self' data: blob:; \
    style-src 'self' 'unsafe-inline'; frame-ancestors 'none'";

/// What a request under `/api` needs.
#[derive(Debug, PartialEq, Eq)]
enum Need {
    Nothing,
    Token,
}

fn need(state: &AppState, method: &Method, path: &str) -> Need {
    let c = &state.config;
    let api = path == "/api" || path.starts_with("/api/");
    if !api || !c.require_token {
        return Need::Nothing;
    }
    let read = method == Method::GET || method == Method::HEAD;
    let open = if read {
        !c.private_reads || path == "/api/health"
    } else {
        // The calculator changes nothing.
        method == Method::POST && path == "/api/params"
    };
    if open {
        Need::Nothing
    } else {
        Need::Token
    }
}

/// Equal in a time that does not depend on where the two first differ.
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    let mut diff = (a.len() ^ b.len()) as u64;
    for i in 0..a.len().max(b.len()) {
        let x = a.get(i).copied().unwrap_or(0);
        let y = b.get(i).copied().unwrap_or(0);
        diff |= u64::from(x ^ y);
    }
    std::hint::black_box(diff) == 0
}

fn bearer(req: &Request) -> Option<&[u8]> {
    let v = req.headers().get(header::AUTHORIZATION)?.as_bytes();
    let (scheme, rest) = v.split_at_checked(7)?;
    scheme
        .eq_ignore_ascii_case(b"bearer ")
        .then(|| rest.trim_ascii())
}

fn unauthorized(message: &str) -> Response {
    let mut r = (
        StatusCode::UNAUTHORIZED,
        Json(ErrorBody {
            error: message.to_string(),
            fields: None,
        }),
    )
        .into_response();
    r.headers_mut().insert(
        header::WWW_AUTHENTICATE,
        HeaderValue::from_static("Bearer realm=\"dlsm\""),
    );
    r
}

/// The middleware: a request that needs the token and lacks it (or has a wrong one) is answered
/// 401 before any handler runs, so nothing changes.
pub async fn check_token(State(state): State<AppState>, req: Request, next: Next) -> Response {
    if need(&state, req.method(), req.uri().path()) == Need::Nothing {
        return next.run(req).await;
    }
    let Some(expected) = state.config.token.as_deref() else {
        // Required but not set: fail closed (`Config::secure_for` refuses to start like this).
        return unauthorized("this server requires a token, and none is configured");
    };
    match bearer(&req) {
        None => unauthorized("this request needs a token: send `Authorization: Bearer <token>`"),
        Some(given) if constant_time_eq(given, expected.as_bytes()) => next.run(req).await,
        Some(_) => unauthorized("wrong token"),
    }
}

/// The security headers on every answer, the page's and the API's.
pub fn security_headers(router: Router) -> Router {
    let headers: [(HeaderName, &'static str); 4] = [
        (header::CONTENT_SECURITY_POLICY, CONTENT_SECURITY_POLICY),
        (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
        (header::X_FRAME_OPTIONS, "DENY"),
        (header::REFERRER_POLICY, "no-referrer"),
    ];
    headers.into_iter().fold(router, |r, (name, value)| {
        r.layer(SetResponseHeaderLayer::overriding(
            name,
            HeaderValue::from_static(value),
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::constant_time_eq;

    #[test]
    fn constant_time_eq_compares() {
        assert!(constant_time_eq(b"s3cret", b"s3cret"));
        assert!(!constant_time_eq(b"s3cret", b"s3creT"));
        assert!(!constant_time_eq(b"s3cret", b"s3cre"));
        assert!(!constant_time_eq(b"", b"x"));
        assert!(constant_time_eq(b"", b""));
    }
}
