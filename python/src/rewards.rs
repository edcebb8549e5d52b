//! The goal-conditioned (HER) reward over goal-space rows, with the replay server's own success test.
//!
//! A replay shard rewards a goal-conditioned transition with
//! `is_success(scenario, achieved, goal_state)` on state-wide vectors
//! (`replay.her_reward = "relabelled"`: the goal state is the relabelled one;
//! for the real transition the plan's last state). Gymnasium's goals are the
//! goal parts of those states ([`Scenario::goal_of`]); this places each goal
//! back where `goal_of` took it from and calls the same test, so the numbers
//! cannot drift from the server's.

use crate::error::{Error, Result};
use l2e_core::Scenario;
use l2e_core::reward::is_success;

/// Where a goal sits in a state: pushing entries 3..6, the maze 0..2.
fn goal_offset(scenario: Scenario) -> usize {
    if scenario.is_push() { 3 } else { 0 }
}

/// 1.0 where row i of `achieved` reaches row i of `desired` (both N x goal_dim), else 0.0.
pub fn her_rewards(scenario: Scenario, achieved: &[f32], desired: &[f32]) -> Result<Vec<f32>> {
    let gd = scenario.goal_dim();
    if achieved.len() != desired.len() || !achieved.len().is_multiple_of(gd) {
        return Err(Error::invalid(
            "goals",
            format!(
                "achieved ({}) and desired ({}) must be equal numbers of rows of {gd}",
                achieved.len(),
                desired.len()
            ),
        ));
    }
    let (sd, off) = (scenario.state_dim(), goal_offset(scenario));
    let (mut a, mut d) = (vec![0.0f32; sd], vec![0.0f32; sd]);
    Ok(achieved
        .chunks_exact(gd)
        .zip(desired.chunks_exact(gd))
        .map(|(x, y)| {
            a[off..off + gd].copy_from_slice(x);
            d[off..off + gd].copy_from_slice(y);
            f32::from(u8::from(is_success(scenario, &a, &d)))
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn success_within_the_scenario_tolerance() {
        let r = her_rewards(
            Scenario::PushBasic,
            &[0.0, 0.0, 0.65, 1.0, 1.0, 0.65],
            &[0.05, 0.05, 0.1, 1.2, 1.0, 0.65],
        )
        .unwrap();
        // z is not compared, only box x, y (within 0.1)
        assert_eq!(r, vec![1.0, 0.0]);
        let r = her_rewards(Scenario::Maze, &[0.5, 0.5], &[0.5, 0.56]).unwrap();
        assert_eq!(r, vec![0.0]);
        assert!(her_rewards(Scenario::Maze, &[0.5], &[0.5]).is_err());
    }
}
