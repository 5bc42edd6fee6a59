//! Answers held in memory for clients that have not read them yet, bounded per client and
//! for all clients together.
//!
//! An answer stays in the server's memory from when it is made until its last byte has been
//! written to the socket. `--max-response-bytes` bounds one answer and the connection limits
//! bound how many there are, but a client that asks for large answers and reads them slowly,
//! or not at all, holds their product (64 connections × 64 MB per address, 900 × 64 MB for
//! all) until the send timeout cuts it off. This layer bounds the sum instead: an answer of
//! [`COUNTED_FROM`] bytes or more counts whole from when its head is ready until neither its
//! body nor any of the frames hyper took from it is left, which is when its buffers are
//! freed (a frame is a slice that keeps its whole buffer alive, so counting an answer down
//! as its frames go would count memory that is still held). An answer that would take its
//! client over its share is refused with 429; one that would take all clients over the
//! total, with 503. A client holding nothing always gets its answer however large, unless
//! the total is full (`--max-response-bytes` bounds one answer).
//!
//! Smaller answers are not counted: they pass through untouched, without a lock or an
//! allocation, and the connection limit bounds them (900 × 64 KiB).

use std::collections::HashMap;
use std::convert::Infallible;
use std::future::Future;
use std::net::IpAddr;
use std::pin::Pin;
use std::sync::{Arc, Mutex, PoisonError};
use std::task::{ready, Context, Poll};

use axum::body::{Body, Bytes};
use axum::extract::Request;
use axum::response::{IntoResponse, Response};
use http_body::{Body as _, Frame, SizeHint};
use tower::{Layer, Service};

use super::{rate, ApiError};

/// Answers of at least this many bytes are counted.
pub const COUNTED_FROM: u64 = 64 * 1024;

/// A response extension for an answer whose bytes are not its own copy (a static asset): it
/// holds no memory the answer's client could pile up, and is not counted.
#[derive(Debug, Clone, Copy)]
pub struct SharedBytes;

/// The bytes of counted answers not yet written to their sockets, per client and in all, and
/// their bounds.
#[derive(Debug)]
pub struct UnreadAnswers {
    max_total: u64,
    max_per_client: u64,
    held: Mutex<Held>,
}

#[derive(Debug, Default)]
struct Held {
    total: u64,
    /// Only clients holding bytes have an entry (at most one per open connection).
    clients: HashMap<IpAddr, u64>,
}

/// Why an answer was not sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// Its client already holds `held` bytes, and `bytes` more would pass `max`.
    Client { held: u64, bytes: u64, max: u64 },
    /// All clients together hold `held` bytes, and `bytes` more would pass `max`.
    Server { held: u64, bytes: u64, max: u64 },
}

impl UnreadAnswers {
    /// Bounds of `max_total` bytes for all clients and `max_per_client` for each; 0 is no
    /// bound (as for the rate limits).
    pub fn new(max_total: u64, max_per_client: u64) -> Arc<UnreadAnswers> {
        let unbounded_at_zero = |max: u64| if max == 0 { u64::MAX } else { max };
        Arc::new(UnreadAnswers {
            max_total: unbounded_at_zero(max_total),
            max_per_client: unbounded_at_zero(max_per_client),
            held: Mutex::new(Held::default()),
        })
    }

    fn held(&self) -> std::sync::MutexGuard<'_, Held> {
        // Nothing panics while holding it; a poisoned count is still a count.
        self.held.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Counts an answer of `bytes` for `client` (unknown: counted in the total only), or says
    /// why not.
    pub fn hold(self: &Arc<Self>, client: Option<IpAddr>, bytes: u64) -> Result<Hold, Refusal> {
        let mut held = self.held();
        let of_client = client.map_or(0, |c| held.clients.get(&c).copied().unwrap_or(0));
        if of_client > 0 && of_client.saturating_add(bytes) > self.max_per_client {
            return Err(Refusal::Client {
                held: of_client,
                bytes,
                max: self.max_per_client,
            });
        }
        if held.total > 0 && held.total.saturating_add(bytes) > self.max_total {
            return Err(Refusal::Server {
                held: held.total,
                bytes,
                max: self.max_total,
            });
        }
        held.total += bytes;
        if let Some(client) = client {
            *held.clients.entry(client).or_insert(0) += bytes;
        }
        metrics::gauge!("urdfkin_unread_answer_bytes").set(held.total as f64);
        Ok(Hold {
            answers: self.clone(),
            client,
            bytes,
        })
    }

    fn release(&self, client: Option<IpAddr>, bytes: u64) {
        let mut held = self.held();
        held.total = held.total.saturating_sub(bytes);
        if let Some(client) = client {
            if let Some(of_client) = held.clients.get_mut(&client) {
                *of_client = of_client.saturating_sub(bytes);
                if *of_client == 0 {
                    held.clients.remove(&client);
                }
            }
        }
        metrics::gauge!("urdfkin_unread_answer_bytes").set(held.total as f64);
    }

    /// The bytes counted now: for all clients, and for `client`.
    pub fn counted(&self, client: Option<IpAddr>) -> (u64, u64) {
        let held = self.held();
        let of_client = client.and_then(|c| held.clients.get(&c).copied()).unwrap_or(0);
        (held.total, of_client)
    }
}

/// An answer's bytes, counted until this is dropped: when neither its body nor any frame
/// taken from it is left (shared by them, see [`HeldBody`]), or when it is refused.
#[derive(Debug)]
pub struct Hold {
    answers: Arc<UnreadAnswers>,
    client: Option<IpAddr>,
    bytes: u64,
}

impl Drop for Hold {
    fn drop(&mut self) {
        self.answers.release(self.client, self.bytes);
    }
}

/// A data frame's bytes that keep their answer's [`Hold`] until hyper has written and
/// dropped them.
struct HeldBytes {
    bytes: Bytes,
    _hold: Arc<Hold>,
}

impl AsRef<[u8]> for HeldBytes {
    fn as_ref(&self) -> &[u8] {
        &self.bytes
    }
}

pin_project_lite::pin_project! {
    /// A counted answer's body: it and each data frame it hands on share the answer's hold,
    /// which is released when the last of them is dropped.
    pub struct HeldBody {
        #[pin]
        inner: Body,
        hold: Arc<Hold>,
    }
}

impl HeldBody {
    /// `inner`, counted by `hold`.
    pub fn new(inner: Body, hold: Hold) -> HeldBody {
        HeldBody {
            inner,
            hold: Arc::new(hold),
        }
    }
}

impl http_body::Body for HeldBody {
    type Data = Bytes;
    type Error = axum::Error;

    fn poll_frame(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Result<Frame<Bytes>, axum::Error>>> {
        let this = self.project();
        let frame = ready!(this.inner.poll_frame(cx));
        let hold = this.hold;
        Poll::Ready(frame.map(|frame| {
            frame.map(|frame| {
                frame.map_data(|bytes| {
                    Bytes::from_owner(HeldBytes {
                        bytes,
                        _hold: hold.clone(),
                    })
                })
            })
        }))
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.inner.size_hint()
    }
}

/// Adds [`CountUnread`] around a service.
#[derive(Debug, Clone)]
pub struct UnreadLayer {
    pub answers: Arc<UnreadAnswers>,
    /// Whether the client's address is the proxy's `X-Forwarded-For` (see [`rate::client_address`]).
    pub trust_proxy: bool,
}

impl<S> Layer<S> for UnreadLayer {
    type Service = CountUnread<S>;

    fn layer(&self, inner: S) -> CountUnread<S> {
        CountUnread {
            inner,
            answers: self.answers.clone(),
            trust_proxy: self.trust_proxy,
        }
    }
}

/// Counts `inner`'s large answers, and refuses those beyond the bounds.
#[derive(Debug, Clone)]
pub struct CountUnread<S> {
    inner: S,
    answers: Arc<UnreadAnswers>,
    trust_proxy: bool,
}

impl<S> Service<Request> for CountUnread<S>
where
    S: Service<Request, Response = Response, Error = Infallible>,
{
    type Response = Response;
    type Error = Infallible;
    type Future = Counted<S::Future>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Infallible>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, request: Request) -> Self::Future {
        let client = rate::client_address(&request, self.trust_proxy);
        Counted {
            future: self.inner.call(request),
            answers: self.answers.clone(),
            client,
        }
    }
}

pin_project_lite::pin_project! {
    /// The inner service's answer, counted once ready.
    pub struct Counted<F> {
        #[pin]
        future: F,
        answers: Arc<UnreadAnswers>,
        client: Option<IpAddr>,
    }
}

impl<F> Future for Counted<F>
where
    F: Future<Output = Result<Response, Infallible>>,
{
    type Output = Result<Response, Infallible>;

    fn poll(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Self::Output> {
        let this = self.project();
        let Ok(response) = ready!(this.future.poll(cx));
        Poll::Ready(Ok(count(this.answers, *this.client, response)))
    }
}

/// `response` as it goes out: untouched when small or shared, counted when large, or the
/// refusal that replaces it.
fn count(answers: &Arc<UnreadAnswers>, client: Option<IpAddr>, response: Response) -> Response {
    // A body of unknown length (none is, today) counts what it is known to hold: counted as
    // unbounded, it would refuse every other large answer while it is sent.
    let hint = response.body().size_hint();
    let bytes = hint.upper().unwrap_or(hint.lower());
    if bytes < COUNTED_FROM || response.extensions().get::<SharedBytes>().is_some() {
        return response;
    }
    match answers.hold(client, bytes) {
        Ok(hold) => response.map(|body| Body::new(HeldBody::new(body, hold))),
        Err(refusal) => ApiError::UnreadAnswers(refusal).into_response(),
    }
}

/// Bytes as the messages write them: `12.3 MB`.
struct Megabytes(u64);

impl std::fmt::Display for Megabytes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.1} MB", self.0 as f64 / 1e6)
    }
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Refusal::Client { held, bytes, max } => write!(
                f,
                "this client has not yet read {} of earlier answers (its connections hold them), and this answer's {} \
                 would take it over its {}: read them first, or ask for less at a time (other clients are not affected)",
                Megabytes(held),
                Megabytes(bytes),
                Megabytes(max)
            ),
            Refusal::Server { held, bytes, max } => write!(
                f,
                "the server holds {} of answers its clients have not read yet, and this answer's {} would take it over \
                 {}: try again shortly",
                Megabytes(held),
                Megabytes(bytes),
                Megabytes(max)
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use std::net::Ipv4Addr;

    use super::*;

    fn ip(last: u8) -> Option<IpAddr> {
        Some(IpAddr::V4(Ipv4Addr::new(192, 0, 2, last)))
    }

    #[test]
    fn zero_is_no_bound() {
        let answers = UnreadAnswers::new(0, 0);
        let holds: Vec<Hold> = (0..3).map(|_| answers.hold(ip(1), u64::MAX / 4).unwrap()).collect();
        assert_eq!(answers.counted(ip(1)).1, 3 * (u64::MAX / 4));
        drop(holds);
    }

    #[test]
    fn a_client_is_held_to_its_share_and_all_clients_to_the_total() {
        let answers = UnreadAnswers::new(250, 100);
        // Nothing held: any answer goes, even one over the share.
        let first = answers.hold(ip(1), 150).unwrap();
        assert_eq!(
            answers.hold(ip(1), 1).unwrap_err(),
            Refusal::Client {
                held: 150,
                bytes: 1,
                max: 100
            }
        );
        let second = answers.hold(ip(2), 60).unwrap();
        let third = answers.hold(ip(2), 40).unwrap();
        assert_eq!(answers.counted(ip(2)), (250, 100));
        assert_eq!(
            answers.hold(ip(3), 1).unwrap_err(),
            Refusal::Server {
                held: 250,
                bytes: 1,
                max: 250
            }
        );
        drop(first);
        assert_eq!(answers.counted(ip(1)), (100, 0));
        let _fourth = answers.hold(ip(1), 150).unwrap();
        drop((second, third));
        assert_eq!(answers.counted(ip(2)), (150, 0));
        // A client with nothing held has no entry left behind.
        assert_eq!(answers.held().clients.len(), 1);
    }

    async fn next_frame(body: &mut HeldBody) -> Option<Result<Frame<Bytes>, axum::Error>> {
        std::future::poll_fn(|cx| Pin::new(&mut *body).poll_frame(cx)).await
    }

    #[tokio::test]
    async fn an_answer_is_counted_until_its_body_and_every_frame_taken_from_it_are_gone() {
        let answers = UnreadAnswers::new(u64::MAX, u64::MAX);
        let bytes: Vec<u8> = (0..300_000).map(|i| (i % 251) as u8).collect();
        let chunks = [&bytes[..100_000], &bytes[100_000..]].map(|c| Ok::<_, std::io::Error>(Bytes::copy_from_slice(c)));
        let hold = answers.hold(ip(1), bytes.len() as u64).unwrap();
        let mut body = HeldBody::new(Body::from_stream(futures_util::stream::iter(chunks)), hold);
        let first = next_frame(&mut body).await.unwrap().unwrap().into_data().unwrap();
        let second = next_frame(&mut body).await.unwrap().unwrap().into_data().unwrap();
        assert!(next_frame(&mut body).await.is_none());
        assert_eq!([&first[..], &second[..]].concat(), bytes);
        // The body is done, but hyper still holds frames it has not written: still counted.
        drop(body);
        let whole = (bytes.len() as u64, bytes.len() as u64);
        assert_eq!(answers.counted(ip(1)), whole);
        // A part of a frame keeps it too (hyper writes a frame in pieces).
        let rest = second.slice(50_000..);
        drop((first, second));
        assert_eq!(answers.counted(ip(1)), whole);
        drop(rest);
        assert_eq!(answers.counted(ip(1)), (0, 0));

        // Dropped before its end (the connection closed), with a frame still out.
        let hold = answers.hold(ip(1), bytes.len() as u64).unwrap();
        let mut body = HeldBody::new(Body::from(bytes.clone()), hold);
        assert_eq!(body.size_hint().exact(), Some(bytes.len() as u64));
        let frame = next_frame(&mut body).await.unwrap().unwrap();
        drop(body);
        assert_eq!(answers.counted(ip(1)).1, bytes.len() as u64);
        drop(frame);
        assert_eq!(answers.counted(ip(1)), (0, 0));
    }

    #[test]
    fn small_and_shared_answers_pass_untouched_and_refusals_say_why() {
        let answers = UnreadAnswers::new(u64::MAX, 100_000);
        let small = count(&answers, ip(1), Body::from(vec![b'x'; 1000]).into_response());
        assert_eq!(small.body().size_hint().exact(), Some(1000));
        let mut shared = Body::from(vec![b'x'; 200_000]).into_response();
        shared.extensions_mut().insert(SharedBytes);
        let _shared = count(&answers, ip(1), shared);
        assert_eq!(answers.counted(ip(1)), (0, 0));
        let _large = count(&answers, ip(1), Body::from(vec![b'x'; 200_000]).into_response());
        assert_eq!(answers.counted(ip(1)), (200_000, 200_000));
        let refused = count(&answers, ip(1), Body::from(vec![b'x'; 200_000]).into_response());
        assert_eq!(refused.status(), 429);
        let refused = count(&answers, None, Body::from(vec![b'x'; 200_000]).into_response());
        assert_eq!(refused.status(), 200, "an unknown client has no share of its own");
        // A body of unknown length is not taken as unbounded (which would refuse all others).
        let answers = UnreadAnswers::new(1_000_000, 1_000_000);
        let chunks = vec![Ok::<_, std::io::Error>(Bytes::from(vec![b'x'; 200_000]))];
        let streamed = count(
            &answers,
            ip(1),
            Body::from_stream(futures_util::stream::iter(chunks)).into_response(),
        );
        assert_eq!(streamed.status(), 200);
        assert_eq!(answers.counted(ip(1)), (0, 0));
    }
}
