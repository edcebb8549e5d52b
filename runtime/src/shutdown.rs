//! Shutdown signals shared by every binary: the first ctrl-c or SIGTERM starts an orderly drain, a second exits at once.

/// Completes on the first ctrl-c or SIGTERM; a second one exits the process
/// at once with status 130. Must be awaited inside a tokio runtime.
pub async fn signal() {
    any_signal().await;
    tracing::info!("signal received, draining (a second signal exits at once)");
    tokio::spawn(async {
        any_signal().await;
        tracing::warn!("second signal, exiting now");
        std::process::exit(130);
    });
}

async fn any_signal() {
    let ctrl_c = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = ctrl_c => {}
                    _ = term.recv() => {}
                }
            }
            Err(_) => {
                let _ = ctrl_c.await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = ctrl_c.await;
    }
}
