//! The one error type of l2e-bench: the errors of the crates it times, and its own setup failures.

/// Everything that can go wrong while setting up or running a benchmark.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A benchmark argument out of range; `field` names it.
    #[error("invalid {field}: {reason}")]
    Invalid {
        /// The argument (for example `reps`).
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A socket or runtime could not be set up; `what` names it.
    #[error("{what}: {message}")]
    Io {
        /// What was being set up (for example `127.0.0.1:0`).
        what: String,
        /// The OS error.
        message: String,
    },
    /// A gRPC connection failed.
    #[error("transport: {0}")]
    Transport(#[from] tonic::transport::Error),
    /// A gRPC call failed.
    #[error("rpc: {0}")]
    Rpc(#[from] tonic::Status),
    /// l2e-core failed (configuration, relabelling).
    #[error(transparent)]
    Core(#[from] l2e_core::Error),
    /// The actor failed.
    #[error(transparent)]
    Actor(#[from] l2e_actor::Error),
    /// The replay shard failed.
    #[error(transparent)]
    Replay(#[from] l2e_replay::Error),
    /// The planner service failed.
    #[error(transparent)]
    Planner(#[from] l2e_planner::Error),
    /// A benchmark's own check failed (a rejected insert, a missing plan, a dead task).
    #[error("internal: {reason}")]
    Internal {
        /// What happened.
        reason: String,
    },
}

impl Error {
    /// Shorthand for [`Error::Invalid`].
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// Shorthand for [`Error::Internal`].
    pub fn internal(reason: impl Into<String>) -> Self {
        Error::Internal {
            reason: reason.into(),
        }
    }

    /// Shorthand for [`Error::Io`].
    pub fn io(what: &str, e: &std::io::Error) -> Self {
        Error::Io {
            what: what.to_string(),
            message: e.to_string(),
        }
    }
}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Self {
        Error::io("socket", &e)
    }
}

/// Result alias of l2e-bench.
pub type Result<T, E = Error> = std::result::Result<T, E>;
