//! The one error type of l2e-bench-learner: the learner's errors and the benchmarks' own setup failures.

/// Everything that can go wrong while setting up or running a learner benchmark.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A benchmark argument out of range; `field` names it.
    #[error("invalid {field}: {reason}")]
    Invalid {
        /// The argument (for example `--agents`).
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The learner failed (settings, an update, the policy export).
    #[error(transparent)]
    Learner(#[from] l2e_learner::Error),
    /// The shared-memory weights bus failed.
    #[error(transparent)]
    Runtime(#[from] l2e_runtime::Error),
    /// A socket or runtime could not be set up; `what` names it.
    #[error("{what}: {source}")]
    Io {
        /// What was being set up (for example `127.0.0.1:0`).
        what: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// A gRPC connection failed.
    #[error("transport: {0}")]
    Transport(#[from] tonic::transport::Error),
    /// A gRPC call failed.
    #[error("rpc: {0}")]
    Rpc(#[from] tonic::Status),
    /// Stable-Baselines3's timing could not run or printed no rate.
    #[error("sb3 timing: {reason}")]
    Sb3 {
        /// What went wrong.
        reason: String,
    },
    /// A benchmark's own check failed (a stream that ended, a version not received in time).
    #[error("{bench}: {reason}")]
    Check {
        /// The benchmark.
        bench: &'static str,
        /// What went wrong.
        reason: String,
    },
}

/// This crate's result.
pub type Result<T> = std::result::Result<T, Error>;
