//! The stop flag shared by the rollout thread (polled) and the async tasks (awaited).

use tokio::sync::watch;

/// Raised once when the actor must stop (shutdown signal, step limit, fatal error).
#[derive(Debug, Clone)]
pub struct Stop {
    tx: std::sync::Arc<watch::Sender<bool>>,
    rx: watch::Receiver<bool>,
}

impl Default for Stop {
    fn default() -> Self {
        Self::new()
    }
}

impl Stop {
    /// A flag not raised yet.
    pub fn new() -> Self {
        let (tx, rx) = watch::channel(false);
        Stop {
            tx: std::sync::Arc::new(tx),
            rx,
        }
    }

    /// Raises the flag (idempotent).
    pub fn raise(&self) {
        self.tx.send_replace(true);
    }

    /// Whether the flag is raised.
    pub fn is_raised(&self) -> bool {
        *self.rx.borrow()
    }

    /// Completes once the flag is raised.
    pub async fn raised(&self) {
        let mut rx = self.rx.clone();
        let _ = rx.wait_for(|v| *v).await;
    }
}
