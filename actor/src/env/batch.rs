//! A batch of M environments stepped together, with flat row-major observation and achieved-goal buffers.
//!
//! Environment i of a batch reset with `seed` is reset with
//! [`env_seed`]`(seed, i)`. With [`EnvBatch::set_parallel`] the environments
//! are stepped on the rayon pool; every environment owns its state and its
//! random stream, so the result is bitwise the same as stepping them in turn.

use super::Env;
use super::seed::env_seed;
use crate::error::{Error, Result};
use l2e_core::Scenario;
use rayon::prelude::*;

/// One environment with its action row and its observation and achieved-goal rows.
type Row<'a, E> = (((&'a mut E, &'a [f32]), &'a mut [f32]), &'a mut [f32]);

/// M environments of one scenario.
#[derive(Debug)]
pub struct EnvBatch<E: Env> {
    envs: Vec<E>,
    scenario: Scenario,
    obs: Vec<f32>,
    goals: Vec<f32>,
    parallel: bool,
}

impl<E: Env> EnvBatch<E> {
    /// A batch of the given environments (at least one, all of one scenario),
    /// stepped sequentially. Buffers hold the environments' current state.
    pub fn new(envs: Vec<E>) -> Result<Self> {
        let Some(first) = envs.first() else {
            return Err(Error::Batch {
                reason: "no environments".into(),
            });
        };
        let scenario = first.scenario();
        if let Some(e) = envs.iter().find(|e| e.scenario() != scenario) {
            return Err(Error::Batch {
                reason: format!("mixed scenarios {scenario} and {}", e.scenario()),
            });
        }
        let m = envs.len();
        let mut batch = EnvBatch {
            envs,
            scenario,
            obs: vec![0.0; m * scenario.obs_dim()],
            goals: vec![0.0; m * scenario.state_dim()],
            parallel: false,
        };
        batch.refresh();
        Ok(batch)
    }

    /// Steps the environments on the rayon pool (true) or in turn (false).
    pub fn set_parallel(&mut self, parallel: bool) {
        self.parallel = parallel;
    }

    /// Whether the environments are stepped in parallel.
    pub fn parallel(&self) -> bool {
        self.parallel
    }

    /// Number of environments M.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Always false: a batch has at least one environment.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// The scenario.
    pub fn scenario(&self) -> Scenario {
        self.scenario
    }

    /// The environments.
    pub fn envs(&self) -> &[E] {
        &self.envs
    }

    /// Environment `i`.
    pub fn env(&self, i: usize) -> &E {
        &self.envs[i]
    }

    /// Resets every environment, environment i with `env_seed(seed, i)`.
    pub fn reset(&mut self, seed: u64) {
        let run = |(i, e): (usize, &mut E)| e.reset(env_seed(seed, i));
        if self.parallel {
            self.envs.par_iter_mut().enumerate().for_each(run);
        } else {
            self.envs.iter_mut().enumerate().for_each(run);
        }
        self.refresh();
    }

    /// Resets environment `i` alone with `seed` (used as given, not mixed).
    pub fn reset_one(&mut self, i: usize, seed: u64) {
        self.envs[i].reset(seed);
        self.refresh_one(i);
    }

    /// Steps every environment; `actions` is M x action_dim, row-major.
    pub fn step(&mut self, actions: &[f32]) -> Result<()> {
        let (ad, od, sd) = (
            self.scenario.action_dim(),
            self.scenario.obs_dim(),
            self.scenario.state_dim(),
        );
        let expected = self.envs.len() * ad;
        if actions.len() != expected {
            return Err(Error::BadLength {
                what: "actions",
                expected,
                got: actions.len(),
            });
        }
        fn run<E: Env>((((e, a), o), g): Row<'_, E>) {
            e.step(a);
            e.observation(o);
            e.achieved_goal(g);
        }
        if self.parallel {
            self.envs
                .par_iter_mut()
                .zip(actions.par_chunks_exact(ad))
                .zip(self.obs.par_chunks_exact_mut(od))
                .zip(self.goals.par_chunks_exact_mut(sd))
                .for_each(run);
        } else {
            self.envs
                .iter_mut()
                .zip(actions.chunks_exact(ad))
                .zip(self.obs.chunks_exact_mut(od))
                .zip(self.goals.chunks_exact_mut(sd))
                .for_each(run);
        }
        Ok(())
    }

    /// Observations, M x obs_dim, row-major.
    pub fn observations(&self) -> &[f32] {
        &self.obs
    }

    /// Achieved goals, M x state_dim, row-major.
    pub fn achieved_goals(&self) -> &[f32] {
        &self.goals
    }

    /// Whether environment `i` reaches its goal.
    pub fn success(&self, i: usize) -> bool {
        self.envs[i].success()
    }

    /// Success of every environment, in order.
    pub fn successes(&self) -> Vec<bool> {
        self.envs.iter().map(|e| e.success()).collect()
    }

    fn refresh(&mut self) {
        for i in 0..self.envs.len() {
            self.refresh_one(i);
        }
    }

    fn refresh_one(&mut self, i: usize) {
        let (od, sd) = (self.scenario.obs_dim(), self.scenario.state_dim());
        self.envs[i].observation(&mut self.obs[i * od..(i + 1) * od]);
        self.envs[i].achieved_goal(&mut self.goals[i * sd..(i + 1) * sd]);
    }
}
