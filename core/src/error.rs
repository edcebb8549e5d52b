//! The one error type of l2e-core, with structured fields.

/// Everything that can go wrong in l2e-core.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum Error {
    /// A value failed validation; `field` names it the way a user wrote it.
    #[error("invalid {field}: {reason}")]
    Invalid {
        /// The field (for example `plan[3][1]` or `replay.n`).
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A scenario name that is not one of push-basic, push-obstacle, maze.
    #[error("unknown scenario {name:?} (expected push-basic, push-obstacle or maze)")]
    UnknownScenario {
        /// The name that was given.
        name: String,
    },
    /// A configuration file that does not parse or does not validate.
    #[error("config: {message}")]
    Config {
        /// The parser's or validator's message, naming the key.
        message: String,
    },
    /// Trained network weights (a safetensors file) that cannot be used; `tensor`
    /// names the tensor or `metadata.<key>` at fault.
    #[error("weights tensor {tensor}: {reason}")]
    Weights {
        /// The tensor name (or `metadata.<key>`).
        tensor: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A file could not be opened, read or written; `op` says which.
    #[error("{path}: {op} failed: {reason}")]
    File {
        /// The file (or folder).
        path: String,
        /// What was being done (for example `open`, `read`, `write`).
        op: &'static str,
        /// The operating system's or encoder's message.
        reason: String,
    },
    /// A line of a learning-curve file (`curve.csv`) that cannot be read or taken.
    #[error("{path}:{line}: {reason}")]
    Curve {
        /// The curve file.
        path: String,
        /// The 1-based line at fault.
        line: u64,
        /// What is wrong there, naming the column.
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

/// Result alias of l2e-core.
pub type Result<T, E = Error> = std::result::Result<T, E>;
