//! The daemon's listening socket: each connection served by hyper's HTTP/1
//! with a header deadline (which also closes a connection left idle between
//! requests), a write deadline (a client that stops reading), a cap on open
//! connections, and a stop that first makes the
//! running campaigns safe. `api` builds the routes; this file only decides
//! who gets served and for how long.

use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpListener;
use tokio::sync::Semaphore;
use tokio::time::Sleep;

/// How long a client has to send a request's headers, from the moment it
/// connects or its last answer went out. A slow-header client, or a socket
/// opened and left idle, is closed after this.
pub const HEADER_TIMEOUT: Duration = Duration::from_secs(10);

/// The most connections served at once; one more is closed at once (and
/// idle ones make room within [`HEADER_TIMEOUT`]). Well under a default
/// descriptor limit of 1024 would be too few for the tests' 1000 idle
/// sockets, and each connection costs a few kilobytes.
pub const MAX_CONNECTIONS: usize = 4096;

/// How long an answer may wait for a client to take it: a client that
/// stops reading (and would hold its connection, and the kernel's buffers,
/// for ever) is cut off after this.
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(30);

/// A connection whose writes must make progress within [`WRITE_TIMEOUT`].
struct WriteDeadline<S> {
    inner: S,
    stalled: Option<Pin<Box<Sleep>>>,
}

impl<S: AsyncWrite + Unpin> WriteDeadline<S> {
    /// `poll` made no progress: fail once the stall outlasts the deadline.
    fn stalled<T>(
        &mut self,
        cx: &mut Context<'_>,
        poll: Poll<std::io::Result<T>>,
    ) -> Poll<std::io::Result<T>> {
        if poll.is_ready() {
            self.stalled = None;
            return poll;
        }
        let timer = self
            .stalled
            .get_or_insert_with(|| Box::pin(tokio::time::sleep(WRITE_TIMEOUT)));
        match timer.as_mut().poll(cx) {
            Poll::Ready(()) => Poll::Ready(Err(std::io::Error::new(
                std::io::ErrorKind::TimedOut,
                "the client stopped reading its answers",
            ))),
            Poll::Pending => Poll::Pending,
        }
    }
}

impl<S: AsyncRead + Unpin> AsyncRead for WriteDeadline<S> {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_read(cx, buf)
    }
}

impl<S: AsyncWrite + Unpin> AsyncWrite for WriteDeadline<S> {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<std::io::Result<usize>> {
        let poll = Pin::new(&mut self.inner).poll_write(cx, buf);
        self.stalled(cx, poll)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        let poll = Pin::new(&mut self.inner).poll_flush(cx);
        self.stalled(cx, poll)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.inner).poll_shutdown(cx)
    }
}

/// The most bytes of request line and headers a connection buffers.
pub const MAX_HEADER_BYTES: usize = 32 * 1024;

/// Serve `router` on `listener` until `stop` resolves, giving each client
/// `header_timeout` to send a request's headers.
pub async fn serve(
    listener: TcpListener,
    router: Router,
    header_timeout: Duration,
    stop: impl std::future::Future<Output = ()>,
) -> std::io::Result<()> {
    let open = Arc::new(Semaphore::new(MAX_CONNECTIONS));
    tokio::pin!(stop);
    loop {
        let accepted = tokio::select! {
            biased;
            () = &mut stop => return Ok(()),
            accepted = listener.accept() => accepted,
        };
        let stream = match accepted {
            Ok((stream, _)) => stream,
            // Out of descriptors or a connection reset before it was taken:
            // wait a moment for idle connections to time out, go on.
            Err(_) => {
                tokio::time::sleep(Duration::from_millis(20)).await;
                continue;
            }
        };
        let Ok(permit) = open.clone().try_acquire_owned() else {
            drop(stream);
            continue;
        };
        let service = TowerToHyperService::new(router.clone());
        tokio::spawn(async move {
            let connection = hyper::server::conn::http1::Builder::new()
                .timer(TokioTimer::new())
                .header_read_timeout(header_timeout)
                // A request's line and headers fit in 32 KiB and 100
                // headers, or it is refused (431) before it is buffered.
                .max_buf_size(MAX_HEADER_BYTES)
                .max_headers(100)
                .serve_connection(
                    TokioIo::new(WriteDeadline {
                        inner: stream,
                        stalled: None,
                    }),
                    service,
                );
            let _ = connection.await;
            drop(permit);
        });
    }
}
