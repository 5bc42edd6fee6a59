//! Reading what a client is still sending after an early answer.
//!
//! Some answers come before the request's body has been read: a 401, a 415, a 429, a 413
//! part-way. Closing the connection with the body's rest unread makes the kernel reset it,
//! and a client still writing then gets a broken pipe instead of the answer. So the answer
//! goes at once, with `Connection: close`, and the rest of the body is read and dropped
//! meanwhile, within a bound on bytes and time: the connection closes after that (a
//! lingering close). A client waiting for `100 Continue` has not sent its body and need
//! not; one too slow to send it (408) is not waited for again.

use std::future::Future;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::Duration;

use axum::body::{Body, Bytes};
use axum::extract::{Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::Response;
use http_body::{Body as _, Frame, SizeHint};
use tower::Service;

/// How much of an unread body is read before an early answer.
#[derive(Debug, Clone, Copy)]
pub struct Linger {
    /// Most bytes read and dropped.
    pub max_bytes: usize,
    /// Longest time spent reading them.
    pub within: Duration,
}

/// The request's body, handed back through `unread` when it is dropped before its end.
struct Tracked {
    inner: Option<Body>,
    unread: Arc<Mutex<Option<Body>>>,
}

impl http_body::Body for Tracked {
    type Data = Bytes;
    type Error = axum::Error;

    fn poll_frame(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Result<Frame<Bytes>, axum::Error>>> {
        match self.inner.as_mut() {
            Some(body) => Pin::new(body).poll_frame(cx),
            None => Poll::Ready(None),
        }
    }

    fn is_end_stream(&self) -> bool {
        self.inner.as_ref().is_none_or(http_body::Body::is_end_stream)
    }

    fn size_hint(&self) -> SizeHint {
        self.inner
            .as_ref()
            .map_or_else(|| SizeHint::with_exact(0), http_body::Body::size_hint)
    }
}

impl Drop for Tracked {
    fn drop(&mut self) {
        if let Some(body) = self.inner.take() {
            if !http_body::Body::is_end_stream(&body) {
                if let Ok(mut unread) = self.unread.lock() {
                    *unread = Some(body);
                }
            }
        }
    }
}

/// Reads and drops `body` up to the bounds; whether it ended within them.
async fn drain(mut body: Body, bounds: Linger) -> bool {
    let read = async {
        let mut seen = 0usize;
        while let Some(frame) = std::future::poll_fn(|cx| Pin::new(&mut body).poll_frame(cx)).await {
            let Ok(frame) = frame else { return false };
            if let Some(data) = frame.data_ref() {
                seen += data.len();
                if seen > bounds.max_bytes {
                    return false;
                }
            }
        }
        true
    };
    tokio::time::timeout(bounds.within, read).await.unwrap_or(false)
}

/// The middleware: answers as the inner service does; after an early answer, reads what the
/// client still sends and closes the connection.
// Not an `async fn`, which keeps its arguments (the request) twice in its future
// (rust-lang/rust#62958): that future is boxed for every request.
pub fn linger(State(bounds): State<Linger>, request: Request, mut next: Next) -> impl Future<Output = Response> + Send {
    let waits_for_continue = request
        .headers()
        .get(header::EXPECT)
        .is_some_and(|v| v.as_bytes().eq_ignore_ascii_case(b"100-continue"));
    let unread = Arc::new(Mutex::new(None));
    let (parts, body) = request.into_parts();
    let tracked = Tracked {
        inner: Some(body),
        unread: unread.clone(),
    };
    // `Next::call` rather than `Next::run`, an `async fn` too.
    let answering = next.call(Request::from_parts(parts, Body::new(tracked)));
    async move {
        let Ok(mut response) = answering.await;
        let rest = unread.lock().ok().and_then(|mut u| u.take());
        if let Some(rest) = rest {
            response
                .headers_mut()
                .insert(header::CONNECTION, HeaderValue::from_static("close"));
            if !waits_for_continue && response.status() != StatusCode::REQUEST_TIMEOUT {
                // While this task holds the body, the connection goes on reading it.
                tokio::spawn(async move {
                    drain(rest, bounds).await;
                });
            }
        }
        response
    }
}
