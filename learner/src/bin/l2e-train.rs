//! `l2e-train`: the supervised training jobs (inverse dynamics model, plan VAE); saves safetensors and prints the final losses as one JSON line.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use l2e_core::config::{ConfigSource, RunConfig};
use l2e_learner::supervised::{
    IdmData, IdmSettings, VaeSettings, train_idm, train_vae, training_plans,
};
use l2e_runtime::telemetry::{self, LogFormat};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[derive(Parser)]
#[command(name = "l2e-train", version, about = "L2E supervised training jobs")]
struct Cli {
    /// Log format on stderr: text or json.
    #[arg(long, default_value = "text", global = true)]
    log_format: LogFormat,
    #[command(subcommand)]
    job: Job,
}

#[derive(Subcommand)]
enum Job {
    /// Inverse dynamics model phi(s, s') -> a from an `l2e collect-idm` file.
    Idm(IdmArgs),
    /// Plan VAE on plans drawn from the planner for a scenario.
    Vae(VaeArgs),
}

#[derive(Args)]
struct IdmArgs {
    /// Transitions file (safetensors: obs, next_obs, action).
    #[arg(long)]
    data: PathBuf,
    /// Output safetensors file.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 50)]
    epochs: usize,
    /// Hidden widths, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "256,256")]
    hidden: Vec<usize>,
    #[arg(long, default_value_t = 256)]
    batch_size: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

#[derive(Args)]
struct VaeArgs {
    /// Run configuration (scenario, plan length, keyframes, seed).
    #[arg(long, conflicts_with = "scenario")]
    config: Option<PathBuf>,
    /// Scenario with its published configuration, when no --config is given.
    #[arg(long)]
    scenario: Option<String>,
    /// Override a config key (repeatable), e.g. `--set plan.length=12`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Number of plans to draw (train plus held out).
    #[arg(long)]
    plans: usize,
    /// Output safetensors file.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 50)]
    epochs: usize,
    /// Encoder widths, comma-separated (decoder mirrored).
    #[arg(long, value_delimiter = ',', default_value = "1024,512,256,128,64,32")]
    hidden: Vec<usize>,
    #[arg(long, default_value_t = 64)]
    batch_size: usize,
    /// KL weight.
    #[arg(long, default_value_t = 1e-3)]
    beta: f64,
    /// Seed (default: the config's run.seed).
    #[arg(long)]
    seed: Option<u64>,
}

fn run_config(args: &VaeArgs) -> Result<RunConfig> {
    let mut source = match &args.config {
        Some(path) => ConfigSource::load(path)?,
        None => ConfigSource::new(),
    };
    if let Some(s) = &args.scenario {
        source.set("run.scenario", s)?;
    }
    for flag in &args.set {
        source.set_flag(flag)?;
    }
    Ok(source.build()?)
}

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    telemetry::init(cli.log_format);
    let json = match cli.job {
        Job::Idm(a) => {
            let bytes =
                std::fs::read(&a.data).with_context(|| format!("reading {}", a.data.display()))?;
            let data = IdmData::from_safetensors(&bytes)?;
            let settings = IdmSettings {
                hidden: a.hidden,
                epochs: a.epochs,
                batch_size: a.batch_size,
                seed: a.seed,
                ..IdmSettings::default()
            };
            let (idm, report) = train_idm(&data, &settings)?;
            write(&a.out, &idm.safetensors()?)?;
            serde_json::json!({ "job": "idm", "out": a.out, "report": report })
        }
        Job::Vae(a) => {
            let config = run_config(&a)?;
            let seed = a.seed.unwrap_or(config.run().seed);
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let plans = training_plans(&config, a.plans, &mut rng)?;
            let settings = VaeSettings {
                hidden: a.hidden,
                beta: a.beta,
                epochs: a.epochs,
                batch_size: a.batch_size,
                seed,
                ..VaeSettings::default()
            };
            let (vae, report) = train_vae(&plans, &settings)?;
            write(&a.out, &vae.safetensors()?)?;
            serde_json::json!({ "job": "vae", "out": a.out, "report": report })
        }
    };
    println!("{json}");
    Ok(())
}
