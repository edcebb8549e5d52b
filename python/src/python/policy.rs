//! `RustPolicy`: the actor's pure-Rust policy forward pass over a safetensors export, for parity with `l2e.policy.load`.

use super::arrays::{slice2, vec2};
use crate::error::{Error, Result};
use l2e_actor::policy::{ExplorationMatrix, Policy};
use numpy::{PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};

/// The actor's policy (`l2e_actor::policy::Policy`).
#[pyclass(module = "l2e._l2e", name = "RustPolicy")]
pub struct PyPolicy {
    inner: Mutex<Policy>,
}

impl PyPolicy {
    fn get(&self) -> MutexGuard<'_, Policy> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Applies `f(policy, row, out)` to every row of `obs`.
    fn rows<'py>(
        &self,
        py: Python<'py>,
        obs: &PyReadonlyArray2<'py, f32>,
        mut f: impl FnMut(&mut Policy, &[f32], &mut [f32]) -> l2e_actor::Result<()>,
    ) -> Result<Bound<'py, PyArray2<f32>>> {
        let (x, cols) = slice2(obs, "obs")?;
        let mut p = self.get();
        if cols != p.input_dim() {
            return Err(Error::invalid(
                "obs",
                format!("{cols} columns, the policy takes {}", p.input_dim()),
            ));
        }
        let ad = p.action_dim();
        let n = x.len() / cols.max(1);
        let mut out = vec![0.0f32; n * ad];
        for (row, o) in x.chunks_exact(cols).zip(out.chunks_exact_mut(ad)) {
            f(&mut p, row, o)?;
        }
        vec2(py, out, ad)
    }
}

#[pymethods]
impl PyPolicy {
    /// `RustPolicy(path)`: reads a policy safetensors file (`checkpoints/policy.safetensors`).
    #[new]
    fn new(path: PathBuf) -> PyResult<Self> {
        let bytes = std::fs::read(&path).map_err(|e| Error::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Ok(PyPolicy {
            inner: Mutex::new(Policy::from_safetensors(&bytes).map_err(Error::from)?),
        })
    }

    /// Input width.
    #[getter]
    fn input_dim(&self) -> usize {
        self.get().input_dim()
    }

    /// Action width.
    #[getter]
    fn action_dim(&self) -> usize {
        self.get().action_dim()
    }

    /// Hidden layer widths.
    #[getter]
    fn net_arch(&self) -> Vec<usize> {
        self.get().net_arch().to_vec()
    }

    /// Whether the policy explores with gSDE.
    #[getter]
    fn use_sde(&self) -> bool {
        self.get().use_sde()
    }

    /// The learner step the weights were exported at.
    #[getter]
    fn version(&self) -> u64 {
        self.get().version()
    }

    /// Deterministic actions `tanh(mu(obs))`, one row per observation row.
    fn deterministic<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        Ok(self.rows(py, &obs, |p, x, o| p.deterministic_action(x, o))?)
    }

    /// gSDE actions `tanh(mu + z E)` with `E = exp(log_std) * eps` (`eps`: L x A standard normals).
    fn explore<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
        eps: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (e, _) = slice2(&eps, "eps")?;
        let matrix = ExplorationMatrix::from_normals(&self.get(), e).map_err(Error::from)?;
        Ok(self.rows(py, &obs, |p, x, o| p.explore_action(x, &matrix, o))?)
    }

    /// Diagonal-Gaussian actions `tanh(mu + exp(log_std) * eps)` (`eps`: one row of A per observation).
    fn explore_diag<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
        eps: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (e, ec) = slice2(&eps, "eps")?;
        let mut rows = e.chunks_exact(ec.max(1));
        Ok(self.rows(py, &obs, |p, x, o| {
            let row = rows.next().unwrap_or(&[]);
            p.explore_action_diag(x, row, o)
        })?)
    }
}
