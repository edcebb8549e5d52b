//! `l2e collect-idm`: random-action rollouts of a pushing environment written as inverse-dynamics training data (safetensors obs, next_obs, action).

use crate::experiment::baseline::idm_variant;
use anyhow::{Context, Result, bail};
use l2e_actor::baseline::{IdmCollectConfig, collect_idm};
use l2e_actor::env::{PushConfig, PushEnv};
use l2e_core::Scenario;
use std::path::PathBuf;

/// Flags of `l2e collect-idm`.
#[derive(clap::Args)]
pub struct CollectArgs {
    /// push-basic or push-obstacle.
    #[arg(long, default_value = "push-basic")]
    scenario: String,
    /// Episodes from fresh random states.
    #[arg(long)]
    episodes: usize,
    /// Steps per episode.
    #[arg(long, default_value_t = 250)]
    steps: usize,
    /// Output safetensors file.
    #[arg(long)]
    out: PathBuf,
    /// Seed of the states, actions and noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// published (the authors' data script: executed, perturbed, unclipped
    /// actions; unscaled toward-box actions; the environment's starts) or
    /// described (commanded actions, starts spread over the finger's height).
    #[arg(long, default_value = "published")]
    variant: String,
}

/// What was written.
#[derive(serde::Serialize)]
pub struct CollectReport {
    out: PathBuf,
    scenario: String,
    episodes: usize,
    transitions: usize,
}

/// Collects and writes the data.
pub fn run(args: &CollectArgs) -> Result<CollectReport> {
    let scenario: Scenario = args
        .scenario
        .parse()
        .map_err(|e| anyhow::anyhow!("invalid --scenario: {e}"))?;
    if !scenario.is_push() {
        bail!("invalid --scenario: the inverse dynamics baseline is defined for pushing only");
    }
    let mut env = PushEnv::new(PushConfig::published(scenario))
        .context("building the pushing environment")?;
    let variant = idm_variant(&args.variant).map_err(|e| anyhow::anyhow!(e))?;
    let config = IdmCollectConfig {
        steps: args.steps,
        variant,
        ..IdmCollectConfig::published(args.episodes, args.seed)
    };
    let data = collect_idm(&mut env, &config)?;
    std::fs::write(&args.out, data.to_safetensors()?)
        .with_context(|| format!("writing {}", args.out.display()))?;
    Ok(CollectReport {
        out: args.out.clone(),
        scenario: scenario.name().to_string(),
        episodes: args.episodes,
        transitions: data.len(),
    })
}
