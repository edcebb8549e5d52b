//! The one error type of l2e-runtime, with structured fields.

/// What can go wrong in the runtime: a security option, a balanced endpoint,
/// the metrics endpoint, the log format or the shared-memory weights channel.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Error {
    /// A security option (a flag and its file, or the token's environment
    /// variable) that cannot be used.
    #[error("{option}: {reason}")]
    Security {
        /// The option and its value, for example `--tls-cert /etc/l2e/cert.pem`.
        option: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A balanced endpoint whose name cannot be used or resolved.
    #[error("{endpoint}: {reason}")]
    Resolve {
        /// The endpoint given, for example `planner:50051`.
        endpoint: String,
        /// What is wrong with it, or why it resolved to no address.
        reason: String,
    },
    /// The metrics endpoint could not be set up.
    #[error("--metrics-listen {addr}: {reason}")]
    Metrics {
        /// The address given.
        addr: String,
        /// What went wrong.
        reason: String,
    },
    /// A value failed validation; `field` names it the way a user wrote it.
    #[error("invalid {field}: {reason}")]
    Invalid {
        /// The field (for example `log-format`).
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The shared-memory weights channel (iceoryx2) failed; `service` names the iceoryx2 service.
    #[error("weights service {service:?}: {op} failed: {reason}")]
    WeightsBus {
        /// The iceoryx2 service name (for example `l2e/run-1/weights`).
        service: String,
        /// What was being done (for example `open service`, `publish`, `receive`).
        op: &'static str,
        /// iceoryx2's error, with a hint where one helps.
        reason: String,
    },
}

impl Error {
    /// Shorthand for [`Error::Security`].
    pub fn security(option: impl Into<String>, reason: impl ToString) -> Self {
        Error::Security {
            option: option.into(),
            reason: reason.to_string(),
        }
    }

    /// Shorthand for [`Error::Invalid`].
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Result alias of l2e-runtime.
pub type Result<T, E = Error> = std::result::Result<T, E>;
