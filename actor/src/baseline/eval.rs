//! Evaluation of a baseline controller over fresh episodes in one environment: the test-episode protocol of [`crate::evaluation`] with plans from a function of the start and seed.

use crate::baseline::plan_exec::Controller;
use crate::env::{Env, EpisodeStart};
use crate::error::Result;
use crate::evaluation::{ControllerAgent, FnPlanner, SingleEnv, TestProtocol, run_test_episodes};
use crate::runtime::stop::Stop;
use l2e_core::{Plan, RewardFn};

pub use crate::evaluation::{EvalReport, MAX_REDRAWS};

/// Runs `episodes` episodes of at most `steps` steps in `env`, driven by
/// `controller` and ending as soon as the goal is reached. Episode `i` is
/// drawn as [`crate::evaluation`] draws it from `seed` (episode seed
/// [`crate::evaluation::episode_seed`]`(seed, i)`, redrawn while
/// `plan_for(start, planner_seed)` fails, at most [`MAX_REDRAWS`] times), so
/// `l2e eval --seed SEED` with the same controller runs the same episodes.
pub fn evaluate<E, C, P>(
    env: &mut E,
    controller: &mut C,
    reward: &RewardFn,
    episodes: usize,
    steps: usize,
    seed: u64,
    plan_for: P,
) -> Result<EvalReport>
where
    E: Env,
    C: Controller + ?Sized,
    P: FnMut(&EpisodeStart, u64) -> std::result::Result<Plan, String>,
{
    let protocol = TestProtocol {
        episodes,
        steps,
        seed,
    };
    let mut envs = SingleEnv::new(env);
    let mut agent = ControllerAgent::new(controller);
    let mut plans = FnPlanner::new(plan_for, None);
    let done = run_test_episodes(
        &mut envs,
        &mut agent,
        &mut plans,
        reward,
        &protocol,
        &Stop::new(),
    )?;
    EvalReport::of(seed, done)
}
