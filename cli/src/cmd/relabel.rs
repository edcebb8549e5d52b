//! `l2e relabel`: returns of candidate plans over one episode and the S^bias selection rule.

use crate::input::{InputError, flatten_rows, read_json};
use l2e_core::relabel::{PlanPool, Relabeler, select_biased};
use l2e_core::{Error, Plan, RewardFn, Scenario};
use std::path::Path;

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RelabelInput {
    scenario: String,
    n: usize,
    achieved: Vec<Vec<f32>>,
    candidates: Vec<Vec<Vec<f32>>>,
}

#[derive(serde::Serialize, Debug, PartialEq)]
pub struct RelabelOutput {
    pub returns: Vec<f64>,
    pub kept: Vec<usize>,
}

/// Runs the command on the input at `path` and returns the JSON to print.
pub fn run(path: &Path) -> Result<RelabelOutput, InputError> {
    let input: RelabelInput = read_json(path)?;
    compute(&input)
}

fn compute(input: &RelabelInput) -> Result<RelabelOutput, InputError> {
    let scenario: Scenario = input
        .scenario
        .parse()
        .map_err(|e: Error| Error::invalid("scenario", e.to_string()))?;
    if input.n == 0 {
        return Err(Error::invalid("n", "must be >= 1").into());
    }
    if input.candidates.is_empty() {
        return Err(Error::invalid("candidates", "needs at least one plan").into());
    }
    if input.achieved.is_empty() {
        return Err(Error::invalid("achieved", "needs at least one step").into());
    }
    let dim = scenario.state_dim();
    let achieved = flatten_rows("achieved", &input.achieved, dim)?;
    let mut plans = Vec::with_capacity(input.candidates.len());
    let len = input.candidates[0].len();
    for (i, rows) in input.candidates.iter().enumerate() {
        let plan = Plan::from_rows(scenario, rows).map_err(|e| rename(e, i))?;
        if plan.len() != len {
            return Err(Error::invalid(
                format!("candidates[{i}]"),
                format!("has {} states, candidates[0] has {len}", plan.len()),
            )
            .into());
        }
        plans.push(plan.as_slice().to_vec());
    }
    let pool = PlanPool::from_plans(scenario, len, &plans)?;
    let ids: Vec<_> = pool.ids().collect();
    let mut relabeler = Relabeler::new(RewardFn::published(scenario));
    let returns = relabeler
        .candidate_returns(&achieved, &pool, &ids)?
        .to_vec();
    let kept = select_biased(&returns, input.n);
    Ok(RelabelOutput { returns, kept })
}

/// `plan[3][1]` from plan validation becomes `candidates[i][3][1]`.
fn rename(e: Error, i: usize) -> Error {
    match e {
        Error::Invalid { field, reason } => Error::Invalid {
            field: field.replacen("plan", &format!("candidates[{i}]"), 1),
            reason,
        },
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::parse_json;

    #[test]
    fn maze_candidates_are_scored_and_selected() {
        // Candidate 0 passes through the achieved states, 1 is far away, 2 equals 0.
        let input: RelabelInput = parse_json(
            r#"{"scenario": "maze", "n": 2,
                "achieved": [[0.1, 0.1], [0.5, 0.5]],
                "candidates": [[[0.1, 0.1], [0.5, 0.5], [0.9, 0.9]],
                               [[0.9, 0.1], [0.9, 0.2], [0.9, 0.3]],
                               [[0.1, 0.1], [0.5, 0.5], [0.9, 0.9]]]}"#,
        )
        .unwrap();
        let out = compute(&input).unwrap();
        assert_eq!(out.returns.len(), 3);
        assert_eq!(out.returns[0], out.returns[2]);
        assert!(out.returns[0] > out.returns[1]);
        // Two distinct values: the larger (first occurrence, 0) and the smaller (1).
        assert_eq!(out.kept, vec![0, 1]);
    }

    #[test]
    fn bad_candidates_are_named() {
        let input: RelabelInput = parse_json(
            r#"{"scenario": "maze", "n": 1, "achieved": [[0.1, 0.1]],
                "candidates": [[[0.1, 0.1], [0.5, 0.5]], [[0.1, 0.1], [0.5]]]}"#,
        )
        .unwrap();
        let e = compute(&input).unwrap_err().to_string();
        assert!(e.contains("candidates[1][1]"), "{e}");
    }
}
