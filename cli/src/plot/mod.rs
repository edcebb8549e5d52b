//! Learning-curve plots: read `curve.csv` files of runs and render success rate against environment steps as a PNG.
//!
//! Drawn with `plotters` on its bitmap backend, with an embedded font (no system fonts needed), and
//! written with the pure-Rust `png` crate. [`read_curve`] and [`render_png`] are what `l2e up` calls on
//! every new row; `l2e plot` ([`crate::cmd::plot`]) wraps them for the command line.

mod curve;
mod render;
mod stats;

#[allow(
    unused_imports,
    reason = "API for `l2e up` and other callers, not all used by `l2e plot`"
)]
pub use curve::{Curve, CurvePoint, read_curve};
#[allow(
    unused_imports,
    reason = "API for callers that lay out around the plot"
)]
pub use render::{
    HEIGHT, Metric, Series, WIDTH, render_metric, render_png, render_series, series_of,
};
pub use stats::{interpolate, sorted_xy, sorted_xy_of};

use std::path::{Path, PathBuf};

/// What can go wrong reading curves or writing a plot.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// A curve file could not be read.
    #[error("cannot read {path}: {message}")]
    Read {
        /// The file.
        path: String,
        /// The IO error.
        message: String,
    },
    /// A line of a curve file is malformed.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        message: String,
    },
    /// The request itself makes no sense (for example, no runs at all).
    #[error("{0}")]
    Invalid(String),
    /// The PNG could not be written.
    #[error("cannot write {path}: {message}")]
    Write {
        /// The output file.
        path: String,
        /// The IO or encoding error.
        message: String,
    },
}

impl PlotError {
    /// Whether the error is the user's input (exit code 2) rather than a failure to write (exit code 1).
    pub fn is_input(&self) -> bool {
        !matches!(self, PlotError::Write { .. })
    }
}

/// Result of the plot functions.
pub type Result<T> = std::result::Result<T, PlotError>;

/// The learning-curve file of a run: `run_dir/curve.csv`.
pub fn curve_path(run_dir: &Path) -> PathBuf {
    run_dir.join("curve.csv")
}

/// The plot of a run: `run_dir/curve.png`.
pub fn plot_path(run_dir: &Path) -> PathBuf {
    run_dir.join("curve.png")
}

/// The runs a run's curve holds: one per agent of its group, named `NAME agent G`
/// (the run itself, under `name`, when it has one agent). The agents of one
/// run are seeds of one experiment.
pub fn agent_runs(name: &str, curve: Curve) -> Vec<(String, Curve)> {
    let agents = curve.by_agent();
    if agents.len() == 1 {
        return vec![(name.to_owned(), curve)];
    }
    agents
        .into_iter()
        .map(|(g, c)| (format!("{name} agent {g}"), c))
        .collect()
}
