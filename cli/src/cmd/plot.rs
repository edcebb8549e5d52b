//! `l2e plot`: learning curves of runs (run directories or CSV files) as a PNG; prints the PNG's path.

use crate::plot::{self, Curve, PlotError, Series};
use std::path::{Path, PathBuf};

/// Flags of `l2e plot`.
#[derive(clap::Args)]
pub struct PlotArgs {
    /// Run directories (each containing curve.csv) or curve CSV files.
    #[arg(value_name = "RUN", required_unless_present = "group")]
    runs: Vec<PathBuf>,
    /// Output PNG; default: curve.png in the run directory for one run, plot.png here for several.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Treat the runs as seeds of one experiment: mean and standard-error band
    /// (the agents of a run of several agents count as its seeds; one such run
    /// is drawn so without the flag).
    #[arg(long)]
    mean: bool,
    /// Title of the plot; default: the run's name, or "learning curves".
    #[arg(long)]
    title: Option<String>,
    /// A seed group drawn as its mean and standard-error band, as NAME=RUN[,RUN...]; repeatable.
    #[arg(long, value_name = "NAME=RUN,...")]
    group: Vec<String>,
    /// The y axis: the evaluations' success rate, or their mean return under the plan.
    #[arg(long, value_enum, default_value_t = plot::Metric::Success)]
    metric: plot::Metric,
}

/// The curve file of `arg` (a run directory or a CSV file) and the run's name.
fn locate(arg: &Path) -> (PathBuf, String) {
    let name_of = |p: &Path| {
        let p = std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
        p.file_name().map_or_else(
            || p.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    };
    if arg.is_dir() {
        (plot::curve_path(arg), name_of(arg))
    } else if arg.file_name().is_some_and(|n| n == "curve.csv") {
        let parent = arg
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        (arg.to_path_buf(), name_of(parent))
    } else {
        let stem = arg.file_stem().map_or_else(
            || arg.display().to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        (arg.to_path_buf(), stem)
    }
}

/// Every run of `args`, a run of several agents as one run per agent.
fn read_runs(args: &[PathBuf]) -> plot::Result<Vec<(String, Curve)>> {
    let mut runs = Vec::new();
    for arg in args {
        let (path, name) = locate(arg);
        runs.extend(plot::agent_runs(&name, plot::read_curve(&path)?));
    }
    Ok(runs)
}

/// Draws the plot and returns where it was written.
pub fn run(args: &PlotArgs) -> plot::Result<PathBuf> {
    let runs = read_runs(&args.runs)?;
    let mut groups = Vec::with_capacity(args.group.len());
    for spec in &args.group {
        let (name, members) = spec
            .split_once('=')
            .filter(|(n, m)| !n.is_empty() && !m.is_empty())
            .ok_or_else(|| {
                PlotError::Invalid(format!("--group {spec:?}: expected NAME=RUN[,RUN...]"))
            })?;
        let members: Vec<PathBuf> = members.split(',').map(PathBuf::from).collect();
        groups.push(Series {
            label: name.to_owned(),
            runs: read_runs(&members)?,
            mean: true,
        });
    }
    let several = args.runs.len() + args.group.len() > 1;
    let out = match &args.out {
        Some(out) => out.clone(),
        None if several || args.runs.is_empty() => PathBuf::from("plot.png"),
        None if args.runs.first().is_some_and(|p| p.is_dir()) => plot::plot_path(&args.runs[0]),
        None => args.runs[0].with_extension("png"),
    };
    let title = match &args.title {
        Some(t) => t.clone(),
        None if !several && groups.is_empty() => runs[0].0.clone(),
        None if !several => groups[0].label.clone(),
        None => "learning curves".to_owned(),
    };
    let series = if groups.is_empty() {
        let one_group_run = args.runs.len() == 1 && runs.len() > 1;
        plot::series_of(&runs, args.mean || one_group_run)
    } else {
        let mut series = plot::series_of(&runs, args.mean && !runs.is_empty());
        series.extend(groups);
        series
    };
    plot::render_metric(&series, args.metric, &out, &title)?;
    Ok(out)
}
