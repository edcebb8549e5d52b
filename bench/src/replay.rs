//! The replay keys of `l2e bench`: insert throughput with S^bias_{100,1000} on one core, bytes per stored transition, sampling throughput over gRPC.

use crate::relabel::POOL_PLANS;
use crate::{Error, Result};
use l2e_core::Scenario;
use l2e_core::config::{ConfigSource, RunConfig};
use l2e_proto::v1 as pb;
use l2e_replay::load::{connect, run_load_with, synthetic_episode};
use l2e_replay::{Outcome, Shard, ShardConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;
use std::time::Instant;

/// A push-basic run config with the given replay strategy (`bias:100:1000`
/// form), the rate limiter off and small warm-up.
pub fn bench_config(strategy: &str, capacity: usize) -> Result<RunConfig> {
    let mut s = ConfigSource::new();
    s.set("run.scenario", Scenario::PushBasic.name())?;
    let parts: Vec<&str> = strategy.split(':').collect();
    match parts.as_slice() {
        ["bias", n, m] => {
            s.set("replay.strategy", "bias")?;
            s.set("replay.n", n)?;
            s.set("replay.m", m)?;
        }
        ["uni", n] => {
            s.set("replay.strategy", "uniform")?;
            s.set("replay.n", n)?;
        }
        ["none"] => s.set("replay.strategy", "none")?,
        _ => {
            return Err(Error::invalid(
                "strategy",
                format!("{strategy:?} is not bias:N:M, uni:N or none"),
            ));
        }
    }
    s.set("replay.capacity", &capacity.to_string())?;
    s.set("replay.pool_capacity", &POOL_PLANS.to_string())?;
    s.set("replay.rate_limiter", "false")?;
    s.set("replay.min_size", "256")?;
    Ok(s.build()?)
}

/// An in-memory push-basic shard whose pool holds the benchmark's 10,000
/// random plans (as `l2e-core`'s relabelling benchmark).
pub fn bench_shard(strategy: &str, capacity: usize, seed: u64) -> Result<Shard> {
    let run = bench_config(strategy, capacity)?;
    let shard = Shard::open(ShardConfig::new(run.clone(), 0))?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let d = Scenario::PushBasic.state_dim();
    let l = run.plan().length;
    let plans: Vec<(Vec<f32>, Vec<f32>)> = (0..POOL_PLANS)
        .map(|_| {
            let p: Vec<f32> = (0..l * d).map(|_| rng.random_range(-1.3..1.3)).collect();
            let e = vec![p[3], p[4], p[(l - 1) * d + 3], p[(l - 1) * d + 4]];
            (p, e)
        })
        .collect();
    shard.push_pool_plans(plans.iter().map(|(p, e)| (&p[..], &e[..])))?;
    Ok(shard)
}

fn insert_n(shard: &Shard, episodes: usize, seed: u64) -> Result<()> {
    let run = shard.config().run.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    for seq in 0..episodes as u64 {
        let ep = synthetic_episode(&mut rng, &run, "bench", seq)?;
        match shard.insert_blocking(ep)?.outcome {
            Outcome::Stored(_) => {}
            other => return Err(Error::internal(format!("bench insert: {other:?}"))),
        }
    }
    Ok(())
}

/// Episodes per second inserted with S^bias_{n,m} (the published key uses
/// n = 100, m = 1000) through the whole in-process path (validation,
/// relabelling against a 10,000-plan pool, commit, store) on the calling
/// thread: one core. T = 250, L = 50, push-basic. One warm-up episode first.
pub fn insert_bias_episodes_per_s(n: usize, m: usize, episodes: usize, seed: u64) -> Result<f64> {
    let shard = bench_shard(&format!("bias:{n}:{m}"), 1_000_000, seed)?;
    insert_n(&shard, 1, seed)?;
    let started = Instant::now();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xbe0c);
    let run = shard.config().run.clone();
    for seq in 0..episodes.max(1) as u64 {
        let ep = synthetic_episode(&mut rng, &run, "timed", seq)?;
        shard.insert_blocking(ep)?;
    }
    Ok(episodes.max(1) as f64 / started.elapsed().as_secs_f64())
}

/// Bytes the store holds per real and per relabelled transition.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MemoryReport {
    /// Episodes stored.
    pub episodes: u64,
    /// Real transitions stored.
    pub real: u64,
    /// Relabelled transitions stored.
    pub relabelled: u64,
    /// Bytes of episodes (arrays, headers, own plans) per real transition.
    pub bytes_per_real_transition: f64,
    /// Bytes of copy references and copy-only plans per relabelled transition.
    pub bytes_per_relabelled_transition: f64,
}

/// Fills an in-memory push-basic shard with `episodes` episodes relabelled
/// by `strategy` (`bias:100:1000` form) and measures its memory.
pub fn memory_report(strategy: &str, episodes: usize, seed: u64) -> Result<MemoryReport> {
    let shard = bench_shard(strategy, usize::MAX / 4, seed)?;
    insert_n(&shard, episodes, seed)?;
    Ok(shard.with_store(|s| {
        let m = s.memory();
        MemoryReport {
            episodes: s.episodes_len() as u64,
            real: s.real(),
            relabelled: s.relabelled(),
            bytes_per_real_transition: m.real_bytes as f64 / s.real().max(1) as f64,
            bytes_per_relabelled_transition: m.relabelled_bytes as f64
                / s.relabelled().max(1) as f64,
        }
    }))
}

/// Bytes per stored relabelled transition with S^bias_{100,1000} (`episodes` episodes).
pub fn bytes_per_relabelled_transition(episodes: usize, seed: u64) -> Result<f64> {
    Ok(memory_report("bias:100:1000", episodes, seed)?.bytes_per_relabelled_transition)
}

/// Bytes per stored real transition (push-basic: 10-D observations) with S^bias_{100,1000}.
pub fn bytes_per_real_transition(episodes: usize, seed: u64) -> Result<f64> {
    Ok(memory_report("bias:100:1000", episodes, seed)?.bytes_per_real_transition)
}

/// Transitions per second a client receives over gRPC (loopback, in-process
/// server) in `batches` batches of `batch_size`, from a push-basic shard
/// filled with `episodes` episodes of S^uni_100 (rows as the published
/// strategy's: 100 plan copies per episode), rate limiter off.
pub async fn grpc_sample_transitions_per_s(
    episodes: usize,
    batches: u64,
    batch_size: u32,
    seed: u64,
) -> Result<f64> {
    let run = bench_config("uni:100", 1_000_000)?;
    let shard = Arc::new(
        tokio::task::spawn_blocking({
            let run = run.clone();
            move || Shard::open(ShardConfig::new(run, 0))
        })
        .await
        .map_err(|e| Error::internal(e.to_string()))??,
    );
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
    let addr = listener.local_addr()?.to_string();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(l2e_replay::serve(shard, listener, async {
        let _ = stop_rx.await;
    }));
    run_load_with(&addr, episodes, 2, &run, seed).await?;
    let mut client = connect(&addr).await?;
    let req = pb::SampleRequest {
        batch_size,
        num_batches: batches,
        seed,
        min_size: 0,
        agent: 0,
    };
    let started = Instant::now();
    let mut stream = client.sample(req).await?.into_inner();
    let mut rows = 0u64;
    while let Some(b) = stream.message().await? {
        rows += u64::from(b.batch_size);
    }
    let secs = started.elapsed().as_secs_f64();
    let _ = stop_tx.send(());
    server.await.map_err(|e| Error::internal(e.to_string()))??;
    Ok(rows as f64 / secs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_bench_runs() {
        let eps = insert_bias_episodes_per_s(5, 20, 2, 1).unwrap();
        assert!(eps > 0.0 && eps.is_finite());
        let m = memory_report("bias:10:50", 3, 2).unwrap();
        assert_eq!(m.real, 750);
        assert_eq!(m.relabelled, 3 * 10 * 250);
        assert!(m.bytes_per_relabelled_transition <= 16.0, "{m:?}");
        assert!(m.bytes_per_real_transition > 40.0, "{m:?}");
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn grpc_sampling_bench_runs() {
        let tps = grpc_sample_transitions_per_s(4, 5, 64, 3).await.unwrap();
        assert!(tps > 0.0);
    }
}
