//! A validated plan: L states of dimension D, row-major, with its box keyframes.

use crate::error::{Error, Result};
use crate::scenario::Scenario;

/// A plan of `len` states of dimension `dim` (row-major in `states`).
///
/// Invariants, checked by every constructor: every number is finite,
/// `len >= 2`, `dim == scenario.state_dim()`, `states.len() == len * dim`.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    scenario: Scenario,
    len: usize,
    dim: usize,
    states: Vec<f32>,
    keyframes: Vec<[f32; 2]>,
}

impl Plan {
    /// Builds a plan from row-major states, validating it for `scenario`.
    pub fn new(scenario: Scenario, states: Vec<f32>, dim: usize) -> Result<Self> {
        let want = scenario.state_dim();
        if dim != want {
            return Err(Error::invalid(
                "plan",
                format!("state dimension {dim} does not match {scenario} (expected {want})"),
            ));
        }
        if !states.len().is_multiple_of(dim) {
            return Err(Error::invalid(
                "plan",
                format!(
                    "{} numbers are not a whole number of {dim}-D states",
                    states.len()
                ),
            ));
        }
        let len = states.len() / dim;
        if len < 2 {
            return Err(Error::invalid(
                "plan",
                format!("a plan needs at least 2 states, got {len}"),
            ));
        }
        if let Some(i) = states.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(
                format!("plan[{}][{}]", i / dim, i % dim),
                "not a finite number",
            ));
        }
        Ok(Plan {
            scenario,
            len,
            dim,
            states,
            keyframes: Vec::new(),
        })
    }

    /// Builds a plan from rows (as JSON gives them), naming the bad row on error.
    pub fn from_rows(scenario: Scenario, rows: &[Vec<f32>]) -> Result<Self> {
        let dim = scenario.state_dim();
        let mut states = Vec::with_capacity(rows.len() * dim);
        for (k, row) in rows.iter().enumerate() {
            if row.len() != dim {
                return Err(Error::invalid(
                    format!("plan[{k}]"),
                    format!("expected {dim} numbers for {scenario}, got {}", row.len()),
                ));
            }
            states.extend_from_slice(row);
        }
        Plan::new(scenario, states, dim)
    }

    /// Attaches the intermediate box keyframes (x, y) the planner used.
    pub fn with_keyframes(mut self, keyframes: Vec<[f32; 2]>) -> Result<Self> {
        if let Some(i) = keyframes
            .iter()
            .position(|k| !k[0].is_finite() || !k[1].is_finite())
        {
            return Err(Error::invalid(
                format!("keyframes[{i}]"),
                "not a finite number",
            ));
        }
        self.keyframes = keyframes;
        Ok(self)
    }

    /// The scenario this plan was validated for.
    pub fn scenario(&self) -> Scenario {
        self.scenario
    }
    /// Number of states L.
    pub fn len(&self) -> usize {
        self.len
    }
    /// Always false: a plan has at least two states.
    pub fn is_empty(&self) -> bool {
        false
    }
    /// State dimension D.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// State k (0-based).
    pub fn state(&self, k: usize) -> &[f32] {
        &self.states[k * self.dim..(k + 1) * self.dim]
    }
    /// The first state (the start).
    pub fn first(&self) -> &[f32] {
        self.state(0)
    }
    /// The last state (the goal).
    pub fn last(&self) -> &[f32] {
        self.state(self.len - 1)
    }
    /// All states, row-major.
    pub fn as_slice(&self) -> &[f32] {
        &self.states
    }
    /// Intermediate box keyframes (x, y), empty when none were used.
    pub fn keyframes(&self) -> &[[f32; 2]] {
        &self.keyframes
    }
    /// The states as rows (for JSON output).
    pub fn rows(&self) -> Vec<Vec<f32>> {
        self.states.chunks(self.dim).map(<[f32]>::to_vec).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_names_the_problem() {
        let err = Plan::new(Scenario::Maze, vec![0.0, 0.0], 2).unwrap_err();
        assert!(err.to_string().contains("at least 2"), "{err}");
        let err = Plan::new(Scenario::Maze, vec![0.0, 0.0, f32::NAN, 1.0], 2).unwrap_err();
        assert_eq!(err, Error::invalid("plan[1][0]", "not a finite number"));
        let err = Plan::new(Scenario::PushBasic, vec![0.0; 8], 2).unwrap_err();
        assert!(err.to_string().contains("expected 6"), "{err}");
        let err = Plan::from_rows(Scenario::Maze, &[vec![0.0, 0.0], vec![1.0]]).unwrap_err();
        assert!(err.to_string().contains("plan[1]"), "{err}");
    }

    #[test]
    fn accessors_index_rows() {
        let p = Plan::from_rows(
            Scenario::Maze,
            &[vec![0.1, 0.2], vec![0.3, 0.4], vec![0.5, 0.6]],
        )
        .unwrap();
        assert_eq!(p.len(), 3);
        assert_eq!(p.state(1), &[0.3, 0.4]);
        assert_eq!(p.last(), &[0.5, 0.6]);
        assert_eq!(p.rows()[0], vec![0.1, 0.2]);
    }
}
