//! The environments test episodes run in: a batch of M stepped together (the evaluator, `l2e eval --envs M`) or one environment lent by the caller.

use crate::env::{Env, EnvBatch, EpisodeStart};
use crate::error::{Error, Result};
use l2e_core::Scenario;

/// Environment slots that are reset one by one and stepped together.
pub trait TestEnvs {
    /// The scenario.
    fn scenario(&self) -> Scenario;
    /// Number of slots (at least one).
    fn len(&self) -> usize;
    /// Always false: there is at least one slot.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Resets slot `i` with `seed` (used as given).
    fn reset(&mut self, i: usize, seed: u64);
    /// The start slot `i` was reset to.
    fn start(&self, i: usize) -> &EpisodeStart;
    /// Steps every slot; `actions` is slots x action_dim, row-major.
    fn step(&mut self, actions: &[f32]) -> Result<()>;
    /// Slot `i`'s observation.
    fn observation(&self, i: usize) -> &[f32];
    /// Slot `i`'s achieved goal (state-wide).
    fn achieved(&self, i: usize) -> &[f32];
    /// Whether slot `i` reaches its goal.
    fn success(&self, i: usize) -> bool;
}

impl<E: Env> TestEnvs for EnvBatch<E> {
    fn scenario(&self) -> Scenario {
        EnvBatch::scenario(self)
    }

    fn len(&self) -> usize {
        EnvBatch::len(self)
    }

    fn reset(&mut self, i: usize, seed: u64) {
        self.reset_one(i, seed);
    }

    fn start(&self, i: usize) -> &EpisodeStart {
        self.env(i).start()
    }

    fn step(&mut self, actions: &[f32]) -> Result<()> {
        EnvBatch::step(self, actions)
    }

    fn observation(&self, i: usize) -> &[f32] {
        let od = EnvBatch::scenario(self).obs_dim();
        &self.observations()[i * od..(i + 1) * od]
    }

    fn achieved(&self, i: usize) -> &[f32] {
        let sd = EnvBatch::scenario(self).state_dim();
        &self.achieved_goals()[i * sd..(i + 1) * sd]
    }

    fn success(&self, i: usize) -> bool {
        EnvBatch::success(self, i)
    }
}

/// One environment borrowed from the caller, as a single slot.
#[derive(Debug)]
pub struct SingleEnv<'e, E: Env> {
    env: &'e mut E,
    observation: Vec<f32>,
    achieved: Vec<f32>,
}

impl<'e, E: Env> SingleEnv<'e, E> {
    /// The slot of `env`.
    pub fn new(env: &'e mut E) -> Self {
        let mut single = SingleEnv {
            observation: vec![0.0; env.obs_dim()],
            achieved: vec![0.0; env.state_dim()],
            env,
        };
        single.refresh();
        single
    }

    fn refresh(&mut self) {
        self.env.observation(&mut self.observation);
        self.env.achieved_goal(&mut self.achieved);
    }
}

impl<E: Env> TestEnvs for SingleEnv<'_, E> {
    fn scenario(&self) -> Scenario {
        self.env.scenario()
    }

    fn len(&self) -> usize {
        1
    }

    fn reset(&mut self, _i: usize, seed: u64) {
        self.env.reset(seed);
        self.refresh();
    }

    fn start(&self, _i: usize) -> &EpisodeStart {
        self.env.start()
    }

    fn step(&mut self, actions: &[f32]) -> Result<()> {
        let ad = self.env.action_dim();
        if actions.len() != ad {
            return Err(Error::BadLength {
                what: "actions",
                expected: ad,
                got: actions.len(),
            });
        }
        self.env.step(actions);
        self.refresh();
        Ok(())
    }

    fn observation(&self, _i: usize) -> &[f32] {
        &self.observation
    }

    fn achieved(&self, _i: usize) -> &[f32] {
        &self.achieved
    }

    fn success(&self, _i: usize) -> bool {
        self.env.success()
    }
}
