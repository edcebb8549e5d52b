//! Baselines that need no learning (reference section 7): open-loop plan execution and its evaluation loop.

pub mod eval;
pub mod plan_exec;

pub use eval::{EvalReport, evaluate};
pub use plan_exec::{Controller, PlanExecution};
