//! The reference trajectory: an actor's environment reset with a seed and stepped with given actions through the `Env` trait alone, no planner, no wrapper.
//!
//! The Python tests compare the Gymnasium environments with this (and with
//! the JSON the `trajectory` example writes from the same function), so a
//! wrapper that reorders, rescales or re-seeds anything is caught.

use crate::envs;
use crate::error::{Error, Result};
use l2e_core::Scenario;
use l2e_core::config::EnvConfig;
use l2e_core::geometry::ACTION_LIMIT;

/// The raw arrays of one trajectory: T + 1 observations and achieved goals
/// (the reset's first), T successes.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Observations, (T + 1) x obs_dim, row-major.
    pub observations: Vec<f32>,
    /// Achieved goals (state-wide), (T + 1) x state_dim, row-major.
    pub achieved: Vec<f32>,
    /// Whether the environment's success test held after each step.
    pub success: Vec<bool>,
}

/// Resets an environment of `scenario` configured by `env` with `seed` and
/// steps it with `actions` (T x action_dim, policy actions: the environment
/// receives `0.1 * a`, as from the rollout).
pub fn rollout(
    scenario: Scenario,
    env_config: &EnvConfig,
    seed: u64,
    actions: &[f32],
) -> Result<Trajectory> {
    let (od, sd, ad) = (
        scenario.obs_dim(),
        scenario.state_dim(),
        scenario.action_dim(),
    );
    if !actions.len().is_multiple_of(ad) {
        return Err(Error::invalid(
            "actions",
            format!("{} values are not rows of {ad}", actions.len()),
        ));
    }
    let steps = actions.len() / ad;
    let mut env = envs::build(scenario, env_config)?;
    env.reset(seed);
    let mut t = Trajectory {
        observations: vec![0.0; (steps + 1) * od],
        achieved: vec![0.0; (steps + 1) * sd],
        success: Vec::with_capacity(steps),
    };
    env.observation(&mut t.observations[..od]);
    env.achieved_goal(&mut t.achieved[..sd]);
    let mut scaled = vec![0.0f32; ad];
    for (k, a) in actions.chunks_exact(ad).enumerate() {
        for (s, x) in scaled.iter_mut().zip(a) {
            *s = x * ACTION_LIMIT;
        }
        env.step(&scaled);
        env.observation(&mut t.observations[(k + 1) * od..(k + 2) * od]);
        env.achieved_goal(&mut t.achieved[(k + 1) * sd..(k + 2) * sd]);
        t.success.push(env.success());
    }
    Ok(t)
}

/// `n` actions in [-1, 1]^A drawn from a fixed stream of `seed` (splitmix64; reproducible in any language).
pub fn actions(scenario: Scenario, seed: u64, n: usize) -> Vec<f32> {
    let mut x = seed;
    (0..n * scenario.action_dim())
        .map(|_| {
            x = l2e_actor::env::seed::splitmix64(x);
            // 24 high bits to [0, 1), then to [-1, 1).
            ((x >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use l2e_core::config::RunConfig;

    #[test]
    fn a_rollout_moves_and_repeats() {
        let run = RunConfig::default_for(Scenario::PushBasic);
        let a = actions(Scenario::PushBasic, 1, 30);
        assert!(a.iter().all(|v| (-1.0..1.0).contains(v)));
        let t = rollout(Scenario::PushBasic, run.env(), 5, &a).unwrap();
        assert_eq!(t.observations.len(), 31 * 10);
        assert_eq!(t.success.len(), 30);
        assert_ne!(
            t.observations[..3],
            t.observations[300..303],
            "the finger moved"
        );
        assert_eq!(t, rollout(Scenario::PushBasic, run.env(), 5, &a).unwrap());
        assert!(rollout(Scenario::PushBasic, run.env(), 5, &a[..4]).is_err());
    }
}
