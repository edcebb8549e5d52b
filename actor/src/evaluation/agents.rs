//! What acts in test episodes: the deterministic policy, uniform random actions (a run without weights yet), or a baseline controller.

use crate::baseline::Controller;
use crate::env::seed::splitmix64;
use crate::error::{Error, Result};
use crate::policy::Policy;
use crate::runtime::condition::Condition;
use crate::runtime::planner::PlannedEpisode;
use l2e_core::Plan;
use l2e_core::config::RunConfig;
use l2e_core::geometry::ACTION_LIMIT;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Mixed into an episode seed for the random agent's stream.
const RANDOM_SALT: u64 = 0x7261_6E64_6F6D_0001;

/// A deterministic agent of test episodes, one episode per environment slot.
pub trait TestAgent {
    /// Slot `slot` starts a test episode under `episode`, whose episode seed is `seed`.
    fn begin(&mut self, slot: usize, episode: &PlannedEpisode, seed: u64);

    /// The environment action of `slot` (each component within ±0.1, the
    /// action bounds) into `action`, for its observation and achieved goal (state-wide).
    fn act(
        &mut self,
        slot: usize,
        observation: &[f32],
        achieved: &[f32],
        action: &mut [f32],
    ) -> Result<()>;

    /// A step of `slot` reached `achieved` (a subgoal agent moves on to its next subgoal).
    fn observe(&mut self, slot: usize, achieved: &[f32]) {
        let _ = (slot, achieved);
    }
}

/// Grows `v` with `fill` up to `slot + 1` entries and gives entry `slot`.
fn slot_of<T: Clone>(v: &mut Vec<T>, slot: usize, fill: T) -> &mut T {
    if v.len() <= slot {
        v.resize(slot + 1, fill);
    }
    &mut v[slot]
}

/// A slot's episode, or an error naming the slot that has none.
fn begun<T>(v: &[Option<T>], slot: usize) -> Result<&T> {
    v.get(slot)
        .and_then(Option::as_ref)
        .ok_or_else(|| Error::internal(format!("no test episode begun in slot {slot}")))
}

/// The policy's deterministic action `tanh(mu)` on the observation followed
/// by the episode's conditioning (the plan's encoding, the goal or the
/// current subgoal, as the run's agents see it), scaled to the action bounds.
#[derive(Debug)]
pub struct PolicyAgent<'p> {
    policy: &'p mut Policy,
    run: &'p RunConfig,
    episodes: Vec<Option<(PlannedEpisode, Condition)>>,
    input: Vec<f32>,
    norm: Vec<f32>,
    subgoals_reached: u64,
}

impl<'p> PolicyAgent<'p> {
    /// The agent of `policy` under `run`'s conditioning; the policy's widths must be the run's.
    pub fn new(policy: &'p mut Policy, run: &'p RunConfig) -> Result<Self> {
        let (want_in, want_out) = (run.policy_input_dim(), run.scenario().action_dim());
        if policy.input_dim() != want_in || policy.action_dim() != want_out {
            return Err(Error::Weights {
                reason: format!(
                    "policy of {} inputs and {} actions, the run needs {want_in} and {want_out}",
                    policy.input_dim(),
                    policy.action_dim()
                ),
            });
        }
        Ok(PolicyAgent {
            input: Vec::with_capacity(want_in),
            norm: vec![0.0; want_out],
            policy,
            run,
            episodes: Vec::new(),
            subgoals_reached: 0,
        })
    }

    /// Planned subgoals reached so far (the planned-subgoals agents).
    pub fn subgoals_reached(&self) -> u64 {
        self.subgoals_reached
    }
}

impl TestAgent for PolicyAgent<'_> {
    fn begin(&mut self, slot: usize, episode: &PlannedEpisode, _seed: u64) {
        let condition = Condition::for_episode(self.run, episode);
        *slot_of(&mut self.episodes, slot, None) = Some((episode.clone(), condition));
    }

    fn act(
        &mut self,
        slot: usize,
        observation: &[f32],
        _achieved: &[f32],
        action: &mut [f32],
    ) -> Result<()> {
        let (episode, condition) = begun(&self.episodes, slot)?;
        self.input.clear();
        self.input.extend_from_slice(observation);
        condition.extend(episode, &mut self.input);
        self.policy
            .deterministic_action(&self.input, &mut self.norm)?;
        for (a, n) in action.iter_mut().zip(&self.norm) {
            *a = n * ACTION_LIMIT;
        }
        Ok(())
    }

    fn observe(&mut self, slot: usize, achieved: &[f32]) {
        let scenario = self.run.scenario();
        if let Some(Some((_, c))) = self.episodes.get_mut(slot)
            && c.observe(scenario, achieved)
        {
            self.subgoals_reached += 1;
        }
    }
}

/// Uniform random actions in the action bounds, from a stream seeded by the
/// episode seed (so an episode's actions do not depend on its slot).
#[derive(Debug, Default)]
pub struct RandomAgent {
    streams: Vec<Option<ChaCha8Rng>>,
}

impl RandomAgent {
    /// A random agent.
    pub fn new() -> Self {
        Self::default()
    }
}

impl TestAgent for RandomAgent {
    fn begin(&mut self, slot: usize, _episode: &PlannedEpisode, seed: u64) {
        let rng = ChaCha8Rng::seed_from_u64(splitmix64(seed ^ RANDOM_SALT));
        *slot_of(&mut self.streams, slot, None) = Some(rng);
    }

    fn act(
        &mut self,
        slot: usize,
        _observation: &[f32],
        _achieved: &[f32],
        action: &mut [f32],
    ) -> Result<()> {
        begun(&self.streams, slot)?;
        let rng = self.streams[slot].as_mut().expect("checked just above");
        for a in action.iter_mut() {
            *a = rng.random_range(-1.0f32..1.0) * ACTION_LIMIT;
        }
        Ok(())
    }
}

/// A baseline controller (plan execution, the inverse dynamics model) acting on each slot's plan.
pub struct ControllerAgent<'c, C: Controller + ?Sized> {
    controller: &'c mut C,
    plans: Vec<Option<Plan>>,
}

impl<C: Controller + ?Sized> std::fmt::Debug for ControllerAgent<'_, C> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ControllerAgent")
            .field("slots", &self.plans.len())
            .finish_non_exhaustive()
    }
}

impl<'c, C: Controller + ?Sized> ControllerAgent<'c, C> {
    /// The agent of `controller`.
    pub fn new(controller: &'c mut C) -> Self {
        ControllerAgent {
            controller,
            plans: Vec::new(),
        }
    }
}

impl<C: Controller + ?Sized> TestAgent for ControllerAgent<'_, C> {
    fn begin(&mut self, slot: usize, episode: &PlannedEpisode, _seed: u64) {
        *slot_of(&mut self.plans, slot, None) = Some(episode.plan.clone());
    }

    fn act(
        &mut self,
        slot: usize,
        observation: &[f32],
        achieved: &[f32],
        action: &mut [f32],
    ) -> Result<()> {
        let plan = begun(&self.plans, slot)?;
        self.controller
            .act_observed(plan, observation, achieved, action);
        Ok(())
    }
}
