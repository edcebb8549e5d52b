//! Basic and obstacle pushing (reference 4.1, 4.2): a kinematic finger pushes a box across a table on rapier3d.
//!
//! One step perturbs and clips the action ([`super::noise::perturb_push`], in
//! the published order unless `clip_before_perturb`),
//! then moves the finger in 50 sub-steps of a/50, each followed by 0.01 s of
//! physics. Per axis, a sub-step that would leave the allowed range
//! (|x|, |y| < 1.7, relative z in (0.08, 1.0)) is skipped for that axis; in
//! the obstacle scenario a sub-step that would touch the bar is reverted.
//!
//! Exact shortcut: a physics sub-step is not run while (1) rapier has the box
//! asleep, (2) the narrow phase tracks no finger-box pair, and (3) the
//! finger's new position lies farther than [`SKIP_MARGIN`] beyond the finger
//! radius from the box's hull. Then the sub-step cannot change the box (a
//! sleeping body is not integrated, and only a contact wakes it); the finger
//! is only tracked, and the kinematic body is placed where it must be before
//! the next simulated sub-step and at the end of the step. Condition (2) keeps
//! rapier's bookkeeping identical too: with it, runs with and without the
//! shortcut are bitwise equal (`tests/push_env.rs`), not just physically
//! equivalent.

use super::noise::perturb_push;
use super::push_world::PushWorld;
use super::{Env, EpisodeStart, dist2d};
use crate::error::{Error, Result};
use l2e_core::Scenario;
use l2e_core::geometry::{
    BOX_REST_Z, BOX_SAMPLE_RANGE, FINGER_RADIUS, FINGER_SAMPLE_RANGE, FINGER_XY_LIMIT,
    FINGER_Z_NOMINAL, FINGER_Z_ORIGIN, FINGER_Z_RANGE, PUSH_SUCCESS_TOL, SUBSTEPS,
    finger_box_separated, finger_in_range, finger_touches_bar, obstacle_start_feasible,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::PhysicsPipeline;

/// Clearance beyond the finger radius under which physics sub-steps are always
/// simulated: well above rapier's contact prediction distance (0.02) plus one
/// sub-step of finger motion (at most 0.0035).
pub const SKIP_MARGIN: f32 = 0.05;

/// Configuration of a pushing environment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushConfig {
    /// Whether the bar stands on the table (obstacle pushing).
    pub obstacle: bool,
    /// Action uncertainty u.
    pub action_noise: f32,
    /// One-sided "drift" perturbation (true) or the centred one (false).
    pub drift: bool,
    /// Clip the action to [-0.1, 0.1] before perturbing it too (this
    /// system's earlier order; false: perturb, then clip, as published).
    pub clip_before_perturb: bool,
    /// Draw the finger's start uniformly in [-1, 1]^2 instead of (0, 0).
    pub random_finger_start: bool,
}

impl PushConfig {
    /// The published configuration: basic pushing u = 0.1 with drift,
    /// obstacle pushing u = 0.5 without; the finger starts at (0, 0). Any
    /// scenario other than [`Scenario::PushObstacle`] gives basic pushing.
    pub fn published(scenario: Scenario) -> Self {
        let sc = if scenario == Scenario::PushObstacle {
            Scenario::PushObstacle
        } else {
            Scenario::PushBasic
        };
        PushConfig {
            obstacle: sc == Scenario::PushObstacle,
            action_noise: sc.default_action_noise(),
            drift: sc.default_drift(),
            clip_before_perturb: false,
            random_finger_start: false,
        }
    }

    /// The scenario this configuration simulates.
    pub fn scenario(&self) -> Scenario {
        if self.obstacle {
            Scenario::PushObstacle
        } else {
            Scenario::PushBasic
        }
    }

    /// Checks the values (the noise finite and >= 0).
    pub fn validate(&self) -> Result<()> {
        if !self.action_noise.is_finite() || self.action_noise < 0.0 {
            return Err(Error::invalid(
                "push.action_noise",
                "must be a finite number >= 0",
            ));
        }
        Ok(())
    }
}

/// Physics counters of one environment since it was built.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PushStats {
    /// Environment steps taken.
    pub steps: u64,
    /// Physics sub-steps simulated by rapier.
    pub simulated_substeps: u64,
    /// Physics sub-steps skipped by the exact shortcut.
    pub skipped_substeps: u64,
}

/// A pushing environment (basic or obstacle).
pub struct PushEnv {
    config: PushConfig,
    // World state.
    rng: ChaCha8Rng,
    start: EpisodeStart,
    /// Finger (x, y, relative z): the commanded position the kinematic body follows exactly.
    finger: [f32; 3],
    /// The last step's action after the perturbation, before its clip.
    perturbed: [f32; 3],
    steps: usize,
    world: PushWorld,
    stats: PushStats,
    /// Whether the exact shortcut is on (it is by default).
    shortcut: bool,
    // Scratch: rapier's solver workspace.
    pipeline: PhysicsPipeline,
}

impl std::fmt::Debug for PushEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PushEnv")
            .field("config", &self.config)
            .field("start", &self.start)
            .field("finger", &self.finger)
            .field("steps", &self.steps)
            .finish_non_exhaustive()
    }
}

fn finger_abs(f: [f32; 3]) -> [f32; 3] {
    [f[0], f[1], f[2] + FINGER_Z_ORIGIN]
}

#[inline]
fn axis_in_range(axis: usize, v: f32) -> bool {
    if axis < 2 {
        v.abs() < FINGER_XY_LIMIT
    } else {
        v > FINGER_Z_RANGE.0 && v < FINGER_Z_RANGE.1
    }
}

impl PushEnv {
    /// A pushing environment, reset with seed 0.
    pub fn new(config: PushConfig) -> Result<Self> {
        config.validate()?;
        let finger = [0.0, 0.0, FINGER_Z_NOMINAL];
        let mut pipeline = PhysicsPipeline::new();
        pipeline.counters.disable();
        let mut env = PushEnv {
            config,
            rng: ChaCha8Rng::seed_from_u64(0),
            start: EpisodeStart::Push {
                finger,
                box_pos: [1.0, 1.0, BOX_REST_Z],
                goal: [0.0; 2],
            },
            finger,
            perturbed: [0.0; 3],
            steps: 0,
            world: PushWorld::new(config.obstacle, [1.0, 1.0], finger_abs(finger)),
            stats: PushStats::default(),
            shortcut: true,
            pipeline,
        };
        env.reset(0);
        Ok(env)
    }

    /// The published environment of a pushing scenario.
    pub fn published(scenario: Scenario) -> Result<Self> {
        if !scenario.is_push() {
            return Err(Error::WrongScenario {
                scenario,
                env: "push",
            });
        }
        PushEnv::new(PushConfig::published(scenario))
    }

    /// The configuration.
    pub fn config(&self) -> &PushConfig {
        &self.config
    }

    /// Starts an episode at a given start instead of a drawn one (tests,
    /// fixed evaluation starts); `seed` seeds the episode's action noise. The
    /// finger must be in range and the box on the table; the separation and
    /// feasibility rules of [`Env::reset`] are not applied.
    pub fn reset_to(
        &mut self,
        seed: u64,
        finger: [f32; 3],
        box_xy: [f32; 2],
        goal: [f32; 2],
    ) -> Result<()> {
        if !finger_in_range(finger) {
            return Err(Error::invalid("finger", "outside the allowed range"));
        }
        let on_table = |p: [f32; 2]| p.iter().all(|v| v.is_finite() && v.abs() < 1.5);
        if !on_table(box_xy) || !on_table(goal) {
            return Err(Error::invalid("box", "box and goal must lie on the table"));
        }
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.place(finger, box_xy, goal);
        Ok(())
    }

    fn place(&mut self, finger: [f32; 3], box_xy: [f32; 2], goal: [f32; 2]) {
        self.finger = finger;
        self.perturbed = [0.0; 3];
        self.steps = 0;
        self.world = PushWorld::new(self.config.obstacle, box_xy, finger_abs(finger));
        self.start = EpisodeStart::Push {
            finger,
            box_pos: [box_xy[0], box_xy[1], BOX_REST_Z],
            goal,
        };
    }

    /// The finger (x, y, relative z).
    pub fn finger(&self) -> [f32; 3] {
        self.finger
    }

    /// The last step's action after its perturbation and before the clip to
    /// [-0.1, 0.1]: what the published environment leaves in the caller's
    /// array, which it perturbs in place (zero before the first step).
    pub fn perturbed_action(&self) -> [f32; 3] {
        self.perturbed
    }

    /// Box centre (x, y, z absolute) and orientation quaternion (w, x, y, z).
    pub fn box_pose(&self) -> ([f32; 3], [f32; 4]) {
        self.world.box_pose()
    }

    /// Box linear and angular velocity.
    pub fn box_velocity(&self) -> ([f32; 3], [f32; 3]) {
        self.world.box_velocity()
    }

    /// Whether rapier has the box asleep.
    pub fn box_sleeping(&self) -> bool {
        self.world.box_sleeping()
    }

    /// Turns the exact shortcut (skipping physics while the box sleeps out of
    /// the finger's reach) on or off; on by default. Off simulates every
    /// sub-step (tests compare both; benchmarks measure the worst case).
    pub fn set_shortcut(&mut self, on: bool) {
        self.shortcut = on;
    }

    /// Physics counters since the environment was built.
    pub fn stats(&self) -> PushStats {
        self.stats
    }

    /// The finger body's position in rapier (x, y, relative z); equal to
    /// [`PushEnv::finger`] after every step.
    pub fn finger_body(&self) -> [f32; 3] {
        let t = self.world.finger_translation();
        [t[0], t[1], t[2] - FINGER_Z_ORIGIN]
    }

    fn draw_start(&mut self) -> ([f32; 3], [f32; 2], [f32; 2]) {
        let rng = &mut self.rng;
        loop {
            let finger = if self.config.random_finger_start {
                [
                    rng.random_range(-FINGER_SAMPLE_RANGE..FINGER_SAMPLE_RANGE),
                    rng.random_range(-FINGER_SAMPLE_RANGE..FINGER_SAMPLE_RANGE),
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
            if self.config.obstacle && !obstacle_start_feasible(finger, box_xy, goal) {
                continue;
            }
            return (finger, box_xy, goal);
        }
    }
}

impl Env for PushEnv {
    fn scenario(&self) -> Scenario {
        self.config.scenario()
    }

    fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        let (finger, box_xy, goal) = self.draw_start();
        self.place(finger, box_xy, goal);
    }

    fn step(&mut self, action: &[f32]) {
        let p = perturb_push(
            [action[0], action[1], action[2]],
            self.config.action_noise,
            self.config.drift,
            self.config.clip_before_perturb,
            &mut self.rng,
        );
        self.perturbed = p.perturbed;
        let d = p.executed.map(|x| x / SUBSTEPS as f32);
        let mut f = self.finger;
        // Whether the kinematic body lags behind `f` because sub-steps were skipped.
        let mut lagging = false;
        let reach = FINGER_RADIUS + SKIP_MARGIN;
        for _ in 0..SUBSTEPS {
            let mut n = f;
            for i in 0..3 {
                let c = f[i] + d[i];
                if axis_in_range(i, c) {
                    n[i] = c;
                }
            }
            if self.config.obstacle && finger_touches_bar(n) {
                n = f;
            }
            let target = finger_abs(n);
            if self.shortcut
                && self.world.box_sleeping()
                && (lagging || !self.world.finger_box_pair())
                && self.world.box_distance_lower_bound(target) > reach
            {
                lagging = true;
                self.stats.skipped_substeps += 1;
            } else {
                if lagging {
                    self.world.teleport_finger(finger_abs(f));
                    lagging = false;
                }
                self.world.step_to(&mut self.pipeline, target);
                self.stats.simulated_substeps += 1;
            }
            f = n;
        }
        if lagging {
            self.world.teleport_finger(finger_abs(f));
        }
        self.finger = f;
        self.steps += 1;
        self.stats.steps += 1;
    }

    fn observation(&self, out: &mut [f32]) {
        let (p, q) = self.world.box_pose();
        out[..3].copy_from_slice(&self.finger);
        out[3..6].copy_from_slice(&p);
        out[6..10].copy_from_slice(&q);
    }

    fn achieved_goal(&self, out: &mut [f32]) {
        let (p, _) = self.world.box_pose();
        out[..3].copy_from_slice(&self.finger);
        out[3..6].copy_from_slice(&p);
    }

    fn start(&self) -> &EpisodeStart {
        &self.start
    }

    fn success(&self) -> bool {
        let (p, _) = self.world.box_pose();
        dist2d([p[0], p[1]], self.start.goal()) < PUSH_SUCCESS_TOL
    }

    fn steps(&self) -> usize {
        self.steps
    }
}
