//! The three scenarios and the published per-scenario constants (reference sections 2, 4, 7).

use crate::error::{Error, Result};
use std::fmt;
use std::str::FromStr;

/// One of the three published tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scenario {
    /// Basic box pushing (reference 4.1).
    PushBasic,
    /// Box pushing around a fixed bar (reference 4.2).
    PushObstacle,
    /// 2D maze with three obstacles redrawn every episode (reference 4.3).
    Maze,
}

impl Scenario {
    /// All scenarios, in a fixed order.
    pub const ALL: [Scenario; 3] = [Scenario::PushBasic, Scenario::PushObstacle, Scenario::Maze];

    /// The name used in configs, JSON and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Scenario::PushBasic => "push-basic",
            Scenario::PushObstacle => "push-obstacle",
            Scenario::Maze => "maze",
        }
    }

    /// Whether this is one of the pushing tasks.
    pub fn is_push(self) -> bool {
        !matches!(self, Scenario::Maze)
    }

    /// Dimension D of a plan state and of an achieved goal: 6 for pushing
    /// (finger x, y, relative z; box x, y, z), 2 for the maze.
    pub fn state_dim(self) -> usize {
        if self.is_push() { 6 } else { 2 }
    }

    /// Dimension of the environment observation: 10 for pushing (finger
    /// x, y, relative z; box x, y, z; box quaternion w, x, y, z), 2 for the maze.
    pub fn obs_dim(self) -> usize {
        if self.is_push() { 10 } else { 2 }
    }

    /// Dimension of an action: 3 for pushing, 2 for the maze.
    pub fn action_dim(self) -> usize {
        if self.is_push() { 3 } else { 2 }
    }

    /// Published plan length L: 50 (basic), 100 (obstacle), 20 (maze).
    pub fn default_plan_len(self) -> usize {
        match self {
            Scenario::PushBasic => 50,
            Scenario::PushObstacle => 100,
            Scenario::Maze => 20,
        }
    }

    /// Published number of intermediate box keyframes: 0 (basic), 1 (obstacle), 0 (maze).
    pub fn default_keyframes(self) -> usize {
        match self {
            Scenario::PushObstacle => 1,
            _ => 0,
        }
    }

    /// Published episode length in steps (250 for every task).
    pub fn episode_len(self) -> usize {
        250
    }

    /// Published action uncertainty u: 0.1 (basic, drift), 0.5 (obstacle, no
    /// drift); for the maze the half-width of the additive uniform noise, 0.01.
    pub fn default_action_noise(self) -> f32 {
        match self {
            Scenario::PushBasic => 0.1,
            Scenario::PushObstacle => 0.5,
            Scenario::Maze => 0.01,
        }
    }

    /// Whether the published perturbation of this task is the one-sided "drift".
    pub fn default_drift(self) -> bool {
        matches!(self, Scenario::PushBasic)
    }

    /// Published discount: 0.9 for pushing, 0.8 for the maze.
    pub fn default_gamma(self) -> f64 {
        if self.is_push() { 0.9 } else { 0.8 }
    }

    /// Published hidden layers of the policy and of each critic.
    pub fn default_net_arch(self) -> Vec<usize> {
        match self {
            Scenario::PushBasic => vec![1024, 512, 256, 128, 64, 32],
            Scenario::PushObstacle => vec![512, 512, 512],
            Scenario::Maze => vec![512, 256, 128, 64, 32],
        }
    }

    /// Published evaluation interval in environment steps.
    pub fn default_eval_interval(self) -> u64 {
        match self {
            Scenario::PushBasic => 50_000,
            Scenario::PushObstacle => 250_000,
            Scenario::Maze => 50_000,
        }
    }
}

impl fmt::Display for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Scenario {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Scenario::ALL
            .into_iter()
            .find(|sc| sc.name() == s)
            .ok_or_else(|| Error::UnknownScenario { name: s.to_owned() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_is_rejected() {
        for sc in Scenario::ALL {
            assert_eq!(sc.name().parse::<Scenario>().unwrap(), sc);
        }
        let err = "push".parse::<Scenario>().unwrap_err();
        assert!(err.to_string().contains("push-basic"), "{err}");
    }

    #[test]
    fn dimensions_match_the_reference() {
        assert_eq!(Scenario::PushBasic.state_dim(), 6);
        assert_eq!(Scenario::Maze.state_dim(), 2);
        assert_eq!(Scenario::PushObstacle.obs_dim(), 10);
        assert_eq!(Scenario::PushObstacle.default_plan_len(), 100);
        assert_eq!(Scenario::Maze.default_plan_len(), 20);
    }
}
