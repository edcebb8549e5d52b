//! A scripted pusher for basic pushing: the contact-heavy controller the environment benchmarks and the physics tests drive the finger with.

use crate::env::{Env, PushEnv};
use l2e_core::geometry::{ACTION_LIMIT, FINGER_Z_NOMINAL};

/// A scripted pusher (the contact-heavy worst case): it drives the finger,
/// at nominal height, to 0.3 behind the box on the side away from the goal,
/// then through the box towards the goal; `jitter` is added to the action.
pub fn pusher_action(env: &PushEnv, jitter: [f32; 3]) -> [f32; 3] {
    let (p, _) = env.box_pose();
    let f = env.finger();
    let g = env.start().goal();
    let (dx, dy) = (g[0] - p[0], g[1] - p[1]);
    let n = (dx * dx + dy * dy).sqrt().max(1e-6);
    let behind = [p[0] - dx / n * 0.3, p[1] - dy / n * 0.3];
    let close = ((f[0] - behind[0]).powi(2) + (f[1] - behind[1]).powi(2)).sqrt() < 0.1;
    let target = if close {
        [p[0] + dx / n * 0.5, p[1] + dy / n * 0.5]
    } else {
        behind
    };
    [
        (target[0] - f[0]).clamp(-ACTION_LIMIT, ACTION_LIMIT) + jitter[0],
        (target[1] - f[1]).clamp(-ACTION_LIMIT, ACTION_LIMIT) + jitter[1],
        (FINGER_Z_NOMINAL - f[2]).clamp(-ACTION_LIMIT, ACTION_LIMIT) + jitter[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use l2e_core::Scenario;

    #[test]
    fn the_pusher_moves_the_box() {
        let mut env = PushEnv::published(Scenario::PushBasic).unwrap();
        env.reset(3);
        let start = env.start().state();
        for _ in 0..60 {
            let a = pusher_action(&env, [0.0; 3]);
            env.step(&a);
        }
        let (p, _) = env.box_pose();
        let moved = ((p[0] - start[3]).powi(2) + (p[1] - start[4]).powi(2)).sqrt();
        assert!(moved > 0.2, "box moved {moved}");
    }
}
