//! Each request observed once, by one layer: its access-log line and its metrics.
//!
//! The line is one flat event (target `urdfkin::access`, so `RUST_LOG` can turn it off alone)
//! written when the answer's head is ready: method, path, status, latency, client address
//! and request id. The request runs inside a `request` span
//! carrying only its id, so anything logged while answering it (a panic, a store error)
//! names the request it belongs to. The line itself is written outside the span: a JSON
//! formatter would otherwise read the span's fields back and nest them in every line.
//!
//! A hand-written layer rather than `from_fn` and tower-http's `TraceLayer`: it boxes
//! nothing and formats no span fields it would then parse again (the two cost about a
//! quarter of a small request's time in the server's own code).

use std::convert::Infallible;
use std::future::Future;
use std::net::IpAddr;
use std::pin::Pin;
use std::task::{ready, Context, Poll};
use std::time::Instant;

use axum::extract::Request;
use axum::http::{HeaderValue, Method, Uri};
use axum::response::Response;
use tower::{Layer, Service};

use super::{metrics, rate};

/// The header whose value is the request's id (set before this layer runs).
pub static REQUEST_ID: axum::http::HeaderName = axum::http::HeaderName::from_static("x-request-id");

/// Adds [`Observe`] around a service.
#[derive(Debug, Clone, Copy)]
pub struct ObserveLayer {
    /// Whether the client's address is the proxy's `X-Forwarded-For` (see [`rate::client_address`]).
    pub trust_proxy: bool,
}

impl<S> Layer<S> for ObserveLayer {
    type Service = Observe<S>;

    fn layer(&self, inner: S) -> Observe<S> {
        Observe {
            inner,
            trust_proxy: self.trust_proxy,
        }
    }
}

/// The access log and metrics around `inner`.
#[derive(Debug, Clone)]
pub struct Observe<S> {
    inner: S,
    trust_proxy: bool,
}

/// What the access-log line says of the request, taken before it is handed on.
struct Seen {
    started: Instant,
    method: Method,
    uri: Uri,
    client: Option<IpAddr>,
    request_id: Option<HeaderValue>,
}

impl Seen {
    /// The request's id as the log shows it: `-` when it has none.
    fn request_id(&self) -> &str {
        self.request_id.as_ref().and_then(|v| v.to_str().ok()).unwrap_or("-")
    }
}

/// The most bytes of a path the line shows: a request line can be tens of kilobytes, and
/// each would otherwise be copied whole into the log.
const LOGGED_PATH_BYTES: usize = 512;

/// A path as the line shows it: its first [`LOGGED_PATH_BYTES`], then `…` when longer.
struct Clipped<'a>(&'a str);

impl std::fmt::Display for Clipped<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0.len() <= LOGGED_PATH_BYTES {
            return f.write_str(self.0);
        }
        // As `model::clip` clips, without a `String` of its own.
        f.write_str(crate::model::prefix_on_char(self.0, LOGGED_PATH_BYTES))?;
        f.write_str("…")
    }
}

/// A client's address as the line shows it: `-` when unknown.
struct Client(Option<IpAddr>);

impl std::fmt::Display for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            // Dotted decimal in one piece: `Ipv4Addr`'s own formatting goes through the
            // formatter for each octet and dot, about 1,500 instructions a line.
            Some(IpAddr::V4(ip)) => {
                let mut text = [0u8; 15];
                let mut len = 0;
                for (i, octet) in ip.octets().into_iter().enumerate() {
                    if i > 0 {
                        text[len] = b'.';
                        len += 1;
                    }
                    let mut buffer = itoa::Buffer::new();
                    let digits = buffer.format(octet).as_bytes();
                    text[len..len + digits.len()].copy_from_slice(digits);
                    len += digits.len();
                }
                f.pad(std::str::from_utf8(&text[..len]).map_err(|_| std::fmt::Error)?)
            }
            Some(ip) => ip.fmt(f),
            None => f.write_str("-"),
        }
    }
}

impl<S> Service<Request> for Observe<S>
where
    S: Service<Request, Response = Response, Error = Infallible>,
{
    type Response = Response;
    type Error = Infallible;
    type Future = Observed<S::Future>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Infallible>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, request: Request) -> Self::Future {
        let seen = Seen {
            started: Instant::now(),
            method: request.method().clone(),
            uri: request.uri().clone(),
            client: rate::client_address(&request, self.trust_proxy),
            request_id: request.headers().get(&REQUEST_ID).cloned(),
        };
        let span = tracing::info_span!("request", request_id = %seen.request_id());
        let future = span.in_scope(|| self.inner.call(request));
        Observed {
            future,
            span,
            seen: Some(seen),
        }
    }
}

pin_project_lite::pin_project! {
    /// The inner service's answer, polled inside the request's span; logged and counted
    /// once ready, or as abandoned if dropped before (the client went away).
    pub struct Observed<F> {
        #[pin]
        future: F,
        span: tracing::Span,
        seen: Option<Seen>,
    }

    impl<F> PinnedDrop for Observed<F> {
        fn drop(this: Pin<&mut Self>) {
            if let Some(seen) = this.project().seen.take() {
                seen.log(Ending::Abandoned);
            }
        }
    }
}

/// The status an abandoned request is logged and counted with: nginx's "client closed
/// request" (no answer was sent).
pub const ABANDONED: u16 = 499;

/// How a request ended: answered with a status, or dropped first.
enum Ending {
    Answered(u16),
    Abandoned,
}

impl Seen {
    /// The request's access-log line and metrics.
    fn log(self, ending: Ending) {
        let status = match ending {
            Ending::Answered(status) => status,
            Ending::Abandoned => ABANDONED,
        };
        let latency = self.started.elapsed();
        metrics::record(self.uri.path(), &self.method, status, latency);
        // One field list for both lines, each with its message as a literal (a formatted
        // message costs every request a formatter).
        macro_rules! line {
            ($message:literal) => {
                tracing::info!(
                    target: "urdfkin::access",
                    method = %self.method,
                    path = %Clipped(self.uri.path()),
                    status,
                    latency_us = latency.as_micros() as u64,
                    client = %Client(self.client),
                    request_id = %self.request_id(),
                    $message
                )
            };
        }
        match ending {
            Ending::Answered(_) => line!("answered"),
            Ending::Abandoned => line!("abandoned: the client went away before the answer"),
        }
    }
}

impl<F> Future for Observed<F>
where
    F: Future<Output = Result<Response, Infallible>>,
{
    type Output = Result<Response, Infallible>;

    fn poll(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Self::Output> {
        let this = self.project();
        let Ok(response) = ready!(this.span.in_scope(|| this.future.poll(cx)));
        if let Some(seen) = this.seen.take() {
            seen.log(Ending::Answered(response.status().as_u16()));
        }
        Poll::Ready(Ok(response))
    }
}

#[cfg(test)]
mod tests {
    use std::net::{Ipv4Addr, Ipv6Addr};

    use proptest::prelude::*;

    use super::*;

    proptest! {
        #[test]
        fn a_client_is_shown_as_its_address_is(v4 in any::<u32>(), v6 in any::<u128>()) {
            for ip in [IpAddr::V4(Ipv4Addr::from(v4)), IpAddr::V6(Ipv6Addr::from(v6))] {
                prop_assert_eq!(Client(Some(ip)).to_string(), ip.to_string());
                prop_assert_eq!(format!("{:>40}", Client(Some(ip))), format!("{ip:>40}"));
            }
        }
    }

    #[test]
    fn a_long_path_is_clipped_on_a_character() {
        let short = "/robots/abc";
        assert_eq!(Clipped(short).to_string(), short);
        let exact = "a".repeat(LOGGED_PATH_BYTES);
        assert_eq!(Clipped(&exact).to_string(), exact);
        let long = format!("/{}", "é".repeat(LOGGED_PATH_BYTES));
        let shown = Clipped(&long).to_string();
        assert!(
            shown.ends_with('…') && shown.len() <= LOGGED_PATH_BYTES + '…'.len_utf8(),
            "{}",
            shown.len()
        );
        assert!(long.starts_with(shown.trim_end_matches('…')));
    }

    #[test]
    fn a_client_is_shown_whole_at_the_extremes() {
        for ip in [Ipv4Addr::UNSPECIFIED, Ipv4Addr::BROADCAST, Ipv4Addr::LOCALHOST] {
            assert_eq!(Client(Some(IpAddr::V4(ip))).to_string(), ip.to_string());
        }
        assert_eq!(Client(None).to_string(), "-");
    }
}
