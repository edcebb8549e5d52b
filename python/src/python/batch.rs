//! `Batch`: N sessions stepped in one call, for the vectorised Gymnasium environment.

use super::arrays::{config, slice2, vec1, vec2};
use crate::batch::{Batch, Rows};
use crate::error::Result;
use numpy::{PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};

/// N sessions of one configuration.
#[pyclass(module = "l2e._l2e", name = "Batch")]
pub struct PyBatch {
    inner: Mutex<Batch>,
    dims: Dims,
}

#[derive(Debug, Clone, Copy)]
struct Dims {
    obs: usize,
    goal: usize,
    state: usize,
    policy: usize,
}

impl PyBatch {
    fn get(&self) -> MutexGuard<'_, Batch> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn dict<'py>(&self, py: Python<'py>, r: Rows) -> Result<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let put = |k: &str, v: Bound<'py, PyAny>| {
            d.set_item(k, v)
                .map_err(|e| crate::Error::invalid(k, e.to_string()))
        };
        let dims = self.dims;
        put("observation", vec2(py, r.observation, dims.obs)?.into_any())?;
        put(
            "achieved_goal",
            vec2(py, r.achieved_goal, dims.goal)?.into_any(),
        )?;
        put(
            "desired_goal",
            vec2(py, r.desired_goal, dims.goal)?.into_any(),
        )?;
        put(
            "policy_obs",
            vec2(py, r.policy_obs, dims.policy)?.into_any(),
        )?;
        put("reward", vec1(py, r.reward).into_any())?;
        put("plan_reward", vec1(py, r.plan_reward).into_any())?;
        put("success", vec1(py, r.success).into_any())?;
        let steps: Vec<u64> = r.steps.into_iter().map(|s| s as u64).collect();
        put("steps", vec1(py, steps).into_any())?;
        Ok(d)
    }
}

#[pymethods]
impl PyBatch {
    /// `Batch(num_envs, scenario=None, config_path=None, overrides=[])`.
    #[new]
    #[pyo3(signature = (num_envs, scenario=None, config_path=None, overrides=Vec::new()))]
    fn new(
        num_envs: usize,
        scenario: Option<&str>,
        config_path: Option<PathBuf>,
        overrides: Vec<(String, String)>,
    ) -> PyResult<Self> {
        let run = config(scenario, config_path, overrides)?;
        let s = run.scenario();
        let dims = Dims {
            obs: s.obs_dim(),
            goal: s.goal_dim(),
            state: s.state_dim(),
            policy: run.policy_input_dim(),
        };
        Ok(PyBatch {
            inner: Mutex::new(Batch::new(&run, num_envs)?),
            dims,
        })
    }

    /// Number of sessions.
    #[getter]
    fn num_envs(&self) -> usize {
        self.get().len()
    }

    /// Resets session i with `seeds[i]` where it is not None; returns every session's rows.
    fn reset<'py>(&self, py: Python<'py>, seeds: Vec<Option<u64>>) -> PyResult<Bound<'py, PyDict>> {
        let mut b = self.get();
        b.reset(&seeds)?;
        let rows = b.rows(None)?;
        drop(b);
        Ok(self.dict(py, rows)?)
    }

    /// Steps session i with `actions[i]` where `active[i]`; returns every session's rows.
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
        active: Vec<bool>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (a, _) = slice2(&actions, "actions")?;
        let mut b = self.get();
        let infos = b.step(a, &active)?;
        let rows = b.rows(Some(&infos))?;
        drop(b);
        Ok(self.dict(py, rows)?)
    }

    /// Session i's plan, L x D.
    fn plan<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let b = self.get();
        Ok(vec2(py, b.session(i)?.plan()?.to_vec(), self.dims.state)?)
    }

    /// Session i's plan encoding.
    fn plan_encoding<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let b = self.get();
        Ok(vec1(py, b.session(i)?.plan_encoding()?.to_vec()))
    }

    /// The seed session i's environment was reset with.
    fn env_seed(&self, i: usize) -> PyResult<u64> {
        Ok(self.get().session(i)?.env_seed()?)
    }
}
