//! Goals of the goal-conditioned baselines (reference sections 3 and 7): the goal part of a state, and planned subgoals along a plan's path.
//!
//! The HER baseline's goal is the box position (pushing: box x, y, z, the
//! state's entries 3..6) or the position (maze: the whole 2-D state); the
//! success test reads the x and y of it (pushing: within 0.1; maze: 0.05).
//!
//! Planned subgoals + RL: along the plan's goal path (the box's for pushing)
//! a subgoal every [`SUBGOAL_SPACING`] of path length, the plan's last
//! state's goal last; the agent is given the first, and the next once the
//! achieved goal is within [`SUBGOAL_REACHED`] (x, y) of the current one.

use crate::Scenario;

/// Path length between subgoals: 0.3, a tenth of the 3.0 table (reference section 7).
pub const SUBGOAL_SPACING: f32 = 0.3;

/// The next subgoal is given once the achieved goal is this close (x, y) to the current one.
pub const SUBGOAL_REACHED: f32 = 0.1;

impl Scenario {
    /// Width of a goal: 3 for pushing (box x, y, z), 2 for the maze.
    pub fn goal_dim(self) -> usize {
        if self.is_push() { 3 } else { 2 }
    }

    /// The goal part of a state or achieved goal of width [`Scenario::state_dim`].
    pub fn goal_of(self, state: &[f32]) -> &[f32] {
        if self.is_push() {
            &state[3..6]
        } else {
            &state[0..2]
        }
    }
}

fn xy_dist(a: &[f32], b: &[f32]) -> f32 {
    let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
    (dx * dx + dy * dy).sqrt()
}

/// The subgoals of one episode and which of them is current.
#[derive(Debug, Clone, PartialEq)]
pub struct Subgoals {
    dim: usize,
    goals: Vec<f32>,
    current: usize,
}

impl Subgoals {
    /// Subgoals along `plan` (row-major plan states of `scenario`): the goal
    /// path is walked state by state and, each time another `spacing` of
    /// x, y path length is covered, the point at exactly that arc length
    /// (interpolated linearly) becomes a subgoal; the last state's goal
    /// always ends the list, and an intermediate subgoal closer than
    /// `spacing / 2` to it is dropped.
    pub fn along(scenario: Scenario, plan: &[f32], spacing: f32) -> Subgoals {
        let sd = scenario.state_dim();
        let gd = scenario.goal_dim();
        let states = plan.len() / sd;
        assert!(
            states >= 1 && spacing > 0.0,
            "a plan and a positive spacing"
        );
        let point = |k: usize| scenario.goal_of(&plan[k * sd..(k + 1) * sd]);
        let mut goals = Vec::new();
        let mut travelled = 0.0f32;
        let mut next = spacing;
        for k in 1..states {
            let (a, b) = (point(k - 1), point(k));
            let seg = xy_dist(a, b);
            while seg > 0.0 && travelled + seg >= next {
                let f = (next - travelled) / seg;
                goals.extend(a.iter().zip(b).map(|(x, y)| x + f * (y - x)));
                next += spacing;
            }
            travelled += seg;
        }
        let last = point(states - 1);
        while goals.len() >= gd && xy_dist(&goals[goals.len() - gd..], last) < spacing / 2.0 {
            goals.truncate(goals.len() - gd);
        }
        goals.extend_from_slice(last);
        Subgoals {
            dim: gd,
            goals,
            current: 0,
        }
    }

    /// The published rule: every [`SUBGOAL_SPACING`] of path.
    pub fn published(scenario: Scenario, plan: &[f32]) -> Subgoals {
        Subgoals::along(scenario, plan, SUBGOAL_SPACING)
    }

    /// How many subgoals there are (the final goal included).
    pub fn len(&self) -> usize {
        self.goals.len() / self.dim
    }

    /// Whether there are none (never: the final goal is always there).
    pub fn is_empty(&self) -> bool {
        self.goals.is_empty()
    }

    /// Index of the current subgoal.
    pub fn index(&self) -> usize {
        self.current
    }

    /// Subgoal `k`.
    pub fn get(&self, k: usize) -> &[f32] {
        &self.goals[k * self.dim..(k + 1) * self.dim]
    }

    /// The subgoal the agent is given now.
    pub fn current(&self) -> &[f32] {
        self.get(self.current)
    }

    /// Moves past every subgoal that `goal` (a goal, [`Scenario::goal_dim`]
    /// wide) is within `reached` of, never past the last; returns whether it moved.
    pub fn advance(&mut self, goal: &[f32], reached: f32) -> bool {
        let before = self.current;
        while self.current + 1 < self.len() && xy_dist(goal, self.current()) < reached {
            self.current += 1;
        }
        self.current != before
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn push_plan(boxes: &[[f32; 2]]) -> Vec<f32> {
        boxes
            .iter()
            .flat_map(|b| [0.0, 0.0, 0.14, b[0], b[1], 0.65])
            .collect()
    }

    #[test]
    fn goal_parts() {
        let s = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        assert_eq!(Scenario::PushBasic.goal_of(&s), &[4.0, 5.0, 6.0]);
        assert_eq!(Scenario::Maze.goal_of(&s[..2]), &[1.0, 2.0]);
        assert_eq!(Scenario::PushObstacle.goal_dim(), 3);
    }

    #[test]
    fn subgoals_every_spacing_along_an_l_shaped_path() {
        // box from (0, 0) to (1, 0) then to (1, 0.5): length 1.5
        let plan = push_plan(&[[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [1.0, 0.5]]);
        let s = Subgoals::published(Scenario::PushBasic, &plan);
        let xy: Vec<[f32; 2]> = (0..s.len()).map(|k| [s.get(k)[0], s.get(k)[1]]).collect();
        let want = [[0.3, 0.0], [0.6, 0.0], [0.9, 0.0], [1.0, 0.2], [1.0, 0.5]];
        assert_eq!(xy.len(), want.len(), "{xy:?}");
        for (a, b) in xy.iter().zip(want) {
            assert!(xy_dist(a, &b) < 1e-5, "{xy:?}");
        }
        assert!(s.get(0)[2] == 0.65);
        // 1.2 lies 0.3 before the end, so it stays; a subgoal 0.1 before the end would not
        let short = push_plan(&[[0.0, 0.0], [0.35, 0.0]]);
        let s = Subgoals::published(Scenario::PushBasic, &short);
        assert_eq!(s.len(), 1);
        assert!((s.current()[0] - 0.35).abs() < 1e-6);
    }

    #[test]
    fn advances_only_when_within_reach_and_stops_at_the_goal() {
        let plan = push_plan(&[[0.0, 0.0], [0.9, 0.0]]);
        let mut s = Subgoals::published(Scenario::PushBasic, &plan);
        assert_eq!(s.len(), 3);
        assert!(!s.advance(&[0.15, 0.0, 0.65], SUBGOAL_REACHED));
        assert_eq!(s.index(), 0);
        assert!(s.advance(&[0.25, 0.0, 0.65], SUBGOAL_REACHED));
        assert_eq!(s.index(), 1);
        // a jump moves on to the next subgoal, and never past the last
        assert!(s.advance(&[0.62, 0.02, 0.65], SUBGOAL_REACHED));
        assert_eq!(s.index(), 2);
        assert!(!s.advance(&[0.9, 0.0, 0.65], SUBGOAL_REACHED));
        assert_eq!(s.index(), 2);
    }

    #[test]
    fn maze_subgoals_use_the_position() {
        let plan = [0.0, 0.0, 0.0, 0.7];
        let s = Subgoals::published(Scenario::Maze, &plan);
        assert_eq!(s.len(), 2);
        assert!((s.get(0)[1] - 0.3).abs() < 1e-6 && s.get(1) == [0.0, 0.7]);
    }
}
