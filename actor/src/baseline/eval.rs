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
    let dim = env.state_dim();
    let mut achieved = vec![0.0f32; dim];
    let mut prev = vec![0.0f32; dim];
    let mut observation = vec![0.0f32; env.obs_dim()];
    let mut action = vec![0.0f32; env.action_dim()];
    let (mut successes, mut final_reward, mut total_return, mut total_steps, mut dist) =
        (0usize, 0.0f64, 0.0f64, 0usize, 0.0f64);
    for i in 0..episodes {
        let mut redraw = 0u64;
        let plan = loop {
            let episode_seed = seed.wrapping_add(i as u64).wrapping_add(redraw << 32);
            env.reset(episode_seed);
            match plan_for(env.start(), episode_seed) {
                Ok(plan) => break plan,
                Err(message) if redraw + 1 >= MAX_REDRAWS => {
                    return Err(Error::Plan {
                        episode: i,
                        message,
                    });
                }
                Err(_) => redraw += 1,
            }
        };
        let mut last_reward = 0.0f32;
        env.achieved_goal(&mut achieved);
        prev.copy_from_slice(&achieved);
        let mut t = 0;
        while t < steps {
            env.observation(&mut observation);
            controller.act_observed(&plan, &observation, &achieved, &mut action);
            env.step(&action);
            prev.copy_from_slice(&achieved);
            env.achieved_goal(&mut achieved);
            last_reward = reward.reward(plan.as_slice(), Some(&prev), &achieved);
            total_return += f64::from(last_reward);
            t += 1;
            if env.success() {
                break;
            }
        }
        successes += usize::from(env.success());
        final_reward += f64::from(last_reward);
        total_steps += t;
        let g = env.start().goal();
        let p = if env.scenario().is_push() {
            [achieved[3], achieved[4]]
        } else {
            [achieved[0], achieved[1]]
        };
        dist += f64::from(((p[0] - g[0]).powi(2) + (p[1] - g[1]).powi(2)).sqrt());
    }
    let n = episodes as f64;
    Ok(EvalReport {
        episodes,
        success_rate: successes as f64 / n,
        mean_final_reward: final_reward / n,
        mean_return: total_return / n,
        mean_steps: total_steps as f64 / n,
        mean_final_distance: dist / n,
    })
}
