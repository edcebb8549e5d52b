//! l2e-actor: environments (pushing on rapier3d, the 2D maze), pure-Rust policy inference, the actor and evaluator runtime and the baselines.
//!
//! Rollout, policy inference and baselines build on [`env::Env`] and
//! [`env::EnvBatch`]; [`runtime::run`] is the `l2e-actor` service.

pub mod baseline;
pub mod env;
pub mod error;
pub mod evaluation;
pub mod policy;
pub mod runtime;

pub use env::{Env, EnvBatch, EpisodeStart, MazeConfig, MazeEnv, PushConfig, PushEnv, PushStats};
pub use error::{Error, Result};
pub use runtime::{Actor, ActorConfig, run};
