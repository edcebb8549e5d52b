//! Training data of the supervised jobs: the inverse-dynamics transitions file (written by `l2e collect-idm`) and plans drawn from the planner library for the plan VAE.
//!
//! The IDM data file's format (`l2e-idm-data-v1`) and its reader are
//! `l2e_core::formats::idm`'s.

use l2e_core::config::RunConfig;
use l2e_core::geometry::{
    BOX_SAMPLE_RANGE, FINGER_SAMPLE_RANGE, FINGER_Z_NOMINAL, Rect, finger_box_separated,
    maze_point_free, obstacle_start_feasible,
};
use l2e_core::{Plan, Scenario};
use l2e_planning::{manhattan, rrt};
use rand::Rng;

use crate::{Error, Result};

/// Most draws of a start before plan generation gives up (only reachable
/// with a planner that keeps failing).
const MAX_DRAWS: usize = 1000;

/// `n` plans of the configured scenario, plan length and keyframes, from
/// random starts and goals drawn as the environments draw them (pushing: box
/// and goal uniform in [-1.3, 1.3]^2, the finger at (0, 0) or, with
/// `env.random_finger_start`, uniform in [-1, 1]^2, separated from the box and
/// feasible next to the bar; maze: `env.maze_obstacles` random obstacles and
/// free start and goal), planned by the Manhattan planner or RRT*. A start the
/// planner cannot solve is redrawn. Every draw comes from `rng`.
pub fn training_plans<R: Rng + ?Sized>(
    config: &RunConfig,
    n: usize,
    rng: &mut R,
) -> Result<Vec<Plan>> {
    let scenario = config.scenario();
    let len = config.plan().length;
    let keyframes = config.plan().keyframes;
    let mut plans = Vec::with_capacity(n);
    let mut failures = 0usize;
    while plans.len() < n {
        let planned = match scenario {
            Scenario::PushBasic | Scenario::PushObstacle => {
                let obstacle = scenario == Scenario::PushObstacle;
                let (finger, box_xy, goal) =
                    push_start(rng, obstacle, config.env().random_finger_start);
                let problem = manhattan::PushProblem::new(finger, box_xy, goal);
                manhattan::plan(&problem, len, keyframes, obstacle, rng)
                    .map(|m| m.plan)
                    .map_err(|e| e.to_string())
            }
            Scenario::Maze => {
                let problem = maze_problem(rng, config.env().maze_obstacles);
                rrt::plan(&problem, len, rng)
                    .map(|m| m.plan)
                    .map_err(|e| e.to_string())
            }
        };
        match planned {
            Ok(plan) => plans.push(plan),
            Err(reason) => {
                failures += 1;
                if failures >= MAX_DRAWS.max(n) {
                    return Err(Error::Planner {
                        reason: format!("{failures} failed plans, last: {reason}"),
                    });
                }
            }
        }
    }
    Ok(plans)
}

fn push_start<R: Rng + ?Sized>(
    rng: &mut R,
    obstacle: bool,
    random_finger: bool,
) -> ([f32; 3], [f32; 2], [f32; 2]) {
    loop {
        let f = FINGER_SAMPLE_RANGE;
        let finger = if random_finger {
            [
                rng.random_range(-f..f),
                rng.random_range(-f..f),
                FINGER_Z_NOMINAL,
            ]
        } else {
            [0.0, 0.0, FINGER_Z_NOMINAL]
        };
        let r = BOX_SAMPLE_RANGE;
        let box_xy = [rng.random_range(-r..r), rng.random_range(-r..r)];
        let goal = [rng.random_range(-r..r), rng.random_range(-r..r)];
        if !finger_box_separated([finger[0], finger[1]], box_xy) {
            continue;
        }
        if obstacle && !obstacle_start_feasible(finger, box_xy, goal) {
            continue;
        }
        return (finger, box_xy, goal);
    }
}

fn maze_problem<R: Rng + ?Sized>(rng: &mut R, obstacles: usize) -> rrt::MazeProblem {
    loop {
        let obstacles: Vec<Rect> = (0..obstacles).map(|_| Rect::random_obstacle(rng)).collect();
        let mut free = || {
            (0..100).find_map(|_| {
                let p = [rng.random::<f32>(), rng.random::<f32>()];
                maze_point_free(p, &obstacles).then_some(p)
            })
        };
        if let (Some(start), Some(goal)) = (free(), free()) {
            return rrt::MazeProblem {
                start,
                goal,
                obstacles,
            };
        }
    }
}
