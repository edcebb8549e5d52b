//! The learner benchmark: SAC gradient steps per second on the CPU.

use std::time::Instant;

use l2e_core::config::EntCoef;
use tch::Device;

use crate::batch::Batch;
use crate::nets::Precision;
use crate::sac::{Sac, SacSettings};

/// Input width of the benchmark (10-D pushing state plus a 4-D plan encoding).
pub const BENCH_INPUT_DIM: usize = 14;
/// Action width of the benchmark.
pub const BENCH_ACTION_DIM: usize = 3;

/// Settings of the benchmark learner: 14-D input, 3-D action, gSDE, CPU.
pub fn bench_settings(net_arch: &[usize], seed: u64) -> SacSettings {
    SacSettings {
        input_dim: BENCH_INPUT_DIM,
        action_dim: BENCH_ACTION_DIM,
        net_arch: net_arch.to_vec(),
        gamma: 0.9,
        tau: 0.005,
        learning_rate: 3e-4,
        use_sde: true,
        log_std_init: -3.0,
        ent_coef: EntCoef::Auto { init: 1.0 },
        target_entropy: -(BENCH_ACTION_DIM as f64),
        seed,
        device: Device::Cpu,
        precision: Precision::F32,
    }
}

/// Gradient steps per second of SAC with `net_arch` (actor and each critic), batch
/// `batch`, over `steps` timed steps after 3 warm-up steps, on the CPU with 2
/// libtorch threads. Each step takes a fresh random batch from a pool of 8
/// prepared ones (batch building is not timed; in the service it overlaps).
pub fn sac_updates_per_s(net_arch: &[usize], batch: usize, steps: usize, seed: u64) -> f64 {
    sac_updates_per_s_with(bench_settings(net_arch, seed), batch, steps, 2)
}

/// [`sac_updates_per_s`] for any settings (the input and action widths must be the
/// benchmark's), e.g. with [`Precision::Bf16`], and any number of libtorch threads.
pub fn sac_updates_per_s_with(
    settings: SacSettings,
    batch: usize,
    steps: usize,
    threads: i32,
) -> f64 {
    tch::set_num_threads(threads);
    let seed = settings.seed;
    let mut sac = Sac::new(settings).expect("valid benchmark settings");
    let pool: Vec<Batch> = (0..8)
        .map(|k| {
            Batch::random(
                batch,
                BENCH_INPUT_DIM,
                BENCH_ACTION_DIM,
                seed + k,
                Device::Cpu,
            )
        })
        .collect();
    for b in pool.iter().take(3) {
        sac.update(b).expect("benchmark update");
    }
    let start = Instant::now();
    for i in 0..steps {
        sac.update(&pool[i % pool.len()]).expect("benchmark update");
    }
    steps as f64 / start.elapsed().as_secs_f64()
}
