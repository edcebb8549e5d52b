//! The plan-execution controller: act with the displacement between the plan state nearest the achieved goal and the next one.

use l2e_core::Plan;
use l2e_core::reward::nearest;

/// Something that turns (plan, achieved goal) into an action.
pub trait Controller {
    /// Writes the action for the current achieved goal into `action`.
    fn act(&mut self, plan: &Plan, achieved: &[f32], action: &mut [f32]);

    /// The same with the full observation at hand; controllers that need more
    /// than the achieved goal (the inverse dynamics model) override it.
    fn act_observed(
        &mut self,
        plan: &Plan,
        observation: &[f32],
        achieved: &[f32],
        action: &mut [f32],
    ) {
        let _ = observation;
        self.act(plan, achieved, action);
    }
}

/// Reference section 7's plan execution: at each step take the plan state
/// p_k closest to the achieved goal (full D-dimensional distance, first
/// minimum on ties) and act with p_{k+1} - p_k restricted to the actuated
/// coordinates (the finger's x, y, z for pushing; the position for the maze).
/// At the last plan state the action is zero.
#[derive(Debug, Default, Clone, Copy)]
pub struct PlanExecution;

impl Controller for PlanExecution {
    fn act(&mut self, plan: &Plan, achieved: &[f32], action: &mut [f32]) {
        let (k, _) = nearest(plan.as_slice(), achieved);
        if k + 1 >= plan.len() {
            action.fill(0.0);
            return;
        }
        let (p, q) = (plan.state(k), plan.state(k + 1));
        for (i, a) in action.iter_mut().enumerate() {
            *a = q[i] - p[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use l2e_core::Scenario;

    #[test]
    fn acts_along_the_plan_from_the_nearest_state() {
        let plan = Plan::from_rows(
            Scenario::Maze,
            &[
                vec![0.1, 0.1],
                vec![0.15, 0.1],
                vec![0.15, 0.2],
                vec![0.2, 0.2],
            ],
        )
        .unwrap();
        let mut a = [0.0f32; 2];
        PlanExecution.act(&plan, &[0.1, 0.11], &mut a);
        assert!((a[0] - 0.05).abs() < 1e-6 && a[1].abs() < 1e-6, "{a:?}");
        PlanExecution.act(&plan, &[0.16, 0.19], &mut a);
        assert!((a[0] - 0.05).abs() < 1e-6 && a[1].abs() < 1e-6, "{a:?}");
        PlanExecution.act(&plan, &[0.15, 0.12], &mut a);
        assert!(a[0].abs() < 1e-6 && (a[1] - 0.1).abs() < 1e-6, "{a:?}");
        PlanExecution.act(&plan, &[0.3, 0.3], &mut a);
        assert_eq!(a, [0.0, 0.0], "past the end of the plan: stand still");
    }

    #[test]
    fn pushing_moves_the_finger_only() {
        let plan = Plan::from_rows(
            Scenario::PushBasic,
            &[
                vec![0.0, 0.0, 0.14, 0.5, 0.0, 0.65],
                vec![0.0, 0.05, 0.2, 0.5, 0.0, 0.65],
                vec![0.0, 0.1, 0.3, 0.5, 0.1, 0.65],
            ],
        )
        .unwrap();
        let mut a = [0.0f32; 3];
        PlanExecution.act(&plan, &[0.0, 0.0, 0.14, 0.5, 0.0, 0.65], &mut a);
        assert!(
            (a[1] - 0.05).abs() < 1e-6 && (a[2] - 0.06).abs() < 1e-6,
            "{a:?}"
        );
    }
}
