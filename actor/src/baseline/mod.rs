//! Baselines (reference section 7): plan execution, plan execution with an inverse dynamics model (and its training data), and their evaluation loop.

pub mod eval;
pub mod idm;
pub mod idm_data;
pub mod plan_exec;

pub use eval::{EvalReport, evaluate};
pub use idm::{IdmController, InverseDynamics};
pub use idm_data::{IdmCollectConfig, IdmTransitions, IdmVariant, collect_idm};
pub use plan_exec::{Controller, PlanExecution};
