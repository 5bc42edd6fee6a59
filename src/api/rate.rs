//! Per-client rate limits for the requests that cost the server most: uploads, and large
//! bodies (batches). Excess gets 429 with `Retry-After`; other clients are unaffected.
//!
//! The client is the connection's peer address, or with `--trust-proxy` the last address of
//! `X-Forwarded-For` (only behind a proxy that sets it: otherwise any client could pick its
//! own key). Every upload counts, refused or not: guessing a token is rate-limited too.

use std::future::Future;
use std::net::{IpAddr, SocketAddr};
use std::num::NonZeroU32;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::{ConnectInfo, Request, State};
use axum::http::{header, HeaderValue, Method};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use futures_util::future::{ready, Either};
use futures_util::FutureExt;
use governor::clock::{Clock, DefaultClock};
use governor::{DefaultKeyedRateLimiter, Quota, RateLimiter};
use tower::Service;

use super::ApiError;

/// Bodies above this size count as batches.
pub const BATCH_BODY_BYTES: u64 = 64 * 1024;

/// Keys kept before old ones are pruned.
const PRUNE_ABOVE: usize = 10_000;

/// The limits and their per-client state.
#[derive(Debug, Clone)]
pub struct RateLimits {
    uploads: Option<Arc<DefaultKeyedRateLimiter<IpAddr>>>,
    batches: Option<Arc<DefaultKeyedRateLimiter<IpAddr>>>,
    trust_proxy: bool,
}

fn limiter(per_minute: u32) -> Option<Arc<DefaultKeyedRateLimiter<IpAddr>>> {
    let rate = NonZeroU32::new(per_minute)?;
    // A burst of a quarter of the minute's share (at least 1).
    let burst = NonZeroU32::new((per_minute / 4).max(1)).unwrap_or(NonZeroU32::MIN);
    Some(Arc::new(RateLimiter::keyed(Quota::per_minute(rate).allow_burst(burst))))
}

impl RateLimits {
    /// `0` turns a limit off.
    pub fn new(uploads_per_minute: u32, batches_per_minute: u32, trust_proxy: bool) -> Self {
        RateLimits {
            uploads: limiter(uploads_per_minute),
            batches: limiter(batches_per_minute),
            trust_proxy,
        }
    }

    fn client(&self, request: &Request) -> Option<IpAddr> {
        client_address(request, self.trust_proxy)
    }
}

/// The address a request came from: the connection's peer, or with `trust_proxy` the last
/// address in `X-Forwarded-For` (the one the proxy added; earlier ones are the client's own
/// words, and anyone can write them).
pub fn client_address(request: &Request, trust_proxy: bool) -> Option<IpAddr> {
    if trust_proxy {
        let forwarded = request
            .headers()
            .get_all("x-forwarded-for")
            .iter()
            .next_back()
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.rsplit(',').next())
            .and_then(|ip| ip.trim().parse().ok());
        if forwarded.is_some() {
            return forwarded;
        }
    }
    request.extensions().get::<ConnectInfo<SocketAddr>>().map(|c| c.0.ip())
}

/// The middleware: checks the request's bucket, if it has one.
// Not an `async fn`, which keeps its arguments (the request) twice in its future
// (rust-lang/rust#62958): that future is boxed for every request.
pub fn limit(
    State(limits): State<RateLimits>,
    request: Request,
    mut next: Next,
) -> impl Future<Output = Response> + Send {
    let upload = request.method() == Method::POST && request.uri().path() == "/robots";
    // A body of unknown length (chunked) counts as large: its size is not known before it
    // is read, and it must not pass the limit by hiding its length.
    let large = match request.headers().get(header::CONTENT_LENGTH) {
        Some(length) => length
            .to_str()
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
            .is_none_or(|n| n > BATCH_BODY_BYTES),
        None => request.headers().contains_key(header::TRANSFER_ENCODING),
    };
    let bucket = match (upload, large) {
        (true, _) => limits.uploads.as_ref().map(|l| (l, "uploads")),
        (false, true) => limits.batches.as_ref().map(|l| (l, "large requests (batches)")),
        _ => None,
    };
    if let (Some((limiter, what)), Some(client)) = (bucket, limits.client(&request)) {
        if limiter.len() > PRUNE_ABOVE {
            limiter.retain_recent();
        }
        if let Err(not_until) = limiter.check_key(&client) {
            let wait = not_until.wait_time_from(DefaultClock::default().now());
            let seconds = wait.max(Duration::from_secs(1)).as_secs_f64().ceil() as u64;
            let mut response = ApiError::RateLimited(format!(
                "too many {what} from {client}: try again in {seconds} s (other clients are not affected)"
            ))
            .into_response();
            if let Ok(value) = HeaderValue::from_str(&seconds.to_string()) {
                response.headers_mut().insert(header::RETRY_AFTER, value);
            }
            return Either::Left(ready(response));
        }
    }
    // `Next::call` rather than `Next::run`, an `async fn` too.
    Either::Right(next.call(request).map(|answered| match answered {
        Ok(response) => response,
        Err(never) => match never {},
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn behind_a_proxy_the_client_is_the_address_the_proxy_added() {
        let request = |forwarded: &[&str]| {
            let mut builder = axum::http::Request::builder();
            for f in forwarded {
                builder = builder.header("x-forwarded-for", *f);
            }
            let mut request = builder.body(axum::body::Body::empty()).unwrap();
            request
                .extensions_mut()
                .insert(ConnectInfo(SocketAddr::from(([10, 0, 0, 1], 4000))));
            request
        };
        let ip = |s: &str| Some(s.parse::<IpAddr>().unwrap());
        // A client's own X-Forwarded-For comes first; the proxy appends the real address.
        assert_eq!(client_address(&request(&["6.6.6.6, 192.0.2.7"]), true), ip("192.0.2.7"));
        assert_eq!(
            client_address(&request(&["6.6.6.6", "192.0.2.7"]), true),
            ip("192.0.2.7")
        );
        assert_eq!(client_address(&request(&["192.0.2.7"]), false), ip("10.0.0.1"));
        assert_eq!(client_address(&request(&[]), true), ip("10.0.0.1"));
        assert_eq!(client_address(&request(&["not an address"]), true), ip("10.0.0.1"));
    }
}
