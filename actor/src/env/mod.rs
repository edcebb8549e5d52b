//! The environment interface shared by pushing and the maze: reset from a seed, step with an action, read observation and achieved goal.
//!
//! Every environment keeps its *world state* (positions, the episode's random
//! stream, the start it drew) apart from *scratch* (solver workspaces), and is
//! a pure function of `reset(seed)` and the actions that follow: two
//! environments reset with the same seed and given the same actions produce
//! bitwise-equal observations (same binary, same machine).

pub mod batch;
pub mod maze;
pub mod noise;
pub mod push;
mod push_world;
pub mod scripted;
pub mod seed;

pub use batch::EnvBatch;
pub use maze::{MazeConfig, MazeEnv};
pub use push::{PushConfig, PushEnv, PushStats};

use l2e_core::Scenario;
use l2e_core::geometry::Rect;

/// What the planner needs to know about one episode: the start it was reset to.
#[derive(Debug, Clone, PartialEq)]
pub enum EpisodeStart {
    /// A pushing episode (basic or obstacle).
    Push {
        /// Finger (x, y, relative z).
        finger: [f32; 3],
        /// Box centre (x, y, z), z absolute (0.65 at rest).
        box_pos: [f32; 3],
        /// Goal position of the box (x, y).
        goal: [f32; 2],
    },
    /// A maze episode.
    Maze {
        /// Start position.
        start: [f32; 2],
        /// Goal position.
        goal: [f32; 2],
        /// The obstacles drawn for this episode.
        obstacles: Vec<Rect>,
    },
}

impl EpisodeStart {
    /// The start as a plan state of dimension D: pushing finger (x, y,
    /// relative z) then box (x, y, z); maze (x, y).
    pub fn state(&self) -> Vec<f32> {
        match self {
            EpisodeStart::Push {
                finger, box_pos, ..
            } => {
                let mut s = finger.to_vec();
                s.extend_from_slice(box_pos);
                s
            }
            EpisodeStart::Maze { start, .. } => start.to_vec(),
        }
    }

    /// The goal: the box's (x, y) for pushing, the position for the maze.
    pub fn goal(&self) -> [f32; 2] {
        match self {
            EpisodeStart::Push { goal, .. } | EpisodeStart::Maze { goal, .. } => *goal,
        }
    }

    /// The maze obstacles (empty for pushing).
    pub fn obstacles(&self) -> &[Rect] {
        match self {
            EpisodeStart::Push { .. } => &[],
            EpisodeStart::Maze { obstacles, .. } => obstacles,
        }
    }
}

/// One simulated task. Implementations are deterministic functions of the
/// seed given to [`Env::reset`] and the actions given to [`Env::step`].
pub trait Env: Send {
    /// The scenario this environment simulates.
    fn scenario(&self) -> Scenario;

    /// Starts a new episode drawn from `seed` (start, goal, obstacles and the
    /// episode's noise stream all derive from it).
    fn reset(&mut self, seed: u64);

    /// Applies one action (length [`Scenario::action_dim`]; components are
    /// clipped to [-0.1, 0.1] before and after the action noise).
    ///
    /// # Panics
    /// When `action` is shorter than the action dimension.
    fn step(&mut self, action: &[f32]);

    /// Writes the observation (length [`Scenario::obs_dim`]) to `out`.
    fn observation(&self, out: &mut [f32]);

    /// Writes the achieved goal (length [`Scenario::state_dim`]), the vector
    /// compared with plan states, to `out`.
    fn achieved_goal(&self, out: &mut [f32]);

    /// The start of the current episode.
    fn start(&self) -> &EpisodeStart;

    /// Whether the current state reaches the episode's goal (pushing: box xy
    /// within 0.1 of the goal; maze: within 0.05).
    fn success(&self) -> bool;

    /// Steps taken since the last reset (the runner truncates at
    /// [`Scenario::episode_len`]; the environment has no terminal state).
    fn steps(&self) -> usize;

    /// Observation dimension.
    fn obs_dim(&self) -> usize {
        self.scenario().obs_dim()
    }

    /// Achieved-goal (plan state) dimension.
    fn state_dim(&self) -> usize {
        self.scenario().state_dim()
    }

    /// Action dimension.
    fn action_dim(&self) -> usize {
        self.scenario().action_dim()
    }
}

/// Euclidean distance of two points in the plane.
#[inline]
pub(crate) fn dist2d(a: [f32; 2], b: [f32; 2]) -> f32 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    (dx * dx + dy * dy).sqrt()
}
