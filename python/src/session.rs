//! One local episode loop: an actor's environment, a plan from the planning library in process, the plan-conditioned policy input and both rewards.
//!
//! `reset(seed)` resets the environment with `seed` itself (as
//! [`Env::reset`]), builds the planning problem of its start exactly as an
//! actor does ([`l2e_actor::runtime::planner::problem`]), solves it with the
//! planner library's code, which the service runs ([`Task::solve`]) and decodes and encodes the
//! plan as an actor does ([`decode`]). When the planner finds no plan the
//! start is redrawn as the evaluator redraws it (at most [`MAX_REDRAWS`]
//! draws; [`l2e_actor::evaluation`]), so `reset(episode_seed(s, i))` is
//! episode `i` of an evaluation seeded with `s`.
//!
//! `step(a)` takes the policy's action `a` (the learner's action space,
//! nominally [-1, 1]^A) and gives the environment `0.1 * a`, as the rollout
//! does; the environment clips it to ±0.1 before and after its noise.

use crate::envs;
use crate::error::{Error, Result};
use l2e_actor::Env;
use l2e_actor::runtime::condition::Condition;
use l2e_actor::runtime::planner::{PlannedEpisode, decode, problem};
use l2e_core::config::RunConfig;
use l2e_core::encoder::{Encoding, PlanEncoder};
use l2e_core::geometry::ACTION_LIMIT;
use l2e_core::reward::is_success;
use l2e_core::{RewardFn, Scenario};
use l2e_planning::problem::Task;
use l2e_planning::{DEFAULT_MAX_PLAN_LEN, PlanDefaults};

// The draws of an episode start: the evaluator's protocol, defined once in the actor.
pub use l2e_actor::evaluation::{MAX_REDRAWS, planner_seed, redraw_seed};

/// The episode being run.
#[derive(Debug, Clone)]
struct Episode {
    planned: PlannedEpisode,
    condition: Condition,
    /// The seed the environment was last reset with (after redraws).
    env_seed: u64,
    /// Starts drawn for this episode (1 when the first was planned).
    draws: u64,
    /// The achieved goal before the last step (the FV-RS reward's `prev`).
    prev: Vec<f32>,
}

/// What one step gives back beside the observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// The goal-conditioned (HER) reward: 1 when the achieved goal reaches the desired goal.
    pub reward: f32,
    /// The FV-RS plan reward the actor records for this step.
    pub plan_reward: f32,
    /// Whether the environment's success test holds now.
    pub success: bool,
    /// Steps since the reset.
    pub steps: usize,
}

/// An environment with its planner, encoder and rewards.
pub struct Session {
    run: RunConfig,
    scenario: Scenario,
    env: Box<dyn Env>,
    encoder: PlanEncoder,
    reward: RewardFn,
    episode: Option<Episode>,
    scratch: Vec<f32>,
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session")
            .field("scenario", &self.scenario)
            .field("episode", &self.episode)
            .finish_non_exhaustive()
    }
}

impl Session {
    /// A session for `run` (no episode yet: call [`Session::reset`]).
    pub fn new(run: RunConfig) -> Result<Self> {
        if run.plan().encoding == Encoding::Vae {
            return Err(Error::invalid(
                "plan.encoding",
                "vae needs the encoder's weights, which local environments do not load yet; use analytical or none",
            ));
        }
        let scenario = run.scenario();
        Ok(Session {
            env: envs::build(scenario, run.env())?,
            encoder: run.plan_encoder(),
            reward: run.reward_fn(),
            scenario,
            episode: None,
            scratch: vec![0.0; scenario.state_dim()],
            run,
        })
    }

    /// The run configuration.
    pub fn run(&self) -> &RunConfig {
        &self.run
    }

    /// The scenario.
    pub fn scenario(&self) -> Scenario {
        self.scenario
    }

    /// The environment (read-only).
    pub fn env(&self) -> &dyn Env {
        self.env.as_ref()
    }

    fn episode(&self) -> Result<&Episode> {
        self.episode.as_ref().ok_or(Error::NoEpisode)
    }

    /// Resets the environment with `seed` and plans its start (redrawing
    /// starts the planner cannot plan).
    pub fn reset(&mut self, seed: u64) -> Result<()> {
        let plan = self.run.plan();
        let (length, keyframes) = (plan.length, plan.keyframes);
        let mut env_seed = seed;
        let mut reason = String::new();
        for redraw in 0..MAX_REDRAWS {
            self.env.reset(env_seed);
            let p = problem(
                self.scenario,
                self.env.start(),
                length,
                keyframes,
                planner_seed(seed, redraw),
            );
            let defaults = PlanDefaults {
                run: &self.run,
                max_plan_len: DEFAULT_MAX_PLAN_LEN,
            };
            let task = Task::from_proto(&p, &defaults)?;
            match task.solve(&defaults) {
                Ok(message) => {
                    let planned = decode(self.scenario, message, &self.encoder)?;
                    let condition = Condition::for_episode(&self.run, &planned);
                    self.env.achieved_goal(&mut self.scratch);
                    self.episode = Some(Episode {
                        planned,
                        condition,
                        env_seed,
                        draws: redraw + 1,
                        prev: self.scratch.clone(),
                    });
                    return Ok(());
                }
                Err(e) => {
                    reason = e.to_string();
                    env_seed = redraw_seed(env_seed);
                }
            }
        }
        self.episode = None;
        Err(Error::NoPlan {
            seed,
            draws: MAX_REDRAWS,
            reason,
        })
    }

    /// Applies the policy action `action` (the environment receives `0.1 * action`).
    pub fn step(&mut self, action: &[f32]) -> Result<StepInfo> {
        let ad = self.scenario.action_dim();
        if action.len() != ad {
            return Err(Error::invalid(
                "action",
                format!("expected {ad} values, got {}", action.len()),
            ));
        }
        if self.episode.is_none() {
            return Err(Error::NoEpisode);
        }
        let mut env_action = [0.0f32; 3];
        for (e, a) in env_action.iter_mut().zip(action) {
            *e = a * ACTION_LIMIT;
        }
        self.env.step(&env_action[..ad]);
        self.env.achieved_goal(&mut self.scratch);
        let scenario = self.scenario;
        let reward_fn = self.reward;
        let ep = self.episode.as_mut().ok_or(Error::NoEpisode)?;
        let plan = ep.planned.plan.as_slice();
        let plan_reward = reward_fn.reward(plan, Some(&ep.prev), &self.scratch);
        ep.prev.copy_from_slice(&self.scratch);
        ep.condition.observe(scenario, &self.scratch);
        let reward = f32::from(u8::from(is_success(
            scenario,
            &self.scratch,
            ep.planned.plan.last(),
        )));
        Ok(StepInfo {
            reward,
            plan_reward,
            success: self.env.success(),
            steps: self.env.steps(),
        })
    }

    /// The environment observation.
    pub fn observation(&self) -> Vec<f32> {
        let mut out = vec![0.0; self.scenario.obs_dim()];
        self.env.observation(&mut out);
        out
    }

    /// The achieved goal as the reward reads it (state-wide: D numbers).
    pub fn achieved_state(&self) -> Vec<f32> {
        let mut out = vec![0.0; self.scenario.state_dim()];
        self.env.achieved_goal(&mut out);
        out
    }

    /// The achieved goal in goal space (pushing: box x, y, z; maze: x, y).
    pub fn achieved_goal(&self) -> Vec<f32> {
        self.scenario.goal_of(&self.achieved_state()).to_vec()
    }

    /// The desired goal: the goal part of the plan's last state.
    pub fn desired_goal(&self) -> Result<Vec<f32>> {
        let ep = self.episode()?;
        Ok(self.scenario.goal_of(ep.planned.plan.last()).to_vec())
    }

    /// What the actor's policy sees now: observation, then the plan encoding
    /// (L2E) or the goal or current subgoal (HER baselines).
    pub fn policy_input(&self) -> Result<Vec<f32>> {
        let ep = self.episode()?;
        let mut input = self.observation();
        ep.condition.extend(&ep.planned, &mut input);
        Ok(input)
    }

    /// The plan's states, L x D row-major.
    pub fn plan(&self) -> Result<&[f32]> {
        Ok(self.episode()?.planned.plan.as_slice())
    }

    /// The plan's encoding (what an L2E policy sees of it).
    pub fn plan_encoding(&self) -> Result<&[f32]> {
        Ok(&self.episode()?.planned.message.encoding)
    }

    /// The box keyframes of the plan message (start, intermediate, corner, goal; flat x, y).
    pub fn plan_keyframes(&self) -> Result<&[f32]> {
        Ok(&self.episode()?.planned.message.keyframes)
    }

    /// The seed the environment was reset with for this episode (the given one unless redrawn).
    pub fn env_seed(&self) -> Result<u64> {
        Ok(self.episode()?.env_seed)
    }

    /// Starts drawn for this episode.
    pub fn draws(&self) -> Result<u64> {
        Ok(self.episode()?.draws)
    }

    /// The FV-RS reward of reaching `achieved` (state-wide) from `prev` under this episode's plan.
    pub fn plan_reward(&self, prev: Option<&[f32]>, achieved: &[f32]) -> Result<f32> {
        let d = self.scenario.state_dim();
        if achieved.len() != d || prev.is_some_and(|p| p.len() != d) {
            return Err(Error::invalid(
                "achieved",
                format!("expected {d} numbers per state"),
            ));
        }
        Ok(self.reward.reward(self.plan()?, prev, achieved))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_episode_plans_steps_and_rewards() {
        for scenario in Scenario::ALL {
            let mut s = Session::new(RunConfig::default_for(scenario)).unwrap();
            let ad = scenario.action_dim();
            assert!(matches!(s.step(&vec![0.0; ad]), Err(Error::NoEpisode)));
            s.reset(7).unwrap();
            let plan_len = s.run().plan().length;
            assert_eq!(s.plan().unwrap().len(), plan_len * scenario.state_dim());
            assert_eq!(
                s.policy_input().unwrap().len(),
                s.run().policy_input_dim(),
                "{scenario}"
            );
            let info = s.step(&vec![0.5; ad]).unwrap();
            assert_eq!(info.steps, 1);
            assert!(info.plan_reward >= 0.0 && info.plan_reward <= 1.0);
            assert!(s.step(&[0.0; 7]).is_err());
        }
    }

    #[test]
    fn same_seed_same_episode() {
        let run = RunConfig::default_for(Scenario::PushObstacle);
        let (mut a, mut b) = (
            Session::new(run.clone()).unwrap(),
            Session::new(run).unwrap(),
        );
        a.reset(3).unwrap();
        b.reset(3).unwrap();
        assert_eq!(a.plan().unwrap(), b.plan().unwrap());
        for k in 0..20 {
            let act = [0.3, -0.2 + 0.01 * k as f32, 0.0];
            assert_eq!(a.step(&act).unwrap(), b.step(&act).unwrap());
            assert_eq!(a.observation(), b.observation());
        }
        b.reset(4).unwrap();
        assert_ne!(a.plan().unwrap(), b.plan().unwrap());
    }
}
