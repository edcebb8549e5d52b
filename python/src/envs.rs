//! The actors' environments built from a run configuration, exactly as an actor builds them (`env.*` keys into `PushConfig` / `MazeConfig`).

use crate::error::Result;
use l2e_actor::{Env, MazeConfig, MazeEnv, PushConfig, PushEnv};
use l2e_core::Scenario;
use l2e_core::config::EnvConfig;

/// The pushing configuration an actor derives from `env` for `scenario`.
pub fn push_config(scenario: Scenario, env: &EnvConfig) -> PushConfig {
    PushConfig {
        obstacle: scenario == Scenario::PushObstacle,
        action_noise: env.action_noise,
        drift: env.drift,
        clip_before_perturb: env.clip_before_perturb,
        random_finger_start: env.random_finger_start,
    }
}

/// The maze configuration an actor derives from `env`.
pub fn maze_config(env: &EnvConfig) -> MazeConfig {
    MazeConfig {
        obstacles: env.maze_obstacles,
        action_noise: env.action_noise,
    }
}

/// One environment of `scenario` configured by `env` (reset with seed 0).
pub fn build(scenario: Scenario, env: &EnvConfig) -> Result<Box<dyn Env>> {
    Ok(if scenario.is_push() {
        Box::new(PushEnv::new(push_config(scenario, env))?)
    } else {
        Box::new(MazeEnv::new(maze_config(env))?)
    })
}
