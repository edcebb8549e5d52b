//! `l2e load`: K concurrent clients insert N synthetic episodes (random plans and trajectories of a scenario's shapes) into a shard.

use crate::error::{Error, Result};
use l2e_core::Scenario;
use l2e_core::config::RunConfig;
use l2e_proto::v1 as pb;
use l2e_proto::v1::replay_client::ReplayClient;
use l2e_runtime::client::{AuthChannel, ClientSecurity};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;
use tokio::sync::mpsc;
use tokio_stream::wrappers::ReceiverStream;
use tonic::transport::Channel;

/// What a load run achieved.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoadReport {
    /// Episodes acknowledged as stored or duplicate.
    pub acked: u64,
    /// Episodes rejected.
    pub rejected: u64,
    /// Acknowledged episodes per second of wall time.
    pub episodes_per_s: f64,
}

pub use l2e_runtime::serve::endpoint_url;

/// Connects a Replay client to `endpoint` (`host:port` or a URL).
pub async fn connect(endpoint: &str) -> Result<ReplayClient<Channel>> {
    let channel = l2e_runtime::client::connect(endpoint, &ClientSecurity::plain()).await?;
    Ok(ReplayClient::new(channel)
        .max_decoding_message_size(crate::MAX_MESSAGE_BYTES)
        .max_encoding_message_size(crate::MAX_MESSAGE_BYTES))
}

/// Connects a Replay client to `endpoint` with TLS and the token of `security`.
pub async fn connect_with(
    endpoint: &str,
    security: &ClientSecurity,
) -> Result<ReplayClient<AuthChannel>> {
    let channel = l2e_runtime::client::connect_authed(endpoint, security).await?;
    Ok(ReplayClient::new(channel)
        .max_decoding_message_size(crate::MAX_MESSAGE_BYTES)
        .max_encoding_message_size(crate::MAX_MESSAGE_BYTES))
}

/// The Status of the server at `endpoint` (for `l2e status`; the replay
/// detail is `status.detail = Some(Detail::Replay(..))`).
pub async fn fetch_status(endpoint: &str) -> Result<pb::Status> {
    fetch_status_with(endpoint, &ClientSecurity::plain()).await
}

/// [`fetch_status`] with TLS and the token of `security`.
pub async fn fetch_status_with(endpoint: &str, security: &ClientSecurity) -> Result<pb::Status> {
    let mut client = connect_with(endpoint, security).await?;
    Ok(client
        .status(pb::StatusRequest::default())
        .await?
        .into_inner())
}

/// A synthetic episode with the shapes `run` sets (scenario, plan length,
/// encoding, `env.episode_len` steps): plan and achieved goals uniform in
/// [-1.3, 1.3] (the relabelling benchmark's distribution), observations and
/// actions uniform in [-1, 1].
pub fn synthetic_episode(
    rng: &mut ChaCha8Rng,
    run: &RunConfig,
    actor_id: &str,
    sequence: u64,
) -> Result<pb::Episode> {
    let scenario = run.scenario();
    let (d, l, t) = (
        scenario.state_dim(),
        run.plan().length,
        run.env().episode_len,
    );
    let mut uniform =
        |n: usize, a: f32| -> Vec<f32> { (0..n).map(|_| rng.random_range(-a..a)).collect() };
    let states = uniform(l * d, 1.3);
    let keyframes: Vec<[f32; 2]> = uniform(2 * run.plan().keyframes, 1.0)
        .chunks(2)
        .map(|c| [c[0], c[1]])
        .collect();
    let plan =
        l2e_core::Plan::new(scenario, states.clone(), d)?.with_keyframes(keyframes.clone())?;
    let mut encoding = Vec::new();
    run.plan_encoder().encode(&plan, &mut encoding)?;
    let achieved = uniform(t * d, 1.3);
    let observations = uniform((t + 1) * scenario.obs_dim(), 1.0);
    let actions = uniform(t * scenario.action_dim(), 1.0);
    Ok(pb::Episode {
        actor_id: actor_id.to_owned(),
        sequence,
        scenario: pb::Scenario::from(scenario) as i32,
        plan: Some(pb::Plan {
            length: l as u32,
            dim: d as u32,
            states,
            encoding,
            keyframes: keyframes.iter().flatten().copied().collect(),
            id: None,
        }),
        steps: t as u32,
        obs_dim: scenario.obs_dim() as u32,
        observations,
        action_dim: scenario.action_dim() as u32,
        actions,
        goal_dim: d as u32,
        achieved_goals: achieved,
        weights_version: 0,
        episode_return: 0.0,
        success: false,
        env_steps: (sequence + 1) * t as u64,
        terminated: false,
        agent: 0,
    })
}

/// Inserts `episodes` synthetic episodes of `scenario`'s published shapes
/// over `actors` concurrent insert streams (actor ids `load-{seed}-{k}`) and
/// reports acks, rejections and episodes per second.
pub async fn run_load(
    endpoint: &str,
    episodes: usize,
    actors: usize,
    scenario: Scenario,
    seed: u64,
) -> Result<LoadReport> {
    run_load_with(
        endpoint,
        episodes,
        actors,
        &RunConfig::default_for(scenario),
        seed,
    )
    .await
}

/// [`run_load`] with the shapes of a given run configuration (use the shard's own).
pub async fn run_load_with(
    endpoint: &str,
    episodes: usize,
    actors: usize,
    run: &RunConfig,
    seed: u64,
) -> Result<LoadReport> {
    run_load_secured(
        endpoint,
        episodes,
        actors,
        run,
        seed,
        &ClientSecurity::plain(),
    )
    .await
}

/// [`run_load_with`] against a shard that wants TLS and a token.
pub async fn run_load_secured(
    endpoint: &str,
    episodes: usize,
    actors: usize,
    run: &RunConfig,
    seed: u64,
    security: &ClientSecurity,
) -> Result<LoadReport> {
    if actors == 0 {
        return Err(Error::invalid("actors", "must be at least 1"));
    }
    let client = connect_with(endpoint, security).await?;
    let started = Instant::now();
    let mut tasks = Vec::new();
    for k in 0..actors {
        let n = episodes / actors + usize::from(k < episodes % actors);
        let mut client = client.clone();
        let run = run.clone();
        tasks.push(tokio::spawn(async move {
            let (tx, rx) = mpsc::channel(16);
            let actor = format!("load-{seed}-{k}");
            let gen_actor = actor.clone();
            let generator = tokio::task::spawn_blocking(move || -> Result<()> {
                let mut rng = ChaCha8Rng::seed_from_u64(
                    seed.wrapping_mul(0x9E37_79B9).wrapping_add(k as u64),
                );
                for seq in 0..n as u64 {
                    let ep = synthetic_episode(&mut rng, &run, &gen_actor, seq)?;
                    if tx
                        .blocking_send(pb::InsertEpisodesRequest { episode: Some(ep) })
                        .is_err()
                    {
                        break;
                    }
                }
                Ok(())
            });
            let mut acks = client
                .insert_episodes(ReceiverStream::new(rx))
                .await?
                .into_inner();
            let (mut acked, mut rejected) = (0u64, 0u64);
            while let Some(ack) = acks.message().await? {
                match pb::InsertStatus::try_from(ack.status) {
                    Ok(pb::InsertStatus::Stored | pb::InsertStatus::Duplicate) => acked += 1,
                    _ => rejected += 1,
                }
            }
            generator
                .await
                .map_err(|e| Error::internal(e.to_string()))??;
            tracing::debug!(actor = %actor, acked, rejected, "load client done");
            Ok::<_, Error>((acked, rejected))
        }));
    }
    let (mut acked, mut rejected) = (0, 0);
    for t in tasks {
        let (a, r) = t.await.map_err(|e| Error::internal(e.to_string()))??;
        acked += a;
        rejected += r;
    }
    let secs = started.elapsed().as_secs_f64();
    Ok(LoadReport {
        acked,
        rejected,
        episodes_per_s: if secs > 0.0 { acked as f64 / secs } else { 0.0 },
    })
}
