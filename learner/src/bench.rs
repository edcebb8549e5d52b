//! The learner benchmark: SAC gradient steps per second on the CPU or a CUDA device.

use std::time::Instant;

use l2e_core::config::EntCoef;
use tch::Device;

use crate::batch::Batch;
use crate::nets::Precision;
use crate::sac::{Sac, SacSettings};

/// The paper's basic-pushing networks (policy and each critic).
pub const PAPER_NET_ARCH: [usize; 6] = [1024, 512, 256, 128, 64, 32];

/// Input width of the benchmark (10-D pushing state plus a 4-D plan encoding).
pub const BENCH_INPUT_DIM: usize = 14;
/// Action width of the benchmark.
pub const BENCH_ACTION_DIM: usize = 3;

/// Settings of the benchmark learner: 14-D input, 3-D action, gSDE, CPU.
pub fn bench_settings(net_arch: &[usize], seed: u64) -> SacSettings {
    bench_settings_on(net_arch, seed, Device::Cpu)
}

/// [`bench_settings`] on `device`.
pub fn bench_settings_on(net_arch: &[usize], seed: u64, device: Device) -> SacSettings {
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
        device,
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
    let (seed, device) = (settings.seed, settings.device);
    let mut sac = Sac::new(settings).expect("valid benchmark settings");
    let pool: Vec<Batch> = (0..8)
        .map(|k| Batch::random(batch, BENCH_INPUT_DIM, BENCH_ACTION_DIM, seed + k, device))
        .collect();
    for b in pool.iter().take(3) {
        sac.update(b).expect("benchmark update");
    }
    let start = Instant::now();
    for i in 0..steps {
        sac.update(&pool[i % pool.len()]).expect("benchmark update");
    }
    if let Device::Cuda(_) = device {
        // the last update's kernels are queued, not done
        tch::Cuda::synchronize(0);
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

/// Agent-updates per second of `agents` agents with `net_arch` (actor and each
/// critic), batch `batch` per agent, on `device` with `threads` libtorch
/// threads: for `agents` = 1 a single learner's gradient steps per second,
/// for a group G times its group steps per second (each updates every
/// agent), over `steps` timed steps after 3 warm-up steps.
pub fn agent_updates_per_s(
    net_arch: &[usize],
    agents: usize,
    batch: usize,
    steps: usize,
    threads: i32,
    device: Device,
) -> crate::Result<f64> {
    let settings = bench_settings_on(net_arch, 1, device);
    if agents <= 1 {
        return Ok(sac_updates_per_s_with(settings, batch, steps, threads));
    }
    tch::set_num_threads(threads);
    let mut sac = Sac::new_group(settings, agents)?;
    let pools: Vec<Vec<Batch>> = (0..4)
        .map(|k| {
            (0..agents)
                .map(|g| {
                    let seed = (k * agents + g) as u64;
                    Batch::random(batch, BENCH_INPUT_DIM, BENCH_ACTION_DIM, seed, device)
                })
                .collect()
        })
        .collect();
    for p in pools.iter().take(3) {
        sac.update_group(p)?;
    }
    let start = Instant::now();
    for i in 0..steps {
        sac.update_group(&pools[i % pools.len()])?;
    }
    if let Device::Cuda(_) = device {
        tch::Cuda::synchronize(0);
    }
    Ok((agents * steps) as f64 / start.elapsed().as_secs_f64())
}

/// Bytes of the paper's pushing policy (`[1024, 512, 256, 128, 64, 32]`, gSDE)
/// as published: the payload of the weight-latency benchmarks.
pub fn paper_policy_bytes() -> Vec<u8> {
    let sac = Sac::new(bench_settings(&PAPER_NET_ARCH, 1)).expect("paper settings");
    sac.policy_safetensors().expect("policy export")
}

/// Median publish→received latency in milliseconds of `data` over the
/// `SubscribeWeights` stream of a real Learner service on loopback (the
/// publish hands the bytes to the stream; the client decodes the message),
/// over `iters` publications after 2 warm-up ones.
pub fn grpc_weights_latency_ms(data: &[u8], iters: usize) -> crate::Result<f64> {
    use crate::service::{Identity, LearnerService};
    use crate::train::Shared;
    use l2e_proto::v1 as pb;
    use prost::bytes::Bytes;

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|e| crate::Error::Grpc(e.to_string()))?;
    let data = Bytes::copy_from_slice(data);
    rt.block_on(async move {
        let grpc = |e: String| crate::Error::Grpc(e);
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .map_err(|e| grpc(e.to_string()))?;
        let addr = listener.local_addr().map_err(|e| grpc(e.to_string()))?;
        let shared = Shared::new();
        let service = LearnerService::new(
            shared.clone(),
            Default::default(),
            Identity {
                instance: "bench".into(),
                config_digest: String::new(),
                device: "cpu".into(),
                batch_size: 0,
                shards: vec![],
                shm_service: None,
            },
        );
        let server = tokio::spawn(
            tonic::transport::Server::builder()
                .add_service(
                    pb::learner_server::LearnerServer::new(service)
                        .max_encoding_message_size(crate::server::MAX_MESSAGE_BYTES),
                )
                .serve_with_incoming(l2e_runtime::serve::incoming(listener)),
        );
        let channel = tonic::transport::Endpoint::from_shared(format!("http://{addr}"))
            .map_err(|e| grpc(e.to_string()))?
            .tcp_nodelay(true)
            .connect()
            .await
            .map_err(|e| grpc(e.to_string()))?;
        let mut client = pb::learner_client::LearnerClient::new(channel)
            .max_decoding_message_size(crate::server::MAX_MESSAGE_BYTES);
        let mut stream = client
            .subscribe_weights(pb::SubscribeWeightsRequest {
                after_version: 0,
                agent: 0,
            })
            .await
            .map_err(|e| grpc(e.to_string()))?
            .into_inner();
        let mut ms = Vec::new();
        for v in 1..=(iters + 2) as u64 {
            let t = Instant::now();
            shared.publish_grpc(0, v, data.clone());
            loop {
                let w = stream
                    .message()
                    .await
                    .map_err(|e| grpc(e.to_string()))?
                    .ok_or_else(|| grpc("stream ended".into()))?;
                if w.version == v {
                    break;
                }
            }
            if v > 2 {
                ms.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
        server.abort();
        ms.sort_by(f64::total_cmp);
        Ok(ms[ms.len() / 2])
    })
}
