//! The one error type of l2e-planner, with structured fields and its mapping to gRPC status codes.

use l2e_proto::status::ServiceError;
use tonic::Code;

/// Everything that can go wrong in l2e-planner.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A problem that cannot be planned as given, or has no plan (l2e-planning's error).
    #[error(transparent)]
    Planning(#[from] l2e_planning::Error),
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
    /// An invalid request field (l2e-planning's [`l2e_planning::Error::InvalidArgument`]).
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::Planning(l2e_planning::Error::invalid(field, reason))
    }
}

impl ServiceError for Error {
    /// The gRPC status code of this error (the one place this crate chooses
    /// codes): INVALID_ARGUMENT for bad input, RESOURCE_EXHAUSTED for a
    /// request past a bound, FAILED_PRECONDITION for a problem that has no
    /// plan (draw a new episode), INTERNAL for the rest.
    fn code(&self) -> Code {
        match self {
            Error::Planning(e) => match e {
                l2e_planning::Error::InvalidArgument { .. } => Code::InvalidArgument,
                l2e_planning::Error::NoPath { .. } | l2e_planning::Error::NoClearPlan { .. } => {
                    Code::FailedPrecondition
                }
                l2e_planning::Error::Internal { .. } => Code::Internal,
            },
            Error::Exhausted { .. } => Code::ResourceExhausted,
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
        l2e_proto::status::status(&e)
    }
}

/// Result alias of l2e-planner.
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_and_messages() {
        let e: Error = l2e_planning::Error::invalid("push.finger_x", "not a finite number")
            .within("problems[3]")
            .into();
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
        let s = tonic::Status::from(Error::from(l2e_planning::Error::NoPath { iterations: 500 }));
        assert_eq!(s.code(), Code::FailedPrecondition);
        assert!(
            s.message().contains("draw a new episode"),
            "{}",
            s.message()
        );
        assert!(!s.message().ends_with('.'));
        assert_eq!(
            Error::from(l2e_planning::Error::NoClearPlan { tries: 3 }).code(),
            Code::FailedPrecondition
        );
        let core = l2e_planning::Error::from(l2e_core::Error::invalid("plan", "x"));
        assert_eq!(Error::from(core).code(), Code::Internal);
    }
}
