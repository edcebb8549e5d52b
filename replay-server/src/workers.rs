//! The relabelling worker pool: a dedicated rayon pool whose jobs the async handlers await through oneshot channels.

use crate::error::{Error, Result};
use tokio::sync::oneshot;

/// A pool of named worker threads for relabelling and committing episodes.
#[derive(Debug)]
pub struct Workers {
    pool: rayon::ThreadPool,
}

impl Workers {
    /// `threads` workers named `replay-relabel-N`.
    pub fn new(threads: usize) -> Result<Self> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("replay-relabel-{i}"))
            .build()
            .map_err(|e| Error::WorkerPool {
                reason: e.to_string(),
            })?;
        Ok(Workers { pool })
    }

    /// Queues `f` on the pool; the receiver yields its result.
    pub fn submit<T: Send + 'static>(
        &self,
        f: impl FnOnce() -> T + Send + 'static,
    ) -> oneshot::Receiver<T> {
        let (tx, rx) = oneshot::channel();
        self.pool.spawn(move || {
            let _ = tx.send(f());
        });
        rx
    }
}
