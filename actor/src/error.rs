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

/// Result alias of l2e-actor.
pub type Result<T, E = Error> = std::result::Result<T, E>;
