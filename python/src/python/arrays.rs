//! NumPy conversions: flat Rust rows to 1-D and 2-D arrays, read-only arrays to contiguous slices, and the shared argument parsing.

use crate::config::run_config;
use crate::error::{Error, Result};
use l2e_core::Scenario;
use l2e_core::config::RunConfig;
use numpy::ndarray::Array2;
use numpy::{
    Element, IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use std::path::PathBuf;

/// A 1-D array owning `v`.
pub fn vec1<'py, T: Element>(py: Python<'py>, v: Vec<T>) -> Bound<'py, PyArray1<T>> {
    v.into_pyarray(py)
}

/// A `rows x (v.len() / rows)` array owning `v`.
pub fn vec2<'py, T: Element>(
    py: Python<'py>,
    v: Vec<T>,
    cols: usize,
) -> Result<Bound<'py, PyArray2<T>>> {
    let rows = v.len().checked_div(cols).unwrap_or(0);
    let a = Array2::from_shape_vec((rows, cols), v)
        .map_err(|e| Error::invalid("array", e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// The values of a 1-D array, contiguous.
pub fn slice1<'a, T: Element>(a: &'a PyReadonlyArray1<'_, T>, name: &str) -> Result<&'a [T]> {
    a.as_slice()
        .map_err(|_| Error::invalid(name, "must be a contiguous array"))
}

/// The values of a 2-D array, row-major, with its column count.
pub fn slice2<'a, T: Element>(
    a: &'a PyReadonlyArray2<'_, T>,
    name: &str,
) -> Result<(&'a [T], usize)> {
    let cols = a.shape()[1];
    let s = a
        .as_slice()
        .map_err(|_| Error::invalid(name, "must be a C-contiguous array"))?;
    Ok((s, cols))
}

/// A scenario from its config name.
pub fn scenario(name: &str) -> Result<Scenario> {
    Ok(name.parse::<Scenario>()?)
}

/// The run configuration of the constructor arguments every class takes.
pub fn config(
    scenario_name: Option<&str>,
    path: Option<PathBuf>,
    overrides: Vec<(String, String)>,
) -> Result<RunConfig> {
    let s = scenario_name.map(scenario).transpose()?;
    run_config(s, path.as_deref(), &overrides)
}
