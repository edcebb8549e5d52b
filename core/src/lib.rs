//! l2e-core: plans, FV-RS reward shaping, plan encoders, replay strategies, scenario geometry and run configuration (no IO, no tch, no rapier).

pub mod config;
pub mod encoder;
pub mod error;
pub mod geometry;
pub mod plan;
pub mod relabel;
pub mod reward;
pub mod scenario;

pub use error::{Error, Result};
pub use plan::Plan;
pub use reward::{RewardFn, RewardParams, Shaping};
pub use scenario::Scenario;
