//! Request extractors whose rejections are problem documents like every other error.

use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{FromRequest, Request};
use axum::http::{header, StatusCode};
use serde::de::DeserializeOwned;

use super::error::ApiError;

/// Longest serde message passed on to the client.
const MAX_DETAIL: usize = 300;

fn clip(s: &str) -> String {
    let mut end = s.len().min(MAX_DETAIL);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    s[..end].to_string()
}

fn body_error(rejection: BytesRejection, limit: usize) -> ApiError {
    if rejection.status() == StatusCode::PAYLOAD_TOO_LARGE {
        ApiError::BodyTooLarge { limit }
    } else {
        ApiError::BadBody(clip(&rejection.body_text()))
    }
}

/// The body limit in force for JSON requests, set by the app as a request extension.
#[derive(Debug, Clone, Copy)]
pub struct BodyLimit(pub usize);

fn limit_of(req: &Request) -> usize {
    req.extensions().get::<BodyLimit>().map_or(0, |l| l.0)
}

/// `axum::Json` with problem-document rejections: 400 for syntax, 422 for a body that is
/// valid JSON of the wrong shape or carries non-finite numbers (`NaN`, `Infinity` as
/// Python writes them, or out-of-range literals such as `1e400`), 415 for a missing JSON
/// content type, 413 when too large.
#[derive(Debug, Clone, Copy, Default)]
pub struct ApiJson<T>(pub T);

fn is_json_content_type(req: &Request) -> bool {
    req.headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<mime::Mime>().ok())
        .is_some_and(|m| {
            m.type_() == "application" && (m.subtype() == "json" || m.suffix().is_some_and(|s| s == "json"))
        })
}

/// Whether `body` has a bare `NaN` or `Infinity` token outside strings.
fn has_non_finite_token(body: &[u8]) -> bool {
    let mut in_string = false;
    let mut escaped = false;
    for (i, &b) in body.iter().enumerate() {
        if in_string {
            match (escaped, b) {
                (true, _) => escaped = false,
                (false, b'\\') => escaped = true,
                (false, b'"') => in_string = false,
                _ => {}
            }
        } else if b == b'"' {
            in_string = true;
        } else if body[i..].starts_with(b"NaN") || body[i..].starts_with(b"Infinity") {
            return true;
        }
    }
    false
}

/// Maps a serde_json error on `body` to the problem a client should see.
pub fn json_error(e: &serde_json::Error, body: &[u8]) -> ApiError {
    let message = clip(&e.to_string());
    if e.is_data() {
        ApiError::invalid("body", message)
    } else if message.contains("number out of range") || has_non_finite_token(body) {
        ApiError::NonFiniteNumber(message)
    } else {
        ApiError::MalformedJson(message)
    }
}

impl<S, T> FromRequest<S> for ApiJson<T>
where
    T: DeserializeOwned,
    S: Send + Sync,
{
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        if !is_json_content_type(&req) {
            return Err(ApiError::UnsupportedMediaType(
                "expected content-type: application/json".into(),
            ));
        }
        let RawBody(body) = RawBody::from_request(req, state).await?;
        serde_json::from_slice(&body)
            .map(ApiJson)
            .map_err(|e| json_error(&e, &body))
    }
}

/// The raw body, with problem-document rejections.
#[derive(Debug, Clone)]
pub struct RawBody(pub Bytes);

impl<S: Send + Sync> FromRequest<S> for RawBody {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let limit = limit_of(&req);
        Bytes::from_request(req, state)
            .await
            .map(RawBody)
            .map_err(|e| body_error(e, limit))
    }
}
