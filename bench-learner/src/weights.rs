//! The paper policy's publication latency: over the iceoryx2 weights bus in one process, and over a real Learner service's SubscribeWeights stream on loopback.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use l2e_learner::service::{Identity, LearnerService};
use l2e_learner::train::Shared;
use l2e_learner::{Sac, SacSettings};
use l2e_proto::v1 as pb;
use l2e_runtime::serve::MAX_MESSAGE_BYTES;
use l2e_runtime::weights_bus::{WeightsPublisher, WeightsSubscriber, service_name};
use prost::bytes::Bytes;

use crate::sac::PAPER_NET_ARCH;
use crate::{Error, Result};

/// Publications before the timed ones (they warm the pages and the stream up).
const WARMUP: usize = 3;
/// How long one publication may take to arrive before the benchmark fails.
const ARRIVAL_TIMEOUT: Duration = Duration::from_secs(10);

/// Bytes of the paper's pushing policy (`[1024, 512, 256, 128, 64, 32]`, gSDE)
/// as the learner publishes it: the payload of the latency benchmarks.
pub fn paper_policy_bytes() -> Result<Vec<u8>> {
    let sac = Sac::new(SacSettings::pushing(&PAPER_NET_ARCH, 1))?;
    Ok(sac.policy_safetensors()?)
}

/// The median of `samples` (`None` when there are none).
fn median(mut samples: Vec<f64>) -> Option<f64> {
    samples.sort_by(f64::total_cmp);
    samples.get(samples.len() / 2).copied()
}

/// Median publish→received latency in microseconds of `bytes`-byte payloads over
/// `iters` publications, publisher and subscriber in this process on two
/// threads (the copy into shared memory and the subscriber's copy out
/// included), on a bus service named from this process and `tag`.
pub fn shm_latency_us(bytes: usize, iters: usize, tag: &str) -> Result<f64> {
    let service = service_name(&format!("bench-{}-{tag}", std::process::id()));
    let samples = shm_samples(&service, bytes, iters.max(1))?;
    median(samples).ok_or_else(|| Error::Check {
        bench: "shm latency",
        reason: "no publication arrived".into(),
    })
}

/// The timed publications of [`shm_latency_us`]: the subscriber thread acknowledges each version's arrival time.
fn shm_samples(service: &str, bytes: usize, iters: usize) -> Result<Vec<f64>> {
    let total = iters + WARMUP;
    let mut publisher = WeightsPublisher::open(service, bytes)?;
    let mut subscriber = WeightsSubscriber::open(service)?;
    let (sent_tx, sent_rx) = mpsc::channel::<(u64, Instant)>();
    let (ack_tx, ack_rx) = mpsc::channel::<Result<f64>>();
    let receiver = std::thread::spawn(move || {
        while let Ok((version, sent)) = sent_rx.recv() {
            let outcome = await_version(&mut subscriber, version, sent);
            let failed = outcome.is_err();
            if ack_tx.send(outcome).is_err() || failed {
                return;
            }
        }
    });
    let payload: Vec<u8> = (0..bytes).map(|i| (i % 251) as u8).collect();
    let mut us = Vec::with_capacity(iters);
    let mut result = Ok(());
    for i in 0..total {
        let version = i as u64 + 1;
        if sent_tx.send((version, Instant::now())).is_err() {
            break;
        }
        if let Err(e) = publisher.publish(version, &payload) {
            result = Err(e.into());
            break;
        }
        match ack_rx.recv() {
            Ok(Ok(latency)) if i >= WARMUP => us.push(latency),
            Ok(Ok(_)) => {}
            Ok(Err(e)) => {
                result = Err(e);
                break;
            }
            Err(_) => break,
        }
    }
    drop(sent_tx);
    let _ = receiver.join();
    result.map(|()| us)
}

/// Polls `subscriber` until `version` arrives: microseconds since `sent`.
fn await_version(subscriber: &mut WeightsSubscriber, version: u64, sent: Instant) -> Result<f64> {
    loop {
        match subscriber.try_latest()? {
            Some(p) if p.version == version => return Ok(sent.elapsed().as_secs_f64() * 1e6),
            _ if sent.elapsed() > ARRIVAL_TIMEOUT => {
                return Err(Error::Check {
                    bench: "shm latency",
                    reason: format!("version {version} not received within {ARRIVAL_TIMEOUT:?}"),
                });
            }
            _ => std::thread::yield_now(),
        }
    }
}

/// Median publish→received latency in milliseconds of `data` over the
/// `SubscribeWeights` stream of a real Learner service on loopback (the
/// publication hands the bytes to the stream; the client decodes the
/// message), over `iters` publications after the warm-up ones.
pub fn grpc_weights_latency_ms(data: &[u8], iters: usize) -> Result<f64> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|source| Error::Io {
            what: "the benchmark's tokio runtime",
            source,
        })?;
    let data = Bytes::copy_from_slice(data);
    let samples = rt.block_on(grpc_samples(data, iters.max(1)))?;
    median(samples).ok_or_else(|| Error::Check {
        bench: "grpc latency",
        reason: "no publication arrived".into(),
    })
}

/// A Learner service on loopback with nothing behind it but its publication slot.
fn bench_service(
    shared: std::sync::Arc<Shared>,
) -> pb::learner_server::LearnerServer<LearnerService> {
    let identity = Identity {
        instance: "bench".into(),
        config_digest: String::new(),
        device: "cpu".into(),
        batch_size: 0,
        shards: vec![],
        shm_service: None,
    };
    pb::learner_server::LearnerServer::new(LearnerService::new(
        shared,
        Default::default(),
        identity,
    ))
    .max_encoding_message_size(MAX_MESSAGE_BYTES)
}

/// The timed publications of [`grpc_weights_latency_ms`].
async fn grpc_samples(data: Bytes, iters: usize) -> Result<Vec<f64>> {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .map_err(|source| Error::Io {
            what: "127.0.0.1:0",
            source,
        })?;
    let addr = listener.local_addr().map_err(|source| Error::Io {
        what: "the listener's address",
        source,
    })?;
    let shared = Shared::new();
    let server = tokio::spawn(
        tonic::transport::Server::builder()
            .add_service(bench_service(shared.clone()))
            .serve_with_incoming(l2e_runtime::serve::incoming(listener)),
    );
    let channel =
        l2e_runtime::client::connect(&format!("http://{addr}"), &Default::default()).await?;
    let mut client = pb::learner_client::LearnerClient::new(channel)
        .max_decoding_message_size(MAX_MESSAGE_BYTES);
    let request = pb::SubscribeWeightsRequest {
        after_version: 0,
        agent: 0,
    };
    let mut stream = client.subscribe_weights(request).await?.into_inner();
    let mut ms = Vec::with_capacity(iters);
    for v in 1..=(iters + WARMUP) as u64 {
        let t = Instant::now();
        shared.publish_grpc(0, v, data.clone());
        loop {
            let w = stream.message().await?.ok_or_else(|| Error::Check {
                bench: "grpc latency",
                reason: "the weights stream ended".into(),
            })?;
            if w.version == v {
                break;
            }
        }
        if v > WARMUP as u64 {
            ms.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    server.abort();
    Ok(ms)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shm_latency_is_finite_and_positive() {
        let us = shm_latency_us(64 * 1024, 20, "test").unwrap();
        assert!(us.is_finite() && us > 0.0, "latency {us} µs");
    }

    #[test]
    fn grpc_latency_of_a_small_policy_is_finite_and_positive() {
        let ms = grpc_weights_latency_ms(&[7u8; 4096], 5).unwrap();
        assert!(ms.is_finite() && ms > 0.0, "latency {ms} ms");
    }

    #[test]
    fn the_paper_policy_is_a_policy_file_of_a_few_megabytes() {
        let bytes = paper_policy_bytes().unwrap();
        assert!(
            (2_000_000..5_000_000).contains(&bytes.len()),
            "{} bytes",
            bytes.len()
        );
    }

    /// `cargo test -p l2e-bench-learner --release shm_latency_report -- --ignored --nocapture`
    #[test]
    #[ignore = "timing report, run by hand"]
    fn shm_latency_report() {
        for bytes in [64 * 1024, 1 << 20, 3_500_000] {
            let us = shm_latency_us(bytes, 50, "report").unwrap();
            println!("shm latency {bytes} B: {us:.1} µs");
        }
    }
}
