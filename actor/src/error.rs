//! The one error type of l2e-actor, with structured fields.

use l2e_core::Scenario;

/// Everything that can go wrong in l2e-actor.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum Error {
    /// A configuration value failed validation; `field` names it the way a user wrote it.
    #[error("invalid {field}: {reason}")]
    Invalid {
        /// The field (for example `push.action_noise`).
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// An environment was asked to run a scenario it does not implement.
    #[error("scenario {scenario} is not simulated by the {env} environment")]
    WrongScenario {
        /// The scenario that was asked for.
        scenario: Scenario,
        /// The environment (`push` or `maze`).
        env: &'static str,
    },
    /// A flat buffer handed to a batch has the wrong length.
    #[error("{what}: expected {expected} values, got {got}")]
    BadLength {
        /// Which buffer (for example `actions`).
        what: &'static str,
        /// The length it must have.
        expected: usize,
        /// The length it had.
        got: usize,
    },
    /// The plan source of an evaluation failed (for example the planner found no path).
    #[error("planning failed for episode {episode}: {message}")]
    Plan {
        /// Index of the episode.
        episode: usize,
        /// The planner's message.
        message: String,
    },
    /// A batch was built from no environments or from environments of different scenarios.
    #[error("invalid batch: {reason}")]
    Batch {
        /// What is wrong with it.
        reason: String,
    },
    /// The run configuration failed to load or does not fit the actor.
    #[error("config: {message}")]
    Config {
        /// What is wrong (the core error names the key).
        message: String,
    },
    /// A gRPC call failed.
    #[error("{service} rpc failed ({code}): {message}")]
    Rpc {
        /// The service called (`planner`, `replay`, `learner`).
        service: &'static str,
        /// The gRPC status code.
        code: String,
        /// The status message.
        message: String,
    },
    /// Connecting to or serving on an endpoint failed.
    #[error("transport to {endpoint}: {message}")]
    Transport {
        /// The endpoint (`host:port` or URL).
        endpoint: String,
        /// What happened.
        message: String,
    },
    /// A file or socket operation failed.
    #[error("io on {what}: {message}")]
    Io {
        /// The file or socket (for example the curve path).
        what: String,
        /// The OS error.
        message: String,
    },
    /// Published weights could not be read or do not fit the run.
    #[error("weights: {reason}")]
    Weights {
        /// What is wrong.
        reason: String,
    },
    /// The actor was told to stop while waiting (shutdown signal or step limit).
    #[error("stopped")]
    Stopped,
    /// A bug or an invariant that does not hold (a worker thread died).
    #[error("internal: {reason}")]
    Internal {
        /// What happened.
        reason: String,
    },
}

impl From<l2e_core::Error> for Error {
    fn from(e: l2e_core::Error) -> Self {
        match e {
            l2e_core::Error::File { ref path, .. } | l2e_core::Error::Curve { ref path, .. } => {
                Error::Io {
                    what: path.clone(),
                    message: e.to_string(),
                }
            }
            l2e_core::Error::Weights { .. } => Error::Weights {
                reason: e.to_string(),
            },
            e => Error::Config {
                message: e.to_string(),
            },
        }
    }
}

impl Error {
    /// Shorthand for [`Error::Invalid`].
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

impl Error {
    /// A failed call to `service`.
    pub fn rpc(service: &'static str, status: &tonic::Status) -> Self {
        Error::Rpc {
            service,
            code: format!("{:?}", status.code()),
            message: status.message().to_owned(),
        }
    }

    /// An IO error on `what`.
    pub fn io(what: impl Into<String>, e: &std::io::Error) -> Self {
        Error::Io {
            what: what.into(),
            message: e.to_string(),
        }
    }

    /// Shorthand for [`Error::Internal`].
    pub fn internal(reason: impl Into<String>) -> Self {
        Error::Internal {
            reason: reason.into(),
        }
    }
}

/// Result alias of l2e-actor.
pub type Result<T, E = Error> = std::result::Result<T, E>;
