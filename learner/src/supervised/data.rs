//! Training data of the supervised jobs: the inverse-dynamics transitions file (written by `l2e collect-idm`) and plans drawn from the planner library for the plan VAE.
//!
//! IDM data file (safetensors, format `l2e-idm-data-v1`), all F32 row-major:
//! `obs` `[N, O]`, `next_obs` `[N, O]`, `action` `[N, A]` (the commanded action
//! of each transition, before the environment's noise). Metadata: `format`,
//! `scenario`, `obs_dim`, `action_dim`, `episodes`, `seed`.

use std::collections::HashMap;

use l2e_core::config::RunConfig;
use l2e_core::geometry::{
    BOX_SAMPLE_RANGE, FINGER_SAMPLE_RANGE, FINGER_Z_NOMINAL, Rect, finger_box_separated,
    maze_point_free, obstacle_start_feasible,
};
use l2e_core::{Plan, Scenario};
use l2e_planner::{manhattan, rrt};
use rand::Rng;
use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};

use crate::{Error, Result};

/// The `format` metadata value of an IDM data file.
pub const IDM_DATA_FORMAT: &str = "l2e-idm-data-v1";

/// Most draws of a start before plan generation gives up (only reachable
/// with a planner that keeps failing).
const MAX_DRAWS: usize = 1000;

/// Transitions for the inverse dynamics model, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct IdmData {
    /// Observation width O.
    pub obs_dim: usize,
    /// Action width A.
    pub action_dim: usize,
    /// `[N, O]` observations before each step.
    pub obs: Vec<f32>,
    /// `[N, O]` observations after each step.
    pub next_obs: Vec<f32>,
    /// `[N, A]` commanded actions.
    pub action: Vec<f32>,
}

fn bad(tensor: &str, reason: impl Into<String>) -> Error {
    Error::Dataset {
        tensor: tensor.to_string(),
        reason: reason.into(),
    }
}

fn read(st: &SafeTensors<'_>, name: &str) -> Result<(Vec<usize>, Vec<f32>)> {
    let view = st
        .tensor(name)
        .map_err(|e| bad(name, format!("missing: {e}")))?;
    if view.dtype() != Dtype::F32 || view.shape().len() != 2 {
        return Err(bad(
            name,
            format!(
                "{:?} {:?}, expected a 2-D F32 tensor",
                view.dtype(),
                view.shape()
            ),
        ));
    }
    let values: Vec<f32> = view
        .data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(bad(name, format!("non-finite value at index {i}")));
    }
    Ok((view.shape().to_vec(), values))
}

impl IdmData {
    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.action.len() / self.action_dim.max(1)
    }

    /// Whether there are no transitions.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Reads a data file's bytes; errors name the tensor at fault.
    pub fn from_safetensors(bytes: &[u8]) -> Result<Self> {
        let st = SafeTensors::deserialize(bytes)
            .map_err(|e| bad("file", format!("not a safetensors file: {e}")))?;
        let (os, obs) = read(&st, "obs")?;
        let (ns, next_obs) = read(&st, "next_obs")?;
        let (as_, action) = read(&st, "action")?;
        if ns != os {
            return Err(bad(
                "next_obs",
                format!("shape {ns:?}, expected obs's {os:?}"),
            ));
        }
        if as_[0] != os[0] {
            return Err(bad("action", format!("{} rows, obs has {}", as_[0], os[0])));
        }
        if os[0] == 0 || os[1] == 0 || as_[1] == 0 {
            return Err(bad("obs", "no transitions"));
        }
        Ok(IdmData {
            obs_dim: os[1],
            action_dim: as_[1],
            obs,
            next_obs,
            action,
        })
    }

    /// The file's bytes (names and metadata in the module docs).
    pub fn to_safetensors(&self, scenario: Scenario, extra: &[(&str, String)]) -> Result<Vec<u8>> {
        let n = self.len();
        let bytes = |v: &[f32]| -> Vec<u8> { v.iter().flat_map(|x| x.to_le_bytes()).collect() };
        let (o, no, a) = (bytes(&self.obs), bytes(&self.next_obs), bytes(&self.action));
        let views = vec![
            (
                "obs",
                TensorView::new(Dtype::F32, vec![n, self.obs_dim], &o)?,
            ),
            (
                "next_obs",
                TensorView::new(Dtype::F32, vec![n, self.obs_dim], &no)?,
            ),
            (
                "action",
                TensorView::new(Dtype::F32, vec![n, self.action_dim], &a)?,
            ),
        ];
        let mut md = HashMap::from([
            ("format".to_string(), IDM_DATA_FORMAT.to_string()),
            ("scenario".to_string(), scenario.name().to_string()),
            ("obs_dim".to_string(), self.obs_dim.to_string()),
            ("action_dim".to_string(), self.action_dim.to_string()),
        ]);
        for (k, v) in extra {
            md.insert((*k).to_string(), v.clone());
        }
        Ok(safetensors::serialize(views, Some(md))?)
    }
}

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
