//! The PyO3 surface (`l2e._l2e`): sessions, batches, the HER reward, the reference rollout and the pure-Rust policy.

mod arrays;
mod batch;
mod policy;
mod reference;
mod session;

use crate::error::Error;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        use l2e_actor::Error as A;
        match e {
            Error::Invalid { .. }
            | Error::Config(_)
            | Error::Planner(_)
            | Error::Actor(
                A::Invalid { .. }
                | A::BadLength { .. }
                | A::WrongScenario { .. }
                | A::Weights { .. },
            ) => PyValueError::new_err(e.to_string()),
            Error::Io { .. } => PyOSError::new_err(e.to_string()),
            _ => PyRuntimeError::new_err(e.to_string()),
        }
    }
}

/// The extension module.
#[pymodule]
fn _l2e(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<session::PySession>()?;
    m.add_class::<batch::PyBatch>()?;
    m.add_class::<policy::PyPolicy>()?;
    m.add_function(wrap_pyfunction!(session::her_rewards, m)?)?;
    m.add_function(wrap_pyfunction!(session::resolved_config, m)?)?;
    m.add_function(wrap_pyfunction!(reference::reference_rollout, m)?)?;
    m.add_function(wrap_pyfunction!(reference::reference_actions, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
