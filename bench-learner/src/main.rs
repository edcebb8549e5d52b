//! `l2e-bench-learner`: times the learner on libtorch and prints one JSON report (`l2e bench` runs it; the flags and the printing, the rest is the library).

use std::process::ExitCode;

use clap::{Parser, ValueEnum};
use l2e_bench::learner::{GroupReport, GroupRow, LearnerReport, finite};
use l2e_bench_learner::sac::{GROUP_NET_ARCHS, PAPER_NET_ARCH, agent_updates_per_s, settings_on};
use l2e_bench_learner::weights::{grpc_weights_latency_ms, paper_policy_bytes, shm_latency_us};
use l2e_bench_learner::{Result, sac};

/// libtorch threads of every timing (the CPU figures are for 2 cores).
const THREADS: i32 = 2;
/// Rows per batch (per agent in a group).
const BATCH: usize = 256;
/// Publications timed by each latency benchmark.
const LATENCY_ITERS: usize = 20;

/// Times SAC gradient steps with the paper's networks and the paper policy's
/// publication latency over iceoryx2 and gRPC, or with --agents agent groups'
/// agent-updates per second, and prints them as one JSON object.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Timed gradient steps (per network and group size with --agents).
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..))]
    steps: u64,
    /// The device of the SAC timings.
    #[arg(long, value_enum, default_value_t = DeviceArg::Cpu)]
    device: DeviceArg,
    /// Time agent groups of these sizes instead, at [64, 64], [256, 256] and
    /// the paper's networks, batch 256 per agent.
    #[arg(long, value_delimiter = ',', value_name = "G,...", value_parser = clap::value_parser!(u64).range(1..))]
    agents: Vec<u64>,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum DeviceArg {
    /// The CPU, 2 libtorch threads.
    Cpu,
    /// The first CUDA device.
    Cuda,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let device = match args.device {
        DeviceArg::Cpu => tch::Device::Cpu,
        DeviceArg::Cuda if tch::Cuda::is_available() => tch::Device::Cuda(0),
        DeviceArg::Cuda => {
            eprintln!("l2e-bench-learner: invalid --device: cuda is not available");
            return ExitCode::from(2);
        }
    };
    let steps = args.steps as usize;
    let printed = if args.agents.is_empty() {
        learner_report(steps, device).map(|r| print(&r))
    } else {
        let agents: Vec<usize> = args.agents.iter().map(|&g| g as usize).collect();
        group_report(&agents, steps, device).map(|r| print(&r))
    };
    match printed {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("l2e-bench-learner: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The report as one JSON line on stdout.
fn print(report: &impl serde::Serialize) {
    let text = serde_json::to_string(report).expect("a report serialises");
    println!("{text}");
}

/// A figure that failed is reported as `null`, with the reason on stderr.
fn measured(what: &str, figure: Result<f64>) -> Option<f64> {
    match figure {
        Ok(x) => finite(x),
        Err(e) => {
            eprintln!("l2e-bench-learner: {what} not measured: {e}");
            None
        }
    }
}

/// SAC with the paper's networks on `device`, and the paper policy's latencies.
fn learner_report(steps: usize, device: tch::Device) -> Result<LearnerReport> {
    let settings = settings_on(&PAPER_NET_ARCH, 1, device);
    let updates = sac::sac_updates_per_s_with(settings, BATCH, steps, THREADS);
    let policy = paper_policy_bytes()?;
    Ok(LearnerReport {
        sac_updates_per_s_paper_nets: measured("sac updates/s", updates),
        sac_bench_device: format!("{device:?}"),
        sac_bench_steps: steps,
        policy_bytes_paper_nets: policy.len(),
        weights_shm_latency_us: measured(
            "shm latency",
            shm_latency_us(policy.len(), LATENCY_ITERS, "paper-policy"),
        ),
        weights_grpc_latency_ms: measured(
            "grpc latency",
            grpc_weights_latency_ms(&policy, LATENCY_ITERS),
        ),
    })
}

/// Agent-updates per second for each network and group size, one line per row on stderr as it goes.
fn group_report(agents: &[usize], steps: usize, device: tch::Device) -> Result<GroupReport> {
    let mut rows = Vec::new();
    for arch in GROUP_NET_ARCHS {
        for &g in agents {
            let rate = agent_updates_per_s(arch, g, BATCH, steps, THREADS, device)?;
            eprintln!("net_arch {arch:?}, G = {g}: {rate:.1} agent-updates/s");
            rows.push(GroupRow {
                net_arch: arch.to_vec(),
                agents: g,
                agent_updates_per_s: rate,
            });
        }
    }
    Ok(GroupReport {
        rows,
        device: format!("{device:?}"),
        batch_per_agent: BATCH,
        threads: THREADS as usize,
        steps,
    })
}
