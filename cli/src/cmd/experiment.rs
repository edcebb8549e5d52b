//! `l2e experiment run | report`: flags and wiring; the work is in [`crate::experiment`].

use crate::experiment::{baseline, manifest::ArmKind, report, runner};
use anyhow::{Context, Result};
use std::path::PathBuf;

/// Subcommands of `l2e experiment`.
#[derive(clap::Subcommand)]
pub enum ExperimentCmd {
    /// Runs every arm x seed of a manifest (finished runs are skipped,
    /// interrupted ones resumed; ctrl-c leaves everything resumable).
    Run(RunArgs),
    /// Writes report.md, summary.json and figure.png for an experiment directory; prints the Markdown.
    Report {
        /// The experiment directory (`--out` of `run`).
        dir: PathBuf,
    },
    /// One non-learning baseline run (used by `run`).
    #[command(hide = true)]
    Baseline(BaselineArgs),
}

/// Flags of `l2e experiment run`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// The manifest (experiments/*.toml).
    manifest: PathBuf,
    /// The scale profile of the manifest: cpu or paper.
    #[arg(long)]
    scale: String,
    /// Seeds per arm (default: the scale's).
    #[arg(long)]
    seeds: Option<usize>,
    /// Runs at once.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Experiment directory; default runs/experiments/<name>-<scale>.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Folder of the binaries; default: this binary's folder.
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    /// Seconds between progress lines when stderr is not a terminal.
    #[arg(long, default_value_t = 30.0)]
    progress_every_s: f64,
}

/// Flags of the hidden `l2e experiment baseline`.
#[derive(clap::Args)]
pub struct BaselineArgs {
    #[arg(long)]
    config: PathBuf,
    #[arg(long)]
    kind: String,
    #[arg(long)]
    dir: PathBuf,
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    #[arg(long)]
    idm_episodes: Option<usize>,
    #[arg(long)]
    idm_epochs: Option<usize>,
    /// published or described (an idm arm's `idm_variant`).
    #[arg(long, default_value = "published")]
    idm_variant: String,
}

/// An error of the user's input (exit 2) as opposed to a failure (exit 1).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// Runs the subcommand; `Ok(false)` when runs are left (failed or interrupted).
pub fn run(cmd: &ExperimentCmd) -> Result<bool> {
    match cmd {
        ExperimentCmd::Run(a) => {
            if a.jobs == 0 {
                return Err(InputError("invalid --jobs: must be at least 1".into()).into());
            }
            let manifest = crate::experiment::manifest::Manifest::load(&a.manifest)
                .map_err(|e| InputError(format!("invalid manifest {e}")))?;
            manifest
                .scale(&a.scale)
                .map_err(|e| InputError(format!("invalid {e}")))?;
            if a.seeds == Some(0) {
                return Err(InputError("invalid --seeds: must be at least 1".into()).into());
            }
            let out = a.out.clone().unwrap_or_else(|| {
                PathBuf::from("runs/experiments").join(format!("{}-{}", manifest.name, a.scale))
            });
            let opts = runner::RunOptions {
                manifest: a.manifest.clone(),
                scale: a.scale.clone(),
                seeds: a.seeds,
                jobs: a.jobs,
                out,
                bins: super::up::procs::bin_dir(a.bin_dir.as_deref())?,
                progress_every_s: a.progress_every_s,
            };
            let outcome = runner::run(&opts)?;
            Ok(outcome.left == 0)
        }
        ExperimentCmd::Report { dir } => {
            let s = report::write(dir)?;
            print!("{}", report::markdown(&s));
            Ok(true)
        }
        ExperimentCmd::Baseline(a) => {
            let config = l2e_core::config::ConfigSource::load(&a.config)
                .and_then(|s| s.build())
                .with_context(|| format!("--config {}", a.config.display()))?;
            let kind = match a.kind.as_str() {
                "plan" => ArmKind::Plan,
                "idm" => ArmKind::Idm,
                other => {
                    return Err(InputError(format!(
                        "invalid --kind: {other:?} (expected plan or idm)"
                    ))
                    .into());
                }
            };
            let variant = baseline::idm_variant(&a.idm_variant).map_err(InputError)?;
            let idm = match (a.idm_episodes, a.idm_epochs) {
                (Some(episodes), Some(epochs)) => Some(baseline::IdmTraining {
                    episodes,
                    epochs,
                    variant,
                }),
                _ => None,
            };
            let bins = super::up::procs::bin_dir(a.bin_dir.as_deref())?;
            let r = baseline::run(kind, &config, idm, &a.dir, &bins)?;
            println!("{}", serde_json::to_string(&r)?);
            Ok(true)
        }
    }
}
