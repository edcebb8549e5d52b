//! The reference rollout for the tests: an actor's environment stepped directly through the `Env` trait.

use super::arrays::{config, scenario, slice2, vec1, vec2};
use crate::reference;
use numpy::{PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;
use std::path::PathBuf;

/// The arrays a reference rollout returns: observations, achieved goals, successes.
type Arrays<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<bool>>,
);

/// `reference_rollout(scenario, seed, actions, config_path=None, overrides=[])`:
/// `(observations (T+1) x obs_dim, achieved (T+1) x state_dim, success T)`.
#[pyfunction]
#[pyo3(signature = (scenario_name, seed, actions, config_path=None, overrides=Vec::new()))]
pub fn reference_rollout<'py>(
    py: Python<'py>,
    scenario_name: &str,
    seed: u64,
    actions: PyReadonlyArray2<'py, f32>,
    config_path: Option<PathBuf>,
    overrides: Vec<(String, String)>,
) -> PyResult<Arrays<'py>> {
    let run = config(Some(scenario_name), config_path, overrides)?;
    let s = run.scenario();
    let (a, _) = slice2(&actions, "actions")?;
    let t = reference::rollout(s, run.env(), seed, a)?;
    Ok((
        vec2(py, t.observations, s.obs_dim())?,
        vec2(py, t.achieved, s.state_dim())?,
        vec1(py, t.success),
    ))
}

/// `reference_actions(scenario, seed, n)`: the example's fixed action stream, n x action_dim.
#[pyfunction]
pub fn reference_actions<'py>(
    py: Python<'py>,
    scenario_name: &str,
    seed: u64,
    n: usize,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let s = scenario(scenario_name)?;
    Ok(vec2(py, reference::actions(s, seed, n), s.action_dim())?)
}
