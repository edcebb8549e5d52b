//! The `l2e` command line: `reward`, `relabel`, `plan`, `eval`, `load`, `status`, `up`, `experiment`, `plot`, `certs`, `bench` and `collect-idm`.
//!
//! Exit codes: 0 success, 2 malformed input (the message names the field), 1 any other failure.

mod cmd;
mod experiment;
mod input;
mod plot;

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
    let result = match cli.command {
        Command::Reward { input } => cmd::reward::run(&input).map(|o| print_json(&o)),
        Command::Relabel { input } => cmd::relabel::run(&input).map(|o| print_json(&o)),
        Command::Plan(args) => {
            return match cmd::plan::run(&args) {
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
            };
        }
        Command::Eval(args) => {
            return match cmd::eval::run(&args) {
                Ok(report) => {
                    print_json(&report);
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("l2e eval: {e:#}");
                    ExitCode::from(2)
                }
            };
        }
        Command::Load(args) => {
            return match cmd::load::run(&args) {
                Ok(report) => {
                    print_json(&report);
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("l2e load: {e:#}");
                    ExitCode::FAILURE
                }
            };
        }
        Command::Status(args) => {
            return match cmd::status::run(&args) {
                Ok(true) => ExitCode::SUCCESS,
                Ok(false) => ExitCode::FAILURE,
                Err(e) => {
                    eprintln!("l2e status: {e:#}");
                    ExitCode::FAILURE
                }
            };
        }
        Command::Up(args) => {
            return match cmd::up::run(&args) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("l2e up: {e:#}");
                    // a service given up on is a failure; anything else, bad input
                    let failed = e.downcast_ref::<cmd::up::restart::GaveUp>().is_some();
                    ExitCode::from(if failed { 1 } else { 2 })
                }
            };
        }
        Command::Bench(args) => {
            return match cmd::bench::run(&args) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("l2e bench: {e:#}");
                    ExitCode::FAILURE
                }
            };
        }
        Command::CollectIdm(args) => {
            return match cmd::collect::run(&args) {
                Ok(report) => {
                    print_json(&report);
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("l2e collect-idm: {e:#}");
                    ExitCode::FAILURE
                }
            };
        }
        Command::Certs(args) => {
            return match cmd::certs::run(&args) {
                Ok(report) => {
                    print_json(&report);
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("l2e certs: {e:#}");
                    let input = e.downcast_ref::<cmd::certs::InputError>().is_some();
                    ExitCode::from(if input { 2 } else { 1 })
                }
            };
        }
        Command::Experiment(cmd) => {
            return match cmd::experiment::run(&cmd) {
                Ok(true) => ExitCode::SUCCESS,
                Ok(false) => ExitCode::FAILURE,
                Err(e) => {
                    eprintln!("l2e experiment: {e:#}");
                    let input = e.downcast_ref::<cmd::experiment::InputError>().is_some();
                    ExitCode::from(if input { 2 } else { 1 })
                }
            };
        }
        Command::Plot(args) => {
            return match cmd::plot::run(&args) {
                Ok(out) => {
                    println!("{}", out.display());
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("l2e plot: {e}");
                    ExitCode::from(if e.is_input() { 2 } else { 1 })
                }
            };
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("l2e: {e}");
            ExitCode::from(2)
        }
    }
}

fn print_json<T: serde::Serialize>(value: &T) {
    println!(
        "{}",
        serde_json::to_string(value).expect("output types always serialise")
    );
}
