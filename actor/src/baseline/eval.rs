//! Evaluation of a controller over fresh episodes: success rate and final-step reward (reference section 7's protocol).

use crate::baseline::plan_exec::Controller;
use crate::env::{Env, EpisodeStart};
use crate::error::{Error, Result};
use l2e_core::{Plan, RewardFn};

/// What an evaluation measured.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EvalReport {
    /// Episodes run.
    pub episodes: usize,
    /// Fraction of episodes that reached the goal within the step limit.
    pub success_rate: f64,
    /// The reward of each episode's last step (FV-RS under the episode's plan), averaged.
    pub mean_final_reward: f64,
    /// The undiscounted return, averaged.
    pub mean_return: f64,
    /// Steps per episode, averaged (an episode ends at the goal or the step limit).
    pub mean_steps: f64,
    /// Final box (pushing) or position (maze) distance to the goal, averaged.
    pub mean_final_distance: f64,
}

/// Most fresh draws of one episode when its plan source fails (the maze
/// planner may find no path: the episode is redrawn, as the reference does).
pub const MAX_REDRAWS: u64 = 100;

/// Runs `episodes` episodes of at most `steps` steps. Episode `i` is reset
/// with seed `seed + i` (redrawn with `seed + i + j * 2^32` while
/// `plan_for(start, episode_seed)` fails, at most [`MAX_REDRAWS`] times), and
/// is driven by `controller`; it ends as soon as the goal is reached.
pub fn evaluate<E, C, P>(
    env: &mut E,
    controller: &mut C,
    reward: &RewardFn,
    episodes: usize,
    steps: usize,
    seed: u64,
    mut plan_for: P,
) -> Result<EvalReport>
where
    E: Env,
    C: Controller + ?Sized,
    P: FnMut(&EpisodeStart, u64) -> std::result::Result<Plan, String>,
{
    if episodes == 0 {
        return Err(Error::invalid("episodes", "must be >= 1"));
    }
    if steps == 0 {
        return Err(Error::invalid("steps", "must be >= 1"));
    }
    let mut totals = Totals::default();
    let mut buffers = Buffers::for_env(env);
    for i in 0..episodes {
        let plan = draw_episode(env, i, seed, &mut plan_for)?;
        let episode = run_episode(
            env,
            controller,
            reward,
            &plan,
            steps,
            &mut buffers,
            &mut totals.ret,
        );
        totals.add(env, &episode, &buffers.achieved);
    }
    Ok(totals.report(episodes))
}

/// What one episode measured.
struct Episode {
    steps: usize,
    last_reward: f32,
}

/// The vectors an episode reuses.
struct Buffers {
    achieved: Vec<f32>,
    prev: Vec<f32>,
    observation: Vec<f32>,
    action: Vec<f32>,
}

impl Buffers {
    fn for_env<E: Env>(env: &E) -> Self {
        Buffers {
            achieved: vec![0.0; env.state_dim()],
            prev: vec![0.0; env.state_dim()],
            observation: vec![0.0; env.obs_dim()],
            action: vec![0.0; env.action_dim()],
        }
    }
}

/// Resets `env` for episode `i` and returns its plan, redrawing the episode
/// while the plan source fails (at most [`MAX_REDRAWS`] draws).
fn draw_episode<E, P>(env: &mut E, i: usize, seed: u64, plan_for: &mut P) -> Result<Plan>
where
    E: Env,
    P: FnMut(&EpisodeStart, u64) -> std::result::Result<Plan, String>,
{
    let mut redraw = 0u64;
    loop {
        let episode_seed = seed.wrapping_add(i as u64).wrapping_add(redraw << 32);
        env.reset(episode_seed);
        match plan_for(env.start(), episode_seed) {
            Ok(plan) => return Ok(plan),
            Err(message) if redraw + 1 >= MAX_REDRAWS => {
                return Err(Error::Plan {
                    episode: i,
                    message,
                });
            }
            Err(_) => redraw += 1,
        }
    }
}

/// Drives the reset `env` with `controller` under `plan` for at most `steps`
/// steps, ending at the goal; each step's reward is added to `ret` (the
/// evaluation's running sum, in the order the steps were taken).
fn run_episode<E, C>(
    env: &mut E,
    controller: &mut C,
    reward: &RewardFn,
    plan: &Plan,
    steps: usize,
    b: &mut Buffers,
    ret: &mut f64,
) -> Episode
where
    E: Env,
    C: Controller + ?Sized,
{
    let mut episode = Episode {
        steps: 0,
        last_reward: 0.0,
    };
    env.achieved_goal(&mut b.achieved);
    b.prev.copy_from_slice(&b.achieved);
    while episode.steps < steps {
        env.observation(&mut b.observation);
        controller.act_observed(plan, &b.observation, &b.achieved, &mut b.action);
        env.step(&b.action);
        b.prev.copy_from_slice(&b.achieved);
        env.achieved_goal(&mut b.achieved);
        episode.last_reward = reward.reward(plan.as_slice(), Some(&b.prev), &b.achieved);
        *ret += f64::from(episode.last_reward);
        episode.steps += 1;
        if env.success() {
            break;
        }
    }
    episode
}

/// Sums over the episodes of an evaluation.
#[derive(Default)]
struct Totals {
    successes: usize,
    final_reward: f64,
    ret: f64,
    steps: usize,
    distance: f64,
}

impl Totals {
    /// Adds the episode `env` just ended, whose last achieved goal is `achieved`.
    fn add<E: Env>(&mut self, env: &E, episode: &Episode, achieved: &[f32]) {
        self.successes += usize::from(env.success());
        self.final_reward += f64::from(episode.last_reward);
        self.steps += episode.steps;
        let g = env.start().goal();
        let p = if env.scenario().is_push() {
            [achieved[3], achieved[4]]
        } else {
            [achieved[0], achieved[1]]
        };
        self.distance += f64::from(((p[0] - g[0]).powi(2) + (p[1] - g[1]).powi(2)).sqrt());
    }

    fn report(&self, episodes: usize) -> EvalReport {
        let n = episodes as f64;
        EvalReport {
            episodes,
            success_rate: self.successes as f64 / n,
            mean_final_reward: self.final_reward / n,
            mean_return: self.ret / n,
            mean_steps: self.steps as f64 / n,
            mean_final_distance: self.distance / n,
        }
    }
}
