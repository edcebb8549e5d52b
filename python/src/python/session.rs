//! `Session`: one environment with its planner and rewards, as the single Gymnasium environment drives it; the HER reward and the resolved config as functions.

use super::arrays::{config, scenario, slice1, slice2, vec1, vec2};
use crate::error::{Error, Result};
use crate::rewards;
use crate::session::Session;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};

/// One local episode loop (see the crate's `session` module).
#[pyclass(module = "l2e._l2e", name = "Session")]
pub struct PySession {
    inner: Mutex<Session>,
}

impl PySession {
    fn get(&self) -> MutexGuard<'_, Session> {
        // A panic inside a step leaves the session as it was; keep using it.
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }
}

#[pymethods]
impl PySession {
    /// `Session(scenario=None, config=None, overrides=[])`: the configuration
    /// of `config` (a TOML path; the published one of `scenario` without it)
    /// with `overrides` (`(key, value)` pairs as `--set` takes them).
    #[new]
    #[pyo3(signature = (scenario=None, config_path=None, overrides=Vec::new()))]
    fn new(
        scenario: Option<&str>,
        config_path: Option<PathBuf>,
        overrides: Vec<(String, String)>,
    ) -> PyResult<Self> {
        let run = config(scenario, config_path, overrides)?;
        Ok(PySession {
            inner: Mutex::new(Session::new(run)?),
        })
    }

    /// The scenario's name.
    #[getter]
    fn scenario(&self) -> &'static str {
        self.get().scenario().name()
    }

    /// Observation width.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.get().scenario().obs_dim()
    }

    /// Plan state (and state-wide achieved goal) width.
    #[getter]
    fn state_dim(&self) -> usize {
        self.get().scenario().state_dim()
    }

    /// Goal width.
    #[getter]
    fn goal_dim(&self) -> usize {
        self.get().scenario().goal_dim()
    }

    /// Action width.
    #[getter]
    fn action_dim(&self) -> usize {
        self.get().scenario().action_dim()
    }

    /// Width of the actor policy's input (observation plus plan encoding or goal).
    #[getter]
    fn policy_input_dim(&self) -> usize {
        self.get().run().policy_input_dim()
    }

    /// Plan length L.
    #[getter]
    fn plan_length(&self) -> usize {
        self.get().run().plan().length
    }

    /// Steps per episode (`env.episode_len`).
    #[getter]
    fn episode_len(&self) -> usize {
        self.get().run().env().episode_len
    }

    /// Whether the actor's policy would see the goal (HER configs) rather than the plan's encoding.
    #[getter]
    fn goal_conditioned(&self) -> bool {
        self.get().run().goal_conditioned()
    }

    /// The resolved configuration as TOML.
    #[getter]
    fn config_toml(&self) -> String {
        self.get().run().to_toml_string()
    }

    /// Resets the environment with `seed` and plans the episode.
    fn reset(&self, seed: u64) -> PyResult<()> {
        Ok(self.get().reset(seed)?)
    }

    /// Steps with the policy action; returns `(reward, plan_reward, success, steps)`.
    fn step(&self, action: PyReadonlyArray1<'_, f32>) -> PyResult<(f32, f32, bool, usize)> {
        let a = slice1(&action, "action")?;
        let info = self.get().step(a)?;
        Ok((info.reward, info.plan_reward, info.success, info.steps))
    }

    /// The environment observation.
    fn observation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        vec1(py, self.get().observation())
    }

    /// The achieved goal (goal space).
    fn achieved_goal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        vec1(py, self.get().achieved_goal())
    }

    /// The achieved goal as the plan reward reads it (state-wide).
    fn achieved_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        vec1(py, self.get().achieved_state())
    }

    /// The desired goal (the plan's last state's goal part).
    fn desired_goal<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        Ok(vec1(py, self.get().desired_goal()?))
    }

    /// What the actor's policy sees now.
    fn policy_obs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        Ok(vec1(py, self.get().policy_input()?))
    }

    /// The plan, L x D.
    fn plan<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let s = self.get();
        let d = s.scenario().state_dim();
        Ok(vec2(py, s.plan()?.to_vec(), d)?)
    }

    /// The plan's encoding.
    fn plan_encoding<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        Ok(vec1(py, self.get().plan_encoding()?.to_vec()))
    }

    /// The plan's box keyframes, K x 2 (empty for the maze).
    fn plan_keyframes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        Ok(vec2(py, self.get().plan_keyframes()?.to_vec(), 2)?)
    }

    /// The seed the environment was reset with (the given one unless the start was redrawn).
    fn env_seed(&self) -> PyResult<u64> {
        Ok(self.get().env_seed()?)
    }

    /// Starts drawn for this episode.
    fn draws(&self) -> PyResult<u64> {
        Ok(self.get().draws()?)
    }

    /// The FV-RS reward of reaching `achieved` (state-wide) from `prev` under the episode's plan.
    #[pyo3(signature = (achieved, prev=None))]
    fn plan_reward(
        &self,
        achieved: PyReadonlyArray1<'_, f32>,
        prev: Option<PyReadonlyArray1<'_, f32>>,
    ) -> PyResult<f32> {
        let a = slice1(&achieved, "achieved")?;
        let p = prev.as_ref().map(|p| slice1(p, "prev")).transpose()?;
        Ok(self.get().plan_reward(p, a)?)
    }
}

/// `her_rewards(scenario, achieved, desired)`: the HER reward of each row (N x goal_dim each).
#[pyfunction]
pub fn her_rewards<'py>(
    py: Python<'py>,
    scenario_name: &str,
    achieved: PyReadonlyArray2<'py, f32>,
    desired: PyReadonlyArray2<'py, f32>,
) -> PyResult<Bound<'py, PyArray1<f32>>> {
    let s = scenario(scenario_name)?;
    let (a, ac) = slice2(&achieved, "achieved_goal")?;
    let (d, dc) = slice2(&desired, "desired_goal")?;
    if ac != s.goal_dim() || dc != s.goal_dim() {
        return Err(
            Error::invalid("goals", format!("{s} goals have {} columns", s.goal_dim())).into(),
        );
    }
    Ok(vec1(py, rewards::her_rewards(s, a, d)?))
}

/// `resolved_config(scenario=None, config_path=None, overrides=[])`: the resolved TOML.
#[pyfunction]
#[pyo3(signature = (scenario=None, config_path=None, overrides=Vec::new()))]
pub fn resolved_config(
    scenario: Option<&str>,
    config_path: Option<PathBuf>,
    overrides: Vec<(String, String)>,
) -> Result<String> {
    Ok(config(scenario, config_path, overrides)?.to_toml_string())
}
