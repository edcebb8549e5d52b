//! The one error type of l2e-planner, with structured fields and its mapping to gRPC status codes.

use tonic::Code;

/// Everything that can go wrong in l2e-planner.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A problem or request that can never be planned as given; `field` names
    /// it the way the request spells it (`problems[3].push.finger_x`).
    #[error("{field}: {reason}")]
    InvalidArgument {
        /// The field, for example `problems[3].push.finger_x`.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A request past one of the service's bounds (RESOURCE_EXHAUSTED).
    #[error("{field}: {reason} (limit {limit}: {value})")]
    Exhausted {
        /// What the request asked for, for example `problems`.
        field: String,
        /// What is wrong with it.
        reason: String,
        /// The bound, as its flag is spelled (`--max-response-bytes`).
        limit: &'static str,
        /// The bound's value.
        value: u64,
    },
    /// RRT* found no collision-free path in its iterations; the caller should
    /// draw a new episode (reference 4.3).
    #[error(
        "no collision-free path from start to goal after {iterations} RRT* iterations; \
         draw a new episode"
    )]
    NoPath {
        /// RRT* iterations run.
        iterations: usize,
    },
    /// Every draw of the intermediate keyframes of an obstacle-pushing plan
    /// put the finger or the box into the bar.
    #[error(
        "no plan that keeps finger and box out of the bar in {tries} draws of the \
         intermediate keyframes; draw a new episode"
    )]
    NoClearPlan {
        /// Draws tried.
        tries: usize,
    },
    /// A run configuration that cannot serve (for example no worker threads).
    #[error("config: {reason}")]
    Config {
        /// What is wrong.
        reason: String,
    },
    /// The planning worker pool could not be built or dropped a job.
    #[error("worker pool: {reason}")]
    WorkerPool {
        /// What happened.
        reason: String,
    },
    /// A bug: a plan the planner built failed core validation.
    #[error("internal: {reason}")]
    Internal {
        /// What happened.
        reason: String,
    },
    /// Reading the listener's address or another socket operation failed.
    #[error("io: {0}")]
    Io(#[from] std::io::Error),
    /// The gRPC server failed.
    #[error("transport: {0}")]
    Transport(#[from] tonic::transport::Error),
    /// The reflection service could not be built from the descriptor sets.
    #[error("reflection: {0}")]
    Reflection(#[from] tonic_reflection::server::Error),
}

impl Error {
    /// Shorthand for [`Error::InvalidArgument`].
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidArgument {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// The same error with `prefix.` in front of an invalid field's name
    /// (`push.box` becomes `problems[3].push.box`); other errors pass unchanged.
    pub fn within(self, prefix: &str) -> Self {
        match self {
            Error::InvalidArgument { field, reason } => Error::InvalidArgument {
                field: format!("{prefix}.{field}"),
                reason,
            },
            other => other,
        }
    }

    /// The gRPC status code of this error: INVALID_ARGUMENT for bad input,
    /// RESOURCE_EXHAUSTED for a request past a bound,
    /// FAILED_PRECONDITION for a problem that has no plan (draw a new
    /// episode), INTERNAL for the rest.
    pub fn code(&self) -> Code {
        match self {
            Error::InvalidArgument { .. } => Code::InvalidArgument,
            Error::Exhausted { .. } => Code::ResourceExhausted,
            Error::NoPath { .. } | Error::NoClearPlan { .. } => Code::FailedPrecondition,
            Error::Config { .. }
            | Error::WorkerPool { .. }
            | Error::Internal { .. }
            | Error::Io(_)
            | Error::Transport(_)
            | Error::Reflection(_) => Code::Internal,
        }
    }
}

impl From<Error> for tonic::Status {
    fn from(e: Error) -> Self {
        tonic::Status::new(e.code(), e.to_string())
    }
}

impl From<l2e_core::Error> for Error {
    /// Core errors reach the planner only from plans it built itself, so they are bugs.
    fn from(e: l2e_core::Error) -> Self {
        Error::Internal {
            reason: e.to_string(),
        }
    }
}

/// Result alias of l2e-planner.
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_and_messages() {
        let e = Error::invalid("push.finger_x", "not a finite number").within("problems[3]");
        assert_eq!(
            e.to_string(),
            "problems[3].push.finger_x: not a finite number"
        );
        let s = tonic::Status::from(e);
        assert_eq!(s.code(), Code::InvalidArgument);
        assert_eq!(
            s.message(),
            "problems[3].push.finger_x: not a finite number"
        );
        let s = tonic::Status::from(Error::NoPath { iterations: 500 });
        assert_eq!(s.code(), Code::FailedPrecondition);
        assert!(
            s.message().contains("draw a new episode"),
            "{}",
            s.message()
        );
        assert!(!s.message().ends_with('.'));
        assert_eq!(
            Error::NoClearPlan { tries: 3 }.code(),
            Code::FailedPrecondition
        );
        let core = l2e_core::Error::invalid("plan", "x");
        assert_eq!(Error::from(core).code(), Code::Internal);
    }
}
