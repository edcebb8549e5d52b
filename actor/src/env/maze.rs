//! The 2D maze with obstacles redrawn every episode (reference 4.3), in pure Rust.
//!
//! World [0, 1]^2; each reset draws the obstacles with
//! [`Rect::random_obstacle`], then start and goal uniformly among the free
//! points. A step clips the action to [-0.1, 0.1]^2, adds uniform noise in
//! [-0.01, 0.01) per axis, clips again, and moves there only when the new
//! point is free (inside the world, outside every obstacle); otherwise the
//! position does not change.

use super::noise::perturb_maze;
use super::{Env, EpisodeStart, dist2d};
use crate::error::{Error, Result};
use l2e_core::Scenario;
use l2e_core::geometry::{MAZE_OBSTACLES, MAZE_SUCCESS_TOL, Rect, maze_point_free};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Draws of a free point before the obstacles themselves are redrawn (only
/// reachable with many obstacles covering most of the world).
const FREE_POINT_TRIES: usize = 10_000;

/// Configuration of the maze.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MazeConfig {
    /// Obstacles drawn per episode.
    pub obstacles: usize,
    /// Half-width of the uniform action noise.
    pub action_noise: f32,
}

impl MazeConfig {
    /// The published maze: 3 obstacles, noise 0.01.
    pub fn published() -> Self {
        MazeConfig {
            obstacles: MAZE_OBSTACLES,
            action_noise: Scenario::Maze.default_action_noise(),
        }
    }

    /// Checks the values (noise finite and >= 0; at most 64 obstacles).
    pub fn validate(&self) -> Result<()> {
        if !self.action_noise.is_finite() || self.action_noise < 0.0 {
            return Err(Error::invalid(
                "maze.action_noise",
                "must be a finite number >= 0",
            ));
        }
        if self.obstacles > 64 {
            return Err(Error::invalid("maze.obstacles", "at most 64"));
        }
        Ok(())
    }
}

impl Default for MazeConfig {
    fn default() -> Self {
        MazeConfig::published()
    }
}

/// The maze environment.
#[derive(Debug, Clone)]
pub struct MazeEnv {
    config: MazeConfig,
    rng: ChaCha8Rng,
    start: EpisodeStart,
    /// Obstacles of the episode (a copy of the start's, for the hot loop).
    obstacles: Vec<Rect>,
    pos: [f32; 2],
    goal: [f32; 2],
    steps: usize,
}

impl MazeEnv {
    /// A maze environment, reset with seed 0.
    pub fn new(config: MazeConfig) -> Result<Self> {
        config.validate()?;
        let mut env = MazeEnv {
            config,
            rng: ChaCha8Rng::seed_from_u64(0),
            start: EpisodeStart::Maze {
                start: [0.0; 2],
                goal: [0.0; 2],
                obstacles: Vec::new(),
            },
            obstacles: Vec::new(),
            pos: [0.0; 2],
            goal: [0.0; 2],
            steps: 0,
        };
        env.reset(0);
        Ok(env)
    }

    /// The published maze.
    pub fn published() -> Self {
        MazeEnv::new(MazeConfig::published()).expect("published maze config is valid")
    }

    /// The configuration.
    pub fn config(&self) -> &MazeConfig {
        &self.config
    }

    /// The current position.
    pub fn position(&self) -> [f32; 2] {
        self.pos
    }

    /// The obstacles of the current episode.
    pub fn obstacles(&self) -> &[Rect] {
        &self.obstacles
    }

    /// Starts an episode with given obstacles, start and goal (tests, fixed
    /// evaluation mazes); `seed` seeds the action noise. Start and goal must be free.
    pub fn reset_to(
        &mut self,
        seed: u64,
        obstacles: Vec<Rect>,
        start: [f32; 2],
        goal: [f32; 2],
    ) -> Result<()> {
        if !maze_point_free(start, &obstacles) {
            return Err(Error::invalid("maze.start", "not a free point"));
        }
        if !maze_point_free(goal, &obstacles) {
            return Err(Error::invalid("maze.goal", "not a free point"));
        }
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.place(obstacles, start, goal);
        Ok(())
    }

    fn place(&mut self, obstacles: Vec<Rect>, start: [f32; 2], goal: [f32; 2]) {
        self.obstacles.clone_from(&obstacles);
        self.pos = start;
        self.goal = goal;
        self.steps = 0;
        self.start = EpisodeStart::Maze {
            start,
            goal,
            obstacles,
        };
    }

    fn free_point(rng: &mut ChaCha8Rng, obstacles: &[Rect]) -> Option<[f32; 2]> {
        (0..FREE_POINT_TRIES)
            .map(|_| [rng.random::<f32>(), rng.random::<f32>()])
            .find(|p| maze_point_free(*p, obstacles))
    }
}

impl Env for MazeEnv {
    fn scenario(&self) -> Scenario {
        Scenario::Maze
    }

    fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        loop {
            let obstacles: Vec<Rect> = (0..self.config.obstacles)
                .map(|_| Rect::random_obstacle(&mut self.rng))
                .collect();
            let Some(start) = Self::free_point(&mut self.rng, &obstacles) else {
                continue;
            };
            let Some(goal) = Self::free_point(&mut self.rng, &obstacles) else {
                continue;
            };
            self.place(obstacles, start, goal);
            return;
        }
    }

    fn step(&mut self, action: &[f32]) {
        let a = perturb_maze(
            [action[0], action[1]],
            self.config.action_noise,
            &mut self.rng,
        );
        let next = [self.pos[0] + a[0], self.pos[1] + a[1]];
        if maze_point_free(next, &self.obstacles) {
            self.pos = next;
        }
        self.steps += 1;
    }

    fn observation(&self, out: &mut [f32]) {
        out[..2].copy_from_slice(&self.pos);
    }

    fn achieved_goal(&self, out: &mut [f32]) {
        out[..2].copy_from_slice(&self.pos);
    }

    fn start(&self) -> &EpisodeStart {
        &self.start
    }

    fn success(&self) -> bool {
        dist2d(self.pos, self.goal) < MAZE_SUCCESS_TOL
    }

    fn steps(&self) -> usize {
        self.steps
    }
}
