//! The `l2e` command line: `reward`, `relabel`, `plan`, `eval`, `load`, `status`, `up`, `experiment`, `plot`, `certs`, `bench` and `collect-idm`.
//!
//! Exit codes: 0 success, 2 malformed input (the message names the field), 1 any other failure.

mod cmd;
mod experiment;
mod input;
mod plot;
mod supervisor;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "l2e",
    version,
    about = "Learning to Execute: plan-conditioned RL training service"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Per-step FV-RS rewards and success flags of achieved goals under a plan (JSON in, JSON out).
    Reward {
        /// Input JSON file, or `-` for stdin.
        #[arg(long, default_value = "-")]
        input: PathBuf,
    },
    /// Returns of candidate plans over an episode and the S^bias selection (JSON in, JSON out).
    Relabel {
        /// Input JSON file, or `-` for stdin.
        #[arg(long, default_value = "-")]
        input: PathBuf,
    },
    /// Plans for a JSON array of problems, in-process or from a running planner.
    Plan(cmd::plan::PlanArgs),
    /// Evaluates a controller (plan execution) over fresh episodes; prints JSON.
    Eval(cmd::eval::EvalArgs),
    /// Inserts synthetic episodes into a replay shard from K concurrent clients.
    Load(cmd::load::LoadArgs),
    /// One row per service: role, address, health, version, key counters.
    Status(cmd::status::StatusArgs),
    /// Starts a training cluster as local processes (planner, replay shards,
    /// learner, actors, evaluator) and shows its progress.
    Up(cmd::up::UpArgs),
    /// Micro-benchmarks: relabelling, environments and planners on one core.
    Bench(cmd::bench::BenchArgs),
    /// Random-action rollouts as inverse-dynamics training data (safetensors); prints JSON.
    CollectIdm(cmd::collect::CollectArgs),
    /// A private CA and a server certificate for TLS (ca.crt, tls.crt, tls.key); prints JSON.
    Certs(cmd::certs::CertsArgs),
    /// The published figures: run a manifest's arms x seeds, report them as the paper does.
    #[command(subcommand)]
    Experiment(cmd::experiment::ExperimentCmd),
    /// Learning curves of runs (directories with curve.csv, or CSV files) as a PNG; prints its path.
    Plot(cmd::plot::PlotArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Reward { input } => input_json(cmd::reward::run(&input)),
        Command::Relabel { input } => input_json(cmd::relabel::run(&input)),
        Command::Plan(args) => plan(&args),
        Command::Eval(args) => json_or("l2e eval", cmd::eval::run(&args), |_| 2),
        Command::Load(args) => json_or("l2e load", cmd::load::run(&args), |_| 1),
        Command::Status(args) => verdict_or("l2e status", cmd::status::run(&args), |_| 1),
        Command::Up(args) => verdict_or("l2e up", cmd::up::run(&args).map(|()| true), |e| {
            // a service given up on is a failure; anything else, bad input
            if e.downcast_ref::<cmd::up::restart::GaveUp>().is_some() {
                1
            } else {
                2
            }
        }),
        Command::Bench(args) => {
            verdict_or("l2e bench", cmd::bench::run(&args).map(|()| true), |_| 1)
        }
        Command::CollectIdm(args) => json_or("l2e collect-idm", cmd::collect::run(&args), |_| 1),
        Command::Certs(args) => json_or("l2e certs", cmd::certs::run(&args), |e| {
            input_code(e.downcast_ref::<cmd::certs::InputError>().is_some())
        }),
        Command::Experiment(c) => verdict_or("l2e experiment", cmd::experiment::run(&c), |e| {
            input_code(e.downcast_ref::<cmd::experiment::InputError>().is_some())
        }),
        Command::Plot(args) => match cmd::plot::run(&args) {
            Ok(out) => {
                println!("{}", out.display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("l2e plot: {e}");
                ExitCode::from(input_code(e.is_input()))
            }
        },
    }
}

/// 2 for bad input, 1 for a failure.
fn input_code(input: bool) -> u8 {
    if input { 2 } else { 1 }
}

/// The JSON answer of a tool whose every error is bad input (exit 2).
fn input_json<T: serde::Serialize, E: std::fmt::Display>(r: Result<T, E>) -> ExitCode {
    match r {
        Ok(v) => {
            print_json(&v);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("l2e: {e}");
            ExitCode::from(2)
        }
    }
}

/// The JSON answer of `name`, or its error with the exit code `code` gives it.
fn json_or<T: serde::Serialize>(
    name: &str,
    r: anyhow::Result<T>,
    code: impl FnOnce(&anyhow::Error) -> u8,
) -> ExitCode {
    match r {
        Ok(v) => {
            print_json(&v);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{name}: {e:#}");
            ExitCode::from(code(&e))
        }
    }
}

/// Success or failure as `name` judged it, or its error with the exit code `code` gives it.
fn verdict_or(
    name: &str,
    r: anyhow::Result<bool>,
    code: impl FnOnce(&anyhow::Error) -> u8,
) -> ExitCode {
    match r {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("{name}: {e:#}");
            ExitCode::from(code(&e))
        }
    }
}

/// `l2e plan`: bad problems exit 2, a planner that cannot be reached 1.
fn plan(args: &cmd::plan::PlanArgs) -> ExitCode {
    match cmd::plan::run(args) {
        Ok(v) => {
            print_json(&v);
            ExitCode::SUCCESS
        }
        Err(cmd::plan::PlanFailure::Input(e)) => {
            eprintln!("l2e: {e}");
            ExitCode::from(2)
        }
        Err(cmd::plan::PlanFailure::Other(e)) => {
            eprintln!("l2e plan: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn print_json<T: serde::Serialize>(value: &T) {
    println!(
        "{}",
        serde_json::to_string(value).expect("output types always serialise")
    );
}
