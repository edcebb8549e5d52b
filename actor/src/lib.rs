//! l2e-actor: environments (pushing on rapier3d, the 2D maze), batched stepping and environment benchmarks.
//!
//! Rollout, policy inference and baselines build on [`env::Env`] and [`env::EnvBatch`].

pub mod baseline;
pub mod bench;
pub mod env;
pub mod error;
pub mod policy;

pub use env::{Env, EnvBatch, EpisodeStart, MazeConfig, MazeEnv, PushConfig, PushEnv, PushStats};
pub use error::{Error, Result};
