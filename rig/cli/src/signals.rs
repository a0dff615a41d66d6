//! The signals that end a long-running command: Ctrl-C and SIGTERM, for the
//! emulators, `rig run` (which then stops the hardware) and the daemon.

/// Ctrl-C or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
            .expect("installing a SIGTERM handler");
        tokio::select! {
            _ = ctrl_c => {},
            _ = term.recv() => {},
        }
    }
    #[cfg(not(unix))]
    {
        let _ = ctrl_c.await;
    }
}

/// A cancel flag that Ctrl-C or SIGTERM sets, watched on a thread of its
/// own: a run that keeps its runtime's one thread busy (trials in parallel)
/// is still told at once. The thread ends when the flag's receivers are
/// all gone.
pub fn cancel_on_shutdown() -> tokio::sync::watch::Receiver<bool> {
    let (stop, cancel) = tokio::sync::watch::channel(false);
    std::thread::spawn(move || {
        let Ok(runtime) = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
        else {
            return;
        };
        runtime.block_on(async {
            tokio::select! {
                () = shutdown_signal() => {
                    let _ = stop.send(true);
                }
                () = stop.closed() => {}
            }
        });
    });
    cancel
}
