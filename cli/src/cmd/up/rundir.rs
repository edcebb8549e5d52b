//! The run directory of `l2e up`: resolved config, logs, replay data, checkpoints, learning curve, TensorBoard events, and `services.json` (what `l2e status --run-dir` reads).

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// File listing the running services.
pub const SERVICES_FILE: &str = "services.json";
/// The resolved configuration every service of the run reads.
pub const CONFIG_FILE: &str = "config.toml";
/// Written once a run has reached its step limit (after the last evaluation):
/// `{"env_steps": N, "updates": N}`. `l2e experiment run` skips such runs.
pub const FINISHED_FILE: &str = "finished.json";

/// One service as `services.json` lists it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ServiceEntry {
    /// planner, replay, learner, actor or evaluator.
    pub role: String,
    /// Instance name.
    pub instance: String,
    /// The gRPC address it serves.
    pub address: String,
    /// Process id.
    pub pid: u32,
    /// Restarts after a crash.
    pub restarts: u32,
}

/// The whole `services.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Services {
    /// Run name.
    pub run: String,
    /// Launch number (1 for a new run, +1 per `--resume`).
    pub launch: u32,
    /// Process id of `l2e up`.
    pub supervisor_pid: u32,
    /// The services.
    pub services: Vec<ServiceEntry>,
}

/// Paths inside a run directory.
#[derive(Debug, Clone)]
pub struct RunDir {
    /// The directory.
    pub root: PathBuf,
}

impl RunDir {
    /// Creates the directory and its `logs` folder.
    pub fn create(root: &Path) -> Result<RunDir> {
        std::fs::create_dir_all(root.join("logs"))
            .with_context(|| format!("creating run directory {}", root.display()))?;
        Ok(RunDir {
            root: root.to_path_buf(),
        })
    }

    /// `config.toml`.
    pub fn config(&self) -> PathBuf {
        self.root.join(CONFIG_FILE)
    }
    /// `logs/<instance>.log`.
    pub fn log(&self, instance: &str) -> PathBuf {
        self.root.join("logs").join(format!("{instance}.log"))
    }
    /// `replay-<i>`: a shard's write-ahead log.
    pub fn replay(&self, shard: usize) -> PathBuf {
        self.root.join(format!("replay-{shard}"))
    }
    /// `checkpoints`.
    pub fn checkpoints(&self) -> PathBuf {
        self.root.join("checkpoints")
    }
    /// `tensorboard`: every service's event files (`tensorboard --logdir`).
    pub fn tensorboard(&self) -> PathBuf {
        self.root.join("tensorboard")
    }
    /// `curve.csv`.
    pub fn curve(&self) -> PathBuf {
        self.root.join("curve.csv")
    }
    /// `curve.png`.
    pub fn plot(&self) -> PathBuf {
        self.root.join("curve.png")
    }
    /// `finished.json`.
    pub fn finished(&self) -> PathBuf {
        self.root.join(FINISHED_FILE)
    }
    /// `services.json`.
    pub fn services(&self) -> PathBuf {
        self.root.join(SERVICES_FILE)
    }

    /// Writes `services.json` atomically.
    pub fn write_services(&self, s: &Services) -> Result<()> {
        let tmp = self.root.join(format!("{SERVICES_FILE}.tmp"));
        std::fs::write(&tmp, serde_json::to_vec_pretty(s)?)?;
        std::fs::rename(&tmp, self.services())?;
        Ok(())
    }
}

/// Reads a run directory's `services.json`.
pub fn read_services(root: &Path) -> Result<Services> {
    let path = root.join(SERVICES_FILE);
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "--run-dir {}: no {SERVICES_FILE} (is `l2e up` running there?)",
            root.display()
        )
    })?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a services file", path.display()))
}

/// The launch number of a run directory: one more than the last one.
pub fn next_launch(root: &Path) -> u32 {
    read_services(root).map(|s| s.launch + 1).unwrap_or(1)
}
