//! SAC gradient steps per second, one learner or an agent group, on either backend, the CPU or a CUDA device, from prepared random batches; and the machine's own matrix-product rate.

use std::time::Instant;

use l2e_core::config::Backend;
use l2e_learner::{Batch, HostBatch, Learner, Sac, SacSettings};
use tch::Device;

use crate::Result;

/// The paper's basic-pushing networks (policy and each critic).
pub const PAPER_NET_ARCH: [usize; 6] = [1024, 512, 256, 128, 64, 32];

/// The networks an agent-group report times: [64, 64], [256, 256] and the paper's.
pub const GROUP_NET_ARCHS: [&[usize]; 3] = [&[64, 64], &[256, 256], &PAPER_NET_ARCH];

/// [`SacSettings::pushing`] with `net_arch` on `device`.
pub fn settings_on(net_arch: &[usize], seed: u64, device: Device) -> SacSettings {
    SacSettings {
        device,
        ..SacSettings::pushing(net_arch, seed)
    }
}

/// A random batch of the pushing shape, `rows` rows.
fn random_batch(rows: usize, seed: u64, device: Device) -> Batch {
    Batch::random(
        rows,
        SacSettings::PUSHING_INPUT_DIM,
        SacSettings::PUSHING_ACTION_DIM,
        seed,
        device,
    )
}

/// Waits for the device's queued kernels (CUDA runs asynchronously).
fn synchronize(device: Device) {
    if let Device::Cuda(ordinal) = device {
        tch::Cuda::synchronize(ordinal as i64);
    }
}

/// Gradient steps per second of SAC with `net_arch` (actor and each critic), batch
/// `batch`, over `steps` timed steps after 3 warm-up steps, on the CPU with 2
/// libtorch threads.
pub fn sac_updates_per_s(net_arch: &[usize], batch: usize, steps: usize, seed: u64) -> Result<f64> {
    sac_updates_per_s_with(SacSettings::pushing(net_arch, seed), batch, steps, 2)
}

/// [`sac_updates_per_s`] for any settings of the pushing shape (for example in
/// bf16 or on CUDA) and any number of libtorch threads. Each step takes the
/// next of 8 prepared batches (building batches is not timed; in the service
/// it overlaps the updates).
pub fn sac_updates_per_s_with(
    settings: SacSettings,
    batch: usize,
    steps: usize,
    threads: i32,
) -> Result<f64> {
    tch::set_num_threads(threads);
    let (seed, device) = (settings.seed, settings.device);
    let mut sac = Sac::new(settings)?;
    let pool: Vec<Batch> = (0..8)
        .map(|k| random_batch(batch, seed + k, device))
        .collect();
    for b in pool.iter().take(3) {
        sac.update(b)?;
    }
    let start = Instant::now();
    for i in 0..steps {
        sac.update(&pool[i % pool.len()])?;
    }
    synchronize(device);
    Ok(steps as f64 / start.elapsed().as_secs_f64())
}

/// Agent-updates per second of `agents` agents with `net_arch` (actor and each
/// critic), batch `batch` per agent, on `device` and `backend` with `threads`
/// compute threads: G times the group's steps per second (each updates every
/// agent; for one agent a single learner's steps per second), over `steps`
/// timed steps after 3 warm-up steps, each on the next of 4 prepared batches
/// per agent (building batches is not timed; in the service it overlaps the
/// updates), the losses read as often as the service reads them.
#[allow(clippy::too_many_arguments)]
pub fn agent_updates_per_s(
    net_arch: &[usize],
    agents: usize,
    batch: usize,
    steps: usize,
    threads: usize,
    device: Device,
    backend: Backend,
) -> Result<f64> {
    let settings = settings_on(net_arch, 1, device);
    let mut learner = Learner::new(settings, agents.max(1), backend, threads)?;
    let pools: Vec<Vec<HostBatch>> = (0..4)
        .map(|k| {
            (0..agents.max(1))
                .map(|g| {
                    HostBatch::random(
                        batch,
                        SacSettings::PUSHING_INPUT_DIM,
                        SacSettings::PUSHING_ACTION_DIM,
                        (k * agents + g) as u64,
                    )
                })
                .collect()
        })
        .collect();
    for p in pools.iter().take(3) {
        learner.update(p)?;
    }
    // as the service's loop: the losses read back every LOSSES_EVERY steps only
    let start = Instant::now();
    for i in 0..steps {
        let losses = learner.step(&pools[i % pools.len()])?;
        if (i as u64 + 1).is_multiple_of(l2e_learner::train::LOSSES_EVERY) {
            losses.read();
        }
    }
    synchronize(device);
    Ok((agents.max(1) * steps) as f64 / start.elapsed().as_secs_f64())
}

/// This machine's sustained single-precision matrix-product rate, GFLOP/s:
/// libtorch's sgemm of two 1024 x 1024 matrices on `threads` threads (its
/// tuned kernels), repeated for about a second after a warm-up.
pub fn gemm_gflops(threads: usize, device: Device) -> f64 {
    tch::set_num_threads(threads as i32);
    let n = 1024i64;
    let a = tch::Tensor::randn([n, n], (tch::Kind::Float, device));
    let b = tch::Tensor::randn([n, n], (tch::Kind::Float, device));
    let _ = a.matmul(&b);
    synchronize(device);
    let start = Instant::now();
    let mut reps = 0u32;
    while start.elapsed().as_secs_f64() < 1.0 || reps < 3 {
        let _ = a.matmul(&b);
        reps += 1;
        synchronize(device);
    }
    let flops = 2.0 * (n * n * n) as f64 * reps as f64;
    flops / start.elapsed().as_secs_f64() / 1e9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_learner_reports_a_positive_rate() {
        let rate = sac_updates_per_s(&[32, 32], 64, 5, 0).unwrap();
        assert!(rate.is_finite() && rate > 0.0, "{rate}");
    }

    #[test]
    fn a_group_reports_a_positive_rate_per_agent() {
        for backend in [Backend::Tch, Backend::Native] {
            let rate = agent_updates_per_s(&[16, 16], 3, 32, 3, 1, Device::Cpu, backend).unwrap();
            assert!(rate.is_finite() && rate > 0.0, "{backend:?}: {rate}");
        }
    }
}
