//! Shutdown signals shared by every binary: the first ctrl-c or SIGTERM starts an orderly drain, a second exits at once.

use std::future::Future;

/// Completes on the first ctrl-c or SIGTERM; a second one exits the process
/// at once with status 130. The handlers are installed when this is called
/// (inside a tokio runtime), before the future is first polled, so a signal
/// that comes while a service starts is not lost to the default action.
pub fn signal() -> impl Future<Output = ()> + Send + 'static {
    let mut listeners = Listeners::install();
    async move {
        listeners.recv().await;
        tracing::info!("signal received, draining (a second signal exits at once)");
        tokio::spawn(async move {
            listeners.recv().await;
            tracing::warn!("second signal, exiting now");
            std::process::exit(130);
        });
    }
}

/// The process's SIGTERM and SIGINT streams (unix), installed at once.
#[cfg(unix)]
struct Listeners {
    term: Option<tokio::signal::unix::Signal>,
    int: Option<tokio::signal::unix::Signal>,
}

#[cfg(unix)]
impl Listeners {
    fn install() -> Self {
        use tokio::signal::unix::{SignalKind, signal};
        Listeners {
            term: signal(SignalKind::terminate()).ok(),
            int: signal(SignalKind::interrupt()).ok(),
        }
    }

    /// The next SIGTERM or SIGINT (never, when neither could be installed).
    async fn recv(&mut self) {
        match (&mut self.term, &mut self.int) {
            (Some(term), Some(int)) => {
                tokio::select! {
                    _ = term.recv() => {}
                    _ = int.recv() => {}
                }
            }
            (Some(one), None) | (None, Some(one)) => {
                one.recv().await;
            }
            (None, None) => std::future::pending().await,
        }
    }
}

/// Ctrl-c where there are no unix signals.
#[cfg(not(unix))]
struct Listeners;

#[cfg(not(unix))]
impl Listeners {
    fn install() -> Self {
        Listeners
    }

    async fn recv(&mut self) {
        let _ = tokio::signal::ctrl_c().await;
    }
}
