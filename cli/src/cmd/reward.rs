//! `l2e reward`: per-step FV-RS rewards and success flags of achieved goals under a plan.

use crate::input::{InputError, flatten_rows, read_json};
use l2e_core::{Plan, RewardFn, Scenario};
use std::path::Path;

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RewardInput {
    scenario: String,
    plan: Vec<Vec<f32>>,
    achieved: Vec<Vec<f32>>,
}

#[derive(serde::Serialize, Debug, PartialEq)]
pub struct RewardOutput {
    pub rewards: Vec<f32>,
    pub success: Vec<bool>,
}

/// Runs the command on the input at `path` and returns the JSON to print.
pub fn run(path: &Path) -> Result<RewardOutput, InputError> {
    let input: RewardInput = read_json(path)?;
    compute(&input)
}

fn compute(input: &RewardInput) -> Result<RewardOutput, InputError> {
    let scenario: Scenario = input
        .scenario
        .parse()
        .map_err(|e: l2e_core::Error| l2e_core::Error::invalid("scenario", e.to_string()))?;
    let plan = Plan::from_rows(scenario, &input.plan)?;
    let dim = scenario.state_dim();
    let achieved = flatten_rows("achieved", &input.achieved, dim)?;
    let reward = RewardFn::published(scenario);
    let mut rewards = vec![0.0f32; input.achieved.len()];
    reward.episode_rewards(plan.as_slice(), None, &achieved, &mut rewards);
    let success = achieved
        .chunks_exact(dim)
        .map(|g| reward.is_success(g, plan.last()))
        .collect();
    Ok(RewardOutput { rewards, success })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::parse_json;

    #[test]
    fn maze_rewards_and_errors() {
        let input: RewardInput = parse_json(
            r#"{"scenario": "maze", "plan": [[0.1, 0.1], [0.5, 0.5], [0.9, 0.9]],
                "achieved": [[0.1, 0.1], [0.9, 0.92]]}"#,
        )
        .unwrap();
        let out = compute(&input).unwrap();
        assert_eq!(out.success, vec![false, true]);
        assert!((out.rewards[0] - 0.45).abs() < 1e-6);
        assert_eq!(out.rewards[1], 1.0);

        let bad: RewardInput =
            parse_json(r#"{"scenario": "maze", "plan": [[0.1, 0.1], [0.5]], "achieved": []}"#)
                .unwrap();
        let e = compute(&bad).unwrap_err().to_string();
        assert!(e.contains("plan[1]"), "{e}");
        let bad: Result<RewardInput, _> =
            parse_json(r#"{"scenario": "maze", "plan": [[0.1, "x"]], "achieved": []}"#);
        let e = bad.err().unwrap().to_string();
        assert!(e.contains("plan[0][1]"), "{e}");
    }
}
