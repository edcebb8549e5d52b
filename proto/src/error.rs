//! The error type of the protocol helpers.

/// Why protocol scenario `value` has no core scenario.
fn scenario_value_reason(value: i32) -> String {
    let expected = "expected push-basic, push-obstacle or maze";
    if value == 0 {
        format!("unspecified ({expected})")
    } else {
        format!("unknown value {value} ({expected})")
    }
}

/// A protocol helper failed: a bad name, a bad byte length or a message whose
/// shapes disagree.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Error {
    /// A scenario name that is none of the known ones.
    #[error("unknown scenario {name:?} (expected push-basic, push-obstacle or maze)")]
    UnknownScenario {
        /// The name given.
        name: String,
    },
    /// A protocol scenario value with no core scenario (unknown, or 0: unspecified).
    #[error("{}", scenario_value_reason(*value))]
    ScenarioValue {
        /// The value on the wire.
        value: i32,
    },
    /// A role name that is none of the known ones.
    #[error("unknown role {name:?} (expected planner, replay, learner, actor or evaluator)")]
    UnknownRole {
        /// The name given.
        name: String,
    },
    /// A byte column whose length is not a multiple of 4.
    #[error("f32 column of {len} bytes is not a multiple of 4")]
    BadByteLength {
        /// The length in bytes.
        len: usize,
    },
    /// A field whose length disagrees with the dimensions it must have.
    #[error("{message}.{field} has {actual} values, expected {expected}")]
    BadLength {
        /// The message, for example `Episode`.
        message: &'static str,
        /// The field, for example `observations`.
        field: &'static str,
        /// The length it must have.
        expected: usize,
        /// The length it has.
        actual: usize,
    },
    /// A field that must be set or non-zero is not.
    #[error("{message}.{field} is missing")]
    Missing {
        /// The message, for example `Episode`.
        message: &'static str,
        /// The field, for example `plan`.
        field: &'static str,
    },
}

/// The result of a protocol helper.
pub type Result<T, E = Error> = std::result::Result<T, E>;
