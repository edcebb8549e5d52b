//! SAC gradient steps per second on the CPU (batch 256, gSDE, 2 libtorch threads),
//! for the paper's basic-pushing networks and for [256, 256], in float32 (SB3's
//! arithmetic) and with bf16 matrix products; prints one line per case and repeat.
//!
//! `OMP_WAIT_POLICY=PASSIVE cargo bench -p l2e-bench-learner --bench sac`; environment:
//! `L2E_BENCH_STEPS` timed steps per repeat (60), `L2E_BENCH_REPEATS` (3),
//! `L2E_BENCH_THREADS` (2). The Stable-Baselines3 anchor on this machine is 18.0
//! steps/s for the paper networks. Without `OMP_WAIT_POLICY=PASSIVE`, libgomp's
//! spinning threads collapse the rate on a busy 2-core machine.

use l2e_bench_learner::sac::sac_updates_per_s_with;
use l2e_learner::SacSettings;
use l2e_learner::nets::Precision;

fn env(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// User plus system CPU seconds of this process (Linux `/proc/self/stat`, 100 Hz ticks).
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit_once(')').map(|(_, rest)| rest).unwrap_or("");
    let fields: Vec<&str> = after.split_whitespace().collect();
    let tick = |i: usize| {
        fields
            .get(i)
            .and_then(|f| f.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    (tick(11) + tick(12)) / 100.0
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .unwrap_or_default()
        .split_whitespace()
        .next()
        .unwrap_or("?")
        .to_string()
}

fn main() {
    let steps = env("L2E_BENCH_STEPS", 60);
    let repeats = env("L2E_BENCH_REPEATS", 3);
    let threads = env("L2E_BENCH_THREADS", 2) as i32;
    let omp = std::env::var("OMP_WAIT_POLICY").unwrap_or_default();
    for arch in [&[1024usize, 512, 256, 128, 64, 32][..], &[256, 256][..]] {
        for precision in [Precision::F32, Precision::Bf16] {
            let runs: Vec<String> = (0..repeats)
                .map(|_| {
                    let settings = SacSettings {
                        precision,
                        ..SacSettings::pushing(arch, 0)
                    };
                    let (cpu0, wall0) = (cpu_seconds(), std::time::Instant::now());
                    let rate = sac_updates_per_s_with(settings, 256, steps, threads)
                        .expect("benchmark updates");
                    let (cpu, wall) = (cpu_seconds() - cpu0, wall0.elapsed().as_secs_f64());
                    // CPU seconds per wall second: below `threads` means a shared machine.
                    format!(
                        "{rate:.1} (cpu/wall {:.2}, load {})",
                        cpu / wall,
                        load_average()
                    )
                })
                .collect();
            println!(
                "sac_updates_per_s {precision:?} arch={arch:?} batch=256 steps={steps} threads={threads} OMP_WAIT_POLICY={omp:?}: {}",
                runs.join(", ")
            );
        }
    }
}
