//! Stable-Baselines3's SAC timed in the same run as this project's learner, by running `python/sb3_sac_updates.py` with a given Python.

use std::path::Path;
use std::process::Command;

use crate::{Error, Result};

/// The timing script, next to this crate's sources.
pub const SB3_SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/python/sb3_sac_updates.py");

/// How Stable-Baselines3 is run: the Python that has it, the timing script and the torch device.
pub struct Sb3<'a> {
    /// A Python with Stable-Baselines3 and torch.
    pub python: &'a Path,
    /// The timing script ([`SB3_SCRIPT`] where this crate was built).
    pub script: &'a Path,
    /// `cpu` or `cuda`.
    pub device: &'a str,
}

/// SB3's gradient steps per second at `net_arch` over `steps` steps with `threads` torch threads.
pub fn sb3_updates_per_s(
    sb3: &Sb3<'_>,
    net_arch: &[usize],
    steps: usize,
    threads: usize,
) -> Result<f64> {
    let arch: Vec<String> = net_arch.iter().map(usize::to_string).collect();
    let python = sb3.python;
    let out = Command::new(python)
        .arg(sb3.script)
        .arg(steps.to_string())
        .arg(arch.join(","))
        .arg(threads.to_string())
        .arg(sb3.device)
        .env("OMP_NUM_THREADS", threads.to_string())
        .output()
        .map_err(|source| Error::Sb3 {
            reason: format!("running {}: {source}", python.display()),
        })?;
    if !out.status.success() {
        return Err(Error::Sb3 {
            reason: format!(
                "{}: {}",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            ),
        });
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().unwrap_or_default();
    let v: serde_json::Value = serde_json::from_str(line).map_err(|e| Error::Sb3 {
        reason: format!("its output {line:?}: {e}"),
    })?;
    v["updates_per_s"].as_f64().ok_or_else(|| Error::Sb3 {
        reason: format!("no updates_per_s in {line:?}"),
    })
}
