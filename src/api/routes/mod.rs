//! One module per resource; each handler carries its `#[utoipa::path]`.

pub mod dynamics;
pub mod fk;
pub mod grade;
pub mod health;
pub mod ik;
pub mod jacobian;
pub mod robots;

use crate::api::error::Problem;

/// What every operation that reads a body may answer besides its own statuses (for the
/// OpenAPI document; never built).
#[derive(utoipa::IntoResponses)]
#[allow(dead_code)]
pub(crate) enum BodyProblems {
    #[response(
        status = 408,
        description = "`request_timeout`: the body did not arrive within the body timeout of its headers",
        content_type = "application/problem+json"
    )]
    SlowBody(Problem),
    #[response(
        status = 429,
        description = "`rate_limited`: this client sent too many uploads (`POST /robots`) or bodies over 64 KiB \
                       (batches) this minute; or `unread_answers`: this client has not yet read earlier answers \
                       that, with this one, would hold more than its share of the server's memory. Other clients \
                       are not affected",
        content_type = "application/problem+json",
        headers(("Retry-After" = u64, description = "Seconds to wait before trying again"))
    )]
    RateLimited(Problem),
}

/// The 429 of operations without a body whose answers may be large (for the OpenAPI
/// document; never built).
#[derive(utoipa::IntoResponses)]
#[allow(dead_code)]
pub(crate) enum UnreadProblems {
    #[response(
        status = 429,
        description = "`unread_answers`: this client has not yet read earlier answers that, with this one, would hold \
                       more than its share of the server's memory; other clients are not affected",
        content_type = "application/problem+json",
        headers(("Retry-After" = u64, description = "Seconds to wait before trying again"))
    )]
    UnreadAnswers(Problem),
}

/// The 503 of operations whose work runs on the server's pools (for the OpenAPI document;
/// never built).
#[derive(utoipa::IntoResponses)]
#[allow(dead_code)]
pub(crate) enum BusyProblems {
    #[response(
        status = 503,
        description = "`busy`: every worker for this kind of work is taken and its queue is full (`Retry-After` says \
                       when to try again); `timeout`: the request took longer than the configured timeout; \
                       `storage_unavailable`: the robot had to be read from a database that cannot be reached now \
                       (`Retry-After` too); `unread_answers`: the answers clients have not read yet would pass \
                       the server's bound with this one (`Retry-After` too)",
        content_type = "application/problem+json",
        headers(("Retry-After" = u64, description = "With `busy`, `storage_unavailable` or `unread_answers`: seconds to wait before trying again"))
    )]
    Unavailable(Problem),
}

#[cfg(test)]
mod tests {
    use axum::extract::{FromRequest, Request};

    use crate::api::dto::ik::IkRequest;
    use crate::api::extract::ApiJson;

    fn future_size<A, B, Fut, F: Fn(A, B) -> Fut>(_: &F) -> usize {
        std::mem::size_of::<Fut>()
    }

    /// The router boxes each request's handler future, its extractors' included: kept under
    /// about 1 KiB, the box comes from the allocator's per-thread cache (README,
    /// Performance). Built as they are, an `async fn` handler of `/ik` and its JSON
    /// extractor took 3,512 and 1,744 bytes.
    #[test]
    fn the_fk_and_ik_handlers_and_the_json_extractor_have_small_futures() {
        assert!(
            future_size(&super::fk::compute_fk) <= 512,
            "{}",
            future_size(&super::fk::compute_fk)
        );
        assert!(
            future_size(&super::ik::solve_ik) <= 768,
            "{}",
            future_size(&super::ik::solve_ik)
        );
        let dir = tempfile::tempdir().unwrap();
        let state = crate::app::build_state(&crate::app::Config::with_data_dir(dir.path())).unwrap();
        let extracting = ApiJson::<IkRequest>::from_request(Request::new(axum::body::Body::empty()), &state);
        let size = std::mem::size_of_val(&extracting);
        assert!(size <= 640, "{size}");
    }
}
