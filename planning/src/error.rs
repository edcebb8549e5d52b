//! The one error type of l2e-planning, with structured fields (the planner service maps it to gRPC status codes).

/// Everything that can go wrong while validating a problem or planning it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A problem that can never be planned as given; `field` names it the way
    /// the request spells it (`push.finger_x`; the service adds `problems[3].`).
    #[error("{field}: {reason}")]
    InvalidArgument {
        /// The field, for example `push.finger_x`.
        field: String,
        /// What is wrong with it.
        reason: String,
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
    /// A bug: a plan the planner built failed core validation.
    #[error("internal: {reason}")]
    Internal {
        /// What happened.
        reason: String,
    },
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
}

impl From<l2e_core::Error> for Error {
    /// Core errors reach the planners only from plans they built themselves, so they are bugs.
    fn from(e: l2e_core::Error) -> Self {
        Error::Internal {
            reason: e.to_string(),
        }
    }
}

/// Result alias of l2e-planning.
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_are_prefixed_and_other_errors_pass() {
        let e = Error::invalid("push.finger_x", "not a finite number").within("problems[3]");
        assert_eq!(
            e.to_string(),
            "problems[3].push.finger_x: not a finite number"
        );
        let e = Error::NoPath { iterations: 500 }.within("problems[0]");
        assert!(e.to_string().contains("draw a new episode"), "{e}");
        assert!(!e.to_string().ends_with('.'));
        let core = l2e_core::Error::invalid("plan", "x");
        assert!(matches!(Error::from(core), Error::Internal { .. }));
    }
}
