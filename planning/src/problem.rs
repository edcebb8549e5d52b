//! Protocol problems validated into planning tasks, and tasks solved into protocol plans (with keyframes and encoding).
//!
//! Validation names fields relative to the problem (`push.finger_x`,
//! `maze.obstacles[2].x0`, `length`); the service puts `problem.` or
//! `problems[i].` in front. Zero means "the default" for `length` (and, for
//! pushing, `intermediate_keyframes`: 0 basic, 1 obstacle) and for `box_z`
//! (the box at rest, 0.65), since proto3 cannot tell zero from unset.

use crate::defaults::{MAX_KEYFRAMES, PlanDefaults};
use crate::error::{Error, Result};
use crate::manhattan::{self, PushProblem};
use crate::rrt::{self, MazeProblem, check_corners_finite};
use l2e_core::encoder::encode;
use l2e_core::geometry::{BOX_REST_Z, Rect};
use l2e_core::{Plan, Scenario};
use l2e_proto::v1 as pb;
use l2e_proto::v1::plan_problem::Problem;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// What to plan.
#[derive(Debug, Clone, PartialEq)]
pub enum Job {
    /// A Manhattan push plan with `keyframes` intermediate keyframes.
    Push {
        /// Start and goal.
        problem: PushProblem,
        /// Intermediate box keyframes.
        keyframes: usize,
    },
    /// An RRT* maze plan.
    Maze(MazeProblem),
}

/// A validated problem: scenario, job, plan length and seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// The scenario.
    pub scenario: Scenario,
    /// What to plan.
    pub job: Job,
    /// Plan length L (>= 2).
    pub len: usize,
    /// Seed of the planner's random draws (the only source of randomness).
    pub seed: u64,
}

fn scenario_of(p: &pb::PlanProblem) -> Result<Scenario> {
    l2e_proto::conv::core_scenario(p.scenario)
        .map_err(|e| Error::invalid("scenario", e.to_string()))
}

/// The plan length asked for: 0 for the scenario's default, else 2 up to the maximum.
fn plan_len(p: &pb::PlanProblem, scenario: Scenario, config: &PlanDefaults<'_>) -> Result<usize> {
    match p.length as usize {
        0 => Ok(config.default_len(scenario)),
        1 => Err(Error::invalid(
            "length",
            "must be >= 2 (0 asks for the default), got 1",
        )),
        l if l > config.max_plan_len => Err(Error::invalid(
            "length",
            format!("{l} exceeds the maximum of {}", config.max_plan_len),
        )),
        l => Ok(l),
    }
}

/// A pushing problem with its keyframes (0 for the scenario's default).
fn push_job(
    p: &pb::PlanProblem,
    q: &pb::PushProblem,
    scenario: Scenario,
    config: &PlanDefaults<'_>,
) -> Result<Job> {
    let keyframes = match p.intermediate_keyframes as usize {
        0 => config.default_keyframes(scenario),
        k if k > MAX_KEYFRAMES => {
            return Err(Error::invalid(
                "intermediate_keyframes",
                format!("{k} exceeds the maximum of {MAX_KEYFRAMES}"),
            ));
        }
        k => k,
    };
    let problem = PushProblem {
        finger: [q.finger_x, q.finger_y, q.finger_z],
        box_xy: [q.box_x, q.box_y],
        box_z: if q.box_z == 0.0 { BOX_REST_Z } else { q.box_z },
        goal: [q.goal_x, q.goal_y],
    };
    problem
        .validate(scenario == Scenario::PushObstacle)
        .map_err(|e| e.within("push"))?;
    Ok(Job::Push { problem, keyframes })
}

/// A maze problem (no keyframes; obstacles' corners finite as given).
fn maze_job(p: &pb::PlanProblem, q: &pb::MazeProblem) -> Result<Job> {
    if p.intermediate_keyframes != 0 {
        return Err(Error::invalid(
            "intermediate_keyframes",
            format!(
                "must be 0 for the maze (RRT* plans have no keyframes), got {}",
                p.intermediate_keyframes
            ),
        ));
    }
    // Name non-finite corners as the request gives them (from_corners
    // reorders them, and min/max would drop a NaN).
    for (i, r) in q.obstacles.iter().enumerate() {
        check_corners_finite("maze.obstacles", i, [r.x0, r.y0, r.x1, r.y1])?;
    }
    let problem = MazeProblem {
        start: [q.start_x, q.start_y],
        goal: [q.goal_x, q.goal_y],
        obstacles: q
            .obstacles
            .iter()
            .map(|r| Rect::from_corners([r.x0, r.y0], [r.x1, r.y1]))
            .collect(),
    };
    problem.validate().map_err(|e| e.within("maze"))?;
    Ok(Job::Maze(problem))
}

impl Task {
    /// Validates a protocol problem; length 0 and (for pushing) 0 keyframes
    /// ask for the defaults of [`PlanDefaults`].
    pub fn from_proto(p: &pb::PlanProblem, config: &PlanDefaults<'_>) -> Result<Self> {
        let scenario = scenario_of(p)?;
        let len = plan_len(p, scenario, config)?;
        let job = match (&p.problem, scenario) {
            (None, _) => return Err(Error::invalid("problem", "missing (set push or maze)")),
            (Some(Problem::Push(q)), Scenario::PushBasic | Scenario::PushObstacle) => {
                push_job(p, q, scenario, config)?
            }
            (Some(Problem::Maze(q)), Scenario::Maze) => maze_job(p, q)?,
            (Some(given), _) => {
                let kind = match given {
                    Problem::Push(_) => "push",
                    Problem::Maze(_) => "maze",
                };
                return Err(Error::invalid(
                    "problem",
                    format!("a {kind} problem does not fit scenario {scenario}"),
                ));
            }
        };
        Ok(Task {
            scenario,
            job,
            len,
            seed: p.seed,
        })
    }

    /// An upper bound on the bytes of this task's plan in a response: its
    /// states, an encoding at most as wide (the plan given whole), keyframes
    /// and framing.
    pub fn response_bytes(&self) -> usize {
        8 * self.len * self.scenario.state_dim() + 256
    }

    /// Plans the task with a ChaCha8 stream seeded from its seed and returns
    /// the protocol plan with its encoding (per [`PlanDefaults::encoding`])
    /// and box keyframes (start, intermediate, corner, goal; none for the maze).
    pub fn solve(&self, config: &PlanDefaults<'_>) -> Result<pb::Plan> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let (plan, keyframes): (Plan, Vec<[f32; 2]>) = match &self.job {
            Job::Push { problem, keyframes } => {
                let obstacle = self.scenario == Scenario::PushObstacle;
                let m = manhattan::plan(problem, self.len, *keyframes, obstacle, &mut rng)?;
                (m.plan, m.keyframes)
            }
            Job::Maze(problem) => (rrt::plan(problem, self.len, &mut rng)?.plan, Vec::new()),
        };
        let (encoding, finger) = config.encoding(self.scenario);
        let mut enc = Vec::new();
        encode(encoding, &plan, finger, &mut enc)?;
        Ok(pb::Plan {
            length: plan.len() as u32,
            dim: plan.dim() as u32,
            encoding: enc,
            keyframes: keyframes.iter().flatten().copied().collect(),
            states: plan.as_slice().to_vec(),
            id: None,
        })
    }
}

#[cfg(test)]
#[path = "problem_tests.rs"]
mod tests;
