//! The one error type of the extension, with structured fields, and its `Result` alias.

/// Everything that can go wrong in the extension.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The run configuration failed to load, parse or validate.
    #[error("config: {0}")]
    Config(#[from] l2e_core::Error),
    /// An environment, a plan decoding or the policy failed in l2e-actor.
    #[error("{0}")]
    Actor(#[from] l2e_actor::Error),
    /// The planner rejected a problem (a bad problem, not a missing path).
    #[error("planner: {0}")]
    Planner(#[from] l2e_planning::Error),
    /// An argument has the wrong value or shape; `field` names it as the caller wrote it.
    #[error("invalid {field}: {reason}")]
    Invalid {
        /// The argument (for example `action`).
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The planner found no plan for any of the redrawn starts.
    #[error("no plan after {draws} draws from seed {seed}: {reason}")]
    NoPlan {
        /// The seed the episode was reset with.
        seed: u64,
        /// Starts drawn.
        draws: u64,
        /// The planner's last reason.
        reason: String,
    },
    /// A method that needs an episode was called before `reset`.
    #[error("no episode: call reset first")]
    NoEpisode,
    /// A file could not be read or written.
    #[error("io on {path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        message: String,
    },
}

impl Error {
    /// An [`Error::Invalid`] for `field`.
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// The extension's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
