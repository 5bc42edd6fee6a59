//! Accepting connections within bounds: a cap on open connections (all clients, and per
//! client address), a deadline for each request's headers (which also closes idle keep-alive
//! connections), a deadline for a response that its client stops reading, and a bounded
//! grace for in-flight requests at shutdown.
//!
//! `axum::serve` has none of these: 200 slowloris connections were never closed, and 1,030
//! idle ones locked every other client out.

use std::collections::HashMap;
use std::future::Future;
use std::io;
use std::net::{IpAddr, SocketAddr};
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::Duration;

use axum::extract::ConnectInfo;
use axum::Router;
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::server::graceful::GracefulShutdown;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpListener;
use tokio::sync::Semaphore;
use tower::ServiceExt;

/// How connections are bounded.
#[derive(Debug, Clone, Copy)]
pub struct ConnectionLimits {
    /// Most open connections, all clients together.
    pub max_connections: usize,
    /// Most open connections from one address.
    pub max_per_client: usize,
    /// Time to send a request's headers, and the most a keep-alive connection idles.
    pub header_timeout: Duration,
    /// The most a response waits for the kernel to take more of it (its client reading);
    /// then the connection is closed.
    pub send_timeout: Duration,
    /// Time in-flight requests get after shutdown begins.
    pub shutdown_grace: Duration,
    /// Each connection's socket send buffer (`SO_SNDBUF`), in bytes; 0 leaves the kernel's
    /// autotuning, which grows it to a few MB that a client not reading holds in the kernel.
    pub send_buffer_bytes: usize,
}

/// Open connections per client address.
#[derive(Debug, Default)]
struct PerClient(Mutex<HashMap<IpAddr, usize>>);

/// One open connection of a client, released when dropped.
struct ClientSlot {
    clients: Arc<PerClient>,
    ip: IpAddr,
}

impl PerClient {
    fn enter(self: &Arc<Self>, ip: IpAddr, max: usize) -> Option<ClientSlot> {
        let mut open = self.0.lock().unwrap_or_else(|p| p.into_inner());
        let count = open.entry(ip).or_insert(0);
        if *count >= max {
            return None;
        }
        *count += 1;
        Some(ClientSlot {
            clients: self.clone(),
            ip,
        })
    }
}

impl Drop for ClientSlot {
    fn drop(&mut self) {
        let mut open = self.clients.0.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(count) = open.get_mut(&self.ip) {
            *count -= 1;
            if *count == 0 {
                open.remove(&self.ip);
            }
        }
    }
}

/// A connection's stream whose writes fail with [`io::ErrorKind::TimedOut`] once one has
/// made no progress for `timeout`: a client that asks for a large answer and never reads it
/// would otherwise hold the answer's memory, and the connection, for as long as it likes.
/// Progress is the kernel taking bytes, which it does again only once about a third of the
/// send buffer has drained: a client that reads, but slowly, can be cut off too.
struct SendDeadline<S> {
    inner: S,
    timeout: Duration,
    /// The deadline, made when a write first finds the socket full and reset at each later
    /// stall (a large answer stalls hundreds of times). Boxed because a `Sleep` is not
    /// `Unpin`; a connection that never stalls never makes it.
    deadline: Option<Pin<Box<tokio::time::Sleep>>>,
    /// Whether `deadline` runs for the current stall (any progress ends it).
    stalled: bool,
}

impl<S> SendDeadline<S> {
    fn new(inner: S, timeout: Duration) -> Self {
        SendDeadline {
            inner,
            timeout,
            deadline: None,
            stalled: false,
        }
    }

    /// `poll` (a write, flush or shutdown) bounded by the deadline.
    fn bounded<T>(
        &mut self,
        cx: &mut Context<'_>,
        poll: impl FnOnce(Pin<&mut S>, &mut Context<'_>) -> Poll<io::Result<T>>,
    ) -> Poll<io::Result<T>>
    where
        S: Unpin,
    {
        match poll(Pin::new(&mut self.inner), cx) {
            Poll::Ready(result) => {
                self.stalled = false;
                Poll::Ready(result)
            }
            Poll::Pending => {
                let timeout = self.timeout;
                let deadline = match &mut self.deadline {
                    Some(deadline) if !self.stalled => {
                        deadline.as_mut().reset(tokio::time::Instant::now() + timeout);
                        deadline
                    }
                    Some(deadline) => deadline,
                    None => self.deadline.insert(Box::pin(tokio::time::sleep(timeout))),
                };
                self.stalled = true;
                match deadline.as_mut().poll(cx) {
                    Poll::Ready(()) => Poll::Ready(Err(io::Error::new(
                        io::ErrorKind::TimedOut,
                        "the client read none of the response in time",
                    ))),
                    Poll::Pending => Poll::Pending,
                }
            }
        }
    }
}

impl<S: AsyncRead + Unpin> AsyncRead for SendDeadline<S> {
    fn poll_read(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.inner).poll_read(cx, buf)
    }
}

impl<S: AsyncWrite + Unpin> AsyncWrite for SendDeadline<S> {
    fn poll_write(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<io::Result<usize>> {
        self.bounded(cx, |inner, cx| inner.poll_write(cx, buf))
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        self.bounded(cx, |inner, cx| inner.poll_write_vectored(cx, bufs))
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        self.bounded(cx, |inner, cx| inner.poll_flush(cx))
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        self.bounded(cx, |inner, cx| inner.poll_shutdown(cx))
    }
}

/// Whether `error` is a write given up by [`SendDeadline`].
fn is_send_timeout(error: &hyper::Error) -> bool {
    let mut source = std::error::Error::source(error);
    while let Some(e) = source {
        if let Some(io) = e.downcast_ref::<io::Error>() {
            return io.kind() == io::ErrorKind::TimedOut;
        }
        source = e.source();
    }
    false
}

/// Serves `app` on `listener` within `limits` until `shutdown` completes; then stops
/// accepting, and gives open requests `limits.shutdown_grace` to finish.
pub async fn serve(
    listener: TcpListener,
    app: Router,
    limits: &ConnectionLimits,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let open = Arc::new(Semaphore::new(limits.max_connections));
    let clients = Arc::new(PerClient::default());
    let graceful = GracefulShutdown::new();
    let mut refused_logged = std::time::Instant::now() - Duration::from_secs(60);
    tokio::pin!(shutdown);
    loop {
        let (stream, peer) = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok(accepted) => accepted,
                Err(e) => {
                    // Out of file descriptors, most often: wait for connections to close
                    // rather than spin.
                    tracing::warn!(error = %e, "accept failed");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            () = &mut shutdown => break,
        };
        let global = open.clone().try_acquire_owned();
        let slot = clients.enter(peer.ip(), limits.max_per_client);
        let (Ok(permit), Some(slot)) = (global, slot) else {
            // Closed at once: a client over its share, or a full server, costs one accept.
            crate::api::metrics::rejected("connection_limit");
            if refused_logged.elapsed() > Duration::from_secs(10) {
                tracing::warn!(client = %peer.ip(), "connection refused: connection limit reached");
                refused_logged = std::time::Instant::now();
            }
            drop(stream);
            continue;
        };
        let _ = stream.set_nodelay(true);
        if limits.send_buffer_bytes > 0 {
            // A hint the kernel may round (it doubles it for its bookkeeping).
            let _ = socket2::SockRef::from(&stream).set_send_buffer_size(limits.send_buffer_bytes);
        }
        let app = app.clone();
        let service = hyper::service::service_fn(move |mut request: hyper::Request<Incoming>| {
            request.extensions_mut().insert(ConnectInfo(peer));
            app.clone().oneshot(request)
        });
        let mut builder = hyper::server::conn::http1::Builder::new();
        builder
            .timer(TokioTimer::new())
            .header_read_timeout(limits.header_timeout)
            .keep_alive(true)
            // A client that sends its request and then shuts down its side (`curl` does
            // not, but `nc -N` and scripts do) still gets its answer.
            .half_close(true);
        let stream = SendDeadline::new(stream, limits.send_timeout);
        let connection = graceful.watch(builder.serve_connection(TokioIo::new(stream), service));
        tokio::spawn(async move {
            if let Err(e) = connection.await {
                // Requests the HTTP parser refused never reach the access log: say so here.
                if e.is_parse() || e.is_parse_too_large() {
                    crate::api::metrics::rejected("malformed_http");
                    tracing::info!(client = %peer.ip(), error = %e, "request refused by the HTTP parser (a 4xx answered by it)");
                } else if e.is_timeout() {
                    crate::api::metrics::rejected("header_timeout");
                    tracing::info!(client = %peer.ip(), "connection closed: headers not received in time");
                } else if is_send_timeout(&e) {
                    crate::api::metrics::rejected("send_timeout");
                    tracing::info!(client = %peer.ip(), "connection closed: the client read none of its answer in time");
                } else {
                    tracing::debug!(client = %peer, error = %e, "connection ended with an error");
                }
            }
            drop(permit);
            drop(slot);
        });
    }
    drop(listener);
    tokio::select! {
        () = graceful.shutdown() => tracing::info!("every connection closed"),
        () = tokio::time::sleep(limits.shutdown_grace) => {
            tracing::warn!(grace_secs = limits.shutdown_grace.as_secs(), "shutdown grace over: closing the remaining connections");
        }
    }
    Ok(())
}

/// The client address a request came from, as the connection saw it.
pub fn peer(request: &axum::extract::Request) -> Option<SocketAddr> {
    request.extensions().get::<ConnectInfo<SocketAddr>>().map(|c| c.0)
}
