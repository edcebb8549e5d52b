//! Random planning problems drawn as the environments draw them (reference 4.1 to 4.3), for benchmarks and tests.

use crate::manhattan::PushProblem;
use crate::rrt::MazeProblem;
use l2e_core::geometry::{
    BOX_SAMPLE_RANGE, FINGER_Z_NOMINAL, MAZE_OBSTACLES, Rect, finger_box_separated, maze_point_free,
};
use rand::Rng;

/// A basic-pushing start as the environment resets it: finger at (0, 0,
/// 0.14), box and goal uniform in [-1.3, 1.3]^2, finger and box apart.
pub fn random_push_problem<R: Rng + ?Sized>(rng: &mut R) -> PushProblem {
    let r = BOX_SAMPLE_RANGE;
    let finger = [0.0, 0.0, FINGER_Z_NOMINAL];
    loop {
        let b = [rng.random_range(-r..=r), rng.random_range(-r..=r)];
        let g = [rng.random_range(-r..=r), rng.random_range(-r..=r)];
        if finger_box_separated([finger[0], finger[1]], b) {
            return PushProblem::new(finger, b, g);
        }
    }
}

/// A maze episode as the environment draws it: 3 obstacles
/// ([`Rect::random_obstacle`]) and uniform collision-free start and goal.
pub fn random_maze_problem<R: Rng + ?Sized>(rng: &mut R) -> MazeProblem {
    let obstacles: Vec<Rect> = (0..MAZE_OBSTACLES)
        .map(|_| Rect::random_obstacle(rng))
        .collect();
    let mut point = || loop {
        let p = [rng.random::<f32>(), rng.random::<f32>()];
        if maze_point_free(p, &obstacles) {
            return p;
        }
    };
    let (start, goal) = (point(), point());
    MazeProblem {
        start,
        goal,
        obstacles,
    }
}
