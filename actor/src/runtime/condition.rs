//! What the policy sees beside the observation, per episode: the plan's encoding (L2E), the final goal (HER) or the current planned subgoal (planned subgoals + RL).

use crate::runtime::planner::PlannedEpisode;
use l2e_core::Scenario;
use l2e_core::config::RunConfig;
use l2e_core::goal::{SUBGOAL_REACHED, Subgoals};

/// One episode's conditioning.
#[derive(Debug, Clone, PartialEq)]
pub enum Condition {
    /// The plan's encoding, as the planner episode carries it.
    Plan,
    /// The final goal: the goal part of the plan's last state.
    Goal(Vec<f32>),
    /// Subgoals along the plan; the current one is given.
    Subgoals(Subgoals),
}

impl Condition {
    /// The conditioning `run` asks for, for `episode`.
    pub fn for_episode(run: &RunConfig, episode: &PlannedEpisode) -> Condition {
        let scenario = run.scenario();
        if !run.goal_conditioned() {
            Condition::Plan
        } else if run.plan().subgoals {
            Condition::Subgoals(Subgoals::published(scenario, episode.plan.as_slice()))
        } else {
            Condition::Goal(scenario.goal_of(episode.plan.last()).to_vec())
        }
    }

    /// Appends what the policy sees now to `input`.
    pub fn extend(&self, episode: &PlannedEpisode, input: &mut Vec<f32>) {
        match self {
            Condition::Plan => input.extend_from_slice(&episode.message.encoding),
            Condition::Goal(g) => input.extend_from_slice(g),
            Condition::Subgoals(s) => input.extend_from_slice(s.current()),
        }
    }

    /// After a step that reached `achieved` (a state-wide achieved goal):
    /// gives the next subgoal once the current one is reached; returns
    /// whether the subgoal changed.
    pub fn observe(&mut self, scenario: Scenario, achieved: &[f32]) -> bool {
        match self {
            Condition::Subgoals(s) => s.advance(scenario.goal_of(achieved), SUBGOAL_REACHED),
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use l2e_core::config::ConfigSource;
    use l2e_core::{Plan, encoder::PlanEncoder};
    use l2e_proto::v1 as pb;

    fn episode(scenario: Scenario) -> PlannedEpisode {
        // box from (0, 0) to (0.9, 0): subgoals at 0.3, 0.6 and the goal 0.9
        let rows: Vec<Vec<f32>> = (0..10)
            .map(|k| vec![-0.3, 0.0, 0.14, k as f32 * 0.1, 0.0, 0.65])
            .collect();
        let plan = Plan::from_rows(scenario, &rows).unwrap();
        let encoder =
            PlanEncoder::new(l2e_core::encoder::Encoding::None, scenario, 10, 0, false).unwrap();
        let mut encoding = Vec::new();
        encoder.encode(&plan, &mut encoding).unwrap();
        PlannedEpisode {
            message: pb::Plan {
                encoding,
                ..Default::default()
            },
            plan,
        }
    }

    fn config(sets: &[(&str, &str)]) -> RunConfig {
        let mut src = ConfigSource::new();
        for (k, v) in sets {
            src.set(k, v).unwrap();
        }
        src.build().unwrap()
    }

    #[test]
    fn each_agent_sees_its_condition() {
        let ep = episode(Scenario::PushBasic);
        let mut input = Vec::new();
        let l2e = Condition::for_episode(
            &config(&[("plan.encoding", "none"), ("plan.length", "10")]),
            &ep,
        );
        l2e.extend(&ep, &mut input);
        assert_eq!(input, ep.message.encoding);

        let her = config(&[("replay.strategy", "her-future")]);
        let mut goal = Condition::for_episode(&her, &ep);
        input.clear();
        goal.extend(&ep, &mut input);
        assert_eq!(input, vec![9.0f32 * 0.1, 0.0, 0.65]);
        assert!(!goal.observe(Scenario::PushBasic, &[0.0, 0.0, 0.14, 0.9, 0.0, 0.65]));

        let sub = config(&[("replay.strategy", "her-future"), ("plan.subgoals", "true")]);
        let mut c = Condition::for_episode(&sub, &ep);
        let seen = |c: &Condition| {
            let mut v = Vec::new();
            c.extend(&ep, &mut v);
            v[0]
        };
        assert!((seen(&c) - 0.3).abs() < 1e-6);
        // the finger's position does not count, only the box's
        assert!(!c.observe(Scenario::PushBasic, &[0.3, 0.0, 0.14, 0.0, 0.0, 0.65]));
        assert!(c.observe(Scenario::PushBasic, &[0.0, 0.0, 0.14, 0.25, 0.05, 0.65]));
        assert!((seen(&c) - 0.6).abs() < 1e-6);
        assert_eq!(input.len(), her.condition_dim());
    }
}
