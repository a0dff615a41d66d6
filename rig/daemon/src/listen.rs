//! The daemon's listening socket: each connection served by hyper's HTTP/1
//! with a header deadline (which also closes a connection left idle between
//! requests), a cap on open connections, and a stop that first makes the
//! running campaigns safe. `api` builds the routes; this file only decides
//! who gets served and for how long.

use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use std::sync::Arc;
use std::time::Duration;
use tokio::net::TcpListener;
use tokio::sync::Semaphore;

/// How long a client has to send a request's headers, from the moment it
/// connects or its last answer went out. A slow-header client, or a socket
/// opened and left idle, is closed after this.
pub const HEADER_TIMEOUT: Duration = Duration::from_secs(10);

/// The most connections served at once; one more is closed at once (and
/// idle ones make room within [`HEADER_TIMEOUT`]). Well under a default
/// descriptor limit of 1024 would be too few for the tests' 1000 idle
/// sockets, and each connection costs a few kilobytes.
pub const MAX_CONNECTIONS: usize = 4096;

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
                .serve_connection(TokioIo::new(stream), service);
            let _ = connection.await;
            drop(permit);
        });
    }
}
