//! The compute thread: takes batches from the prefetch queue, makes one SAC gradient step per batch, publishes weights every N steps (shared memory and the gRPC hub) and checkpoints every M steps and at the end.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use l2e_proto::v1 as pb;
use prost::bytes::Bytes;
use tokio::sync::{mpsc, watch};
use tracing::{error, info, warn};

use crate::batch::{Batch, BatchColumns};
use crate::sac::{Losses, Sac};
use crate::{Error, Result};

/// What the compute thread does besides gradient steps.
#[derive(Debug, Clone)]
pub struct TrainSettings {
    /// Publish the policy every this many gradient steps.
    pub publish_every: u64,
    /// Checkpoint every this many gradient steps (0: only at the end).
    pub checkpoint_every: u64,
    /// Where checkpoints go; none: no checkpoints.
    pub checkpoint_dir: Option<PathBuf>,
    /// Stop after this many gradient steps in all (a resumed run's included).
    pub max_steps: Option<u64>,
    /// The iceoryx2 weights service to publish on; none: gRPC only.
    pub shm_service: Option<String>,
}

/// Gradient steps per second over a sliding window.
#[derive(Debug, Default)]
pub struct RateMeter {
    window: VecDeque<(Instant, u64)>,
}

impl RateMeter {
    const WINDOW_S: f64 = 10.0;

    /// Records the step count now.
    pub fn record(&mut self, steps: u64) {
        let now = Instant::now();
        self.window.push_back((now, steps));
        while let Some(&(t, _)) = self.window.front() {
            if now.duration_since(t).as_secs_f64() > Self::WINDOW_S && self.window.len() > 2 {
                self.window.pop_front();
            } else {
                break;
            }
        }
    }

    /// Steps per second over the window (0 with fewer than two records).
    pub fn rate(&self) -> f64 {
        match (self.window.front(), self.window.back()) {
            (Some(&(t0, s0)), Some(&(t1, s1))) if t1 > t0 => {
                (s1 - s0) as f64 / t1.duration_since(t0).as_secs_f64()
            }
            _ => 0.0,
        }
    }
}

/// The learner's state as the status reports it.
#[derive(Debug, Default)]
pub struct TrainStats {
    /// Gradient steps (a resumed run's included).
    pub steps: u64,
    /// Latest step's scalars.
    pub losses: Option<Losses>,
    /// Current entropy coefficient.
    pub ent_coef: f64,
    /// Version of the latest publication.
    pub weight_version: u64,
    /// Publications since start.
    pub publications: u64,
    /// Batches dropped because their columns did not fit the networks.
    pub bad_batches: u64,
    /// Checkpoints written since start.
    pub checkpoints: u64,
    /// Step of the latest checkpoint.
    pub checkpoint_step: u64,
    /// Microseconds the latest publication took (encode and both transports).
    pub publish_us: f64,
    /// Steps per second.
    pub rate: RateMeter,
}

/// State shared between the compute thread and the gRPC service.
#[derive(Debug)]
pub struct Shared {
    /// Counters and scalars.
    pub stats: Mutex<TrainStats>,
    /// The latest published weights, for SubscribeWeights and GetLatestWeights.
    pub weights: watch::Sender<Option<pb::Weights>>,
    /// Turns true when the learner drains (ends the weight streams).
    pub stopping: watch::Sender<bool>,
    /// Turns true once the compute thread is ready: its publishers are open
    /// and a resumed learner's weights are published.
    pub ready: watch::Sender<bool>,
}

impl Shared {
    /// Empty shared state.
    pub fn new() -> Arc<Shared> {
        Arc::new(Shared {
            stats: Mutex::new(TrainStats::default()),
            weights: watch::channel(None).0,
            stopping: watch::channel(false).0,
            ready: watch::channel(false).0,
        })
    }

    /// Publishes weights to gRPC subscribers.
    pub fn publish_grpc(&self, version: u64, data: Bytes) {
        self.weights.send_replace(Some(pb::Weights {
            version,
            format: "safetensors".to_owned(),
            data,
        }));
    }
}

struct Publisher {
    shm: Option<(l2e_core::weights_bus::WeightsPublisher, String)>,
}

impl Publisher {
    fn open(service: Option<&str>, bytes: usize) -> Result<Publisher> {
        let shm = service
            .map(|s| {
                l2e_core::weights_bus::WeightsPublisher::open(s, bytes)
                    .map(|p| (p, s.to_owned()))
                    .map_err(|e| Error::Publish {
                        transport: "shm",
                        reason: format!("service {s}: {e}"),
                    })
            })
            .transpose()?;
        Ok(Publisher { shm })
    }

    fn publish(&mut self, shared: &Shared, version: u64, data: Vec<u8>) -> Result<()> {
        if let Some((p, service)) = &mut self.shm {
            p.publish(version, &data).map_err(|e| Error::Publish {
                transport: "shm",
                reason: format!("service {service}: {e}"),
            })?;
        }
        shared.publish_grpc(version, Bytes::from(data));
        Ok(())
    }
}

fn publish(sac: &Sac, publisher: &mut Publisher, shared: &Shared) -> Result<()> {
    let t = Instant::now();
    let version = sac.steps();
    let data = sac.policy_safetensors()?;
    let bytes = data.len();
    // Status shows the version before any subscriber can see it, so a client
    // that has received version v never reads an older weight_version.
    shared.stats.lock().expect("stats lock").weight_version = version;
    publisher.publish(shared, version, data)?;
    let us = t.elapsed().as_secs_f64() * 1e6;
    let mut s = shared.stats.lock().expect("stats lock");
    s.publications += 1;
    s.publish_us = us;
    drop(s);
    tracing::debug!(version, bytes, us, "weights published");
    Ok(())
}

fn checkpoint(sac: &Sac, settings: &TrainSettings, shared: &Shared) -> Result<()> {
    let Some(dir) = &settings.checkpoint_dir else {
        return Ok(());
    };
    let path = sac.save_checkpoint(dir)?;
    let mut s = shared.stats.lock().expect("stats lock");
    s.checkpoints += 1;
    s.checkpoint_step = sac.steps();
    drop(s);
    info!(step = sac.steps(), path = %path.display(), "checkpoint written");
    Ok(())
}

/// Runs until the queue ends (the pipeline stopped) or `max_steps` is
/// reached; then publishes and checkpoints a last time. Returns the learner.
pub fn train_loop(
    mut sac: Sac,
    mut rx: mpsc::Receiver<pb::SampleBatch>,
    settings: TrainSettings,
    shared: Arc<Shared>,
) -> Result<Sac> {
    if settings.publish_every == 0 {
        return Err(Error::Invalid {
            name: "sac.publish_every",
            reason: "must be at least 1".into(),
        });
    }
    let size_hint = sac.policy_safetensors()?.len();
    let mut publisher = Publisher::open(settings.shm_service.as_deref(), size_hint)?;
    let device = sac.settings().device;
    let (want_obs, want_action) = (sac.settings().input_dim, sac.settings().action_dim);
    {
        let mut s = shared.stats.lock().expect("stats lock");
        s.steps = sac.steps();
        s.ent_coef = sac.ent_coef();
    }
    if sac.steps() > 0 {
        // a resumed learner serves its weights at once
        publish(&sac, &mut publisher, &shared)?;
    }
    shared.ready.send_replace(true);
    let mut published_at = sac.steps();
    let mut checkpointed_at = sac.steps();
    let reached = |steps: u64| settings.max_steps.is_some_and(|m| steps >= m);
    while !reached(sac.steps()) {
        let Some(b) = rx.blocking_recv() else { break };
        let columns = BatchColumns {
            batch_size: b.batch_size as usize,
            obs_dim: b.obs_dim as usize,
            action_dim: b.action_dim as usize,
            obs: &b.obs,
            action: &b.action,
            reward: &b.reward,
            next_obs: &b.next_obs,
            done: &b.done,
        };
        let fits = columns.obs_dim == want_obs && columns.action_dim == want_action;
        let batch = if fits {
            Batch::from_columns(&columns, device)
        } else {
            Err(Error::BatchShape {
                obs_dim: columns.obs_dim,
                action_dim: columns.action_dim,
                want_obs,
                want_action,
            })
        };
        let batch = match batch {
            Ok(batch) => batch,
            Err(e) => {
                warn!(shard = b.shard_id, batch = b.batch_index, error = %e, "batch dropped");
                shared.stats.lock().expect("stats lock").bad_batches += 1;
                continue;
            }
        };
        let losses = sac.update(&batch)?;
        let steps = sac.steps();
        {
            let mut s = shared.stats.lock().expect("stats lock");
            s.steps = steps;
            s.losses = Some(losses);
            s.ent_coef = sac.ent_coef();
            s.rate.record(steps);
        }
        if steps - published_at >= settings.publish_every {
            publish(&sac, &mut publisher, &shared)?;
            published_at = steps;
        }
        if settings.checkpoint_every > 0 && steps - checkpointed_at >= settings.checkpoint_every {
            checkpoint(&sac, &settings, &shared)?;
            checkpointed_at = steps;
        }
        if steps.is_multiple_of(1000) {
            info!(
                step = steps,
                critic_loss = losses.critic,
                actor_loss = losses.actor,
                ent_coef = losses.ent_coef,
                "training"
            );
        }
    }
    if sac.steps() > published_at {
        publish(&sac, &mut publisher, &shared)?;
    }
    // the last checkpoint (nothing without a checkpoint directory)
    if let Err(e) = checkpoint(&sac, &settings, &shared) {
        error!(error = %e, "final checkpoint failed");
        return Err(e);
    }
    info!(step = sac.steps(), "training stopped");
    Ok(sac)
}

#[cfg(test)]
mod tests {
    use super::RateMeter;

    #[test]
    fn rate_meter_reports_steps_per_second() {
        let mut m = RateMeter::default();
        assert_eq!(m.rate(), 0.0);
        m.record(0);
        std::thread::sleep(std::time::Duration::from_millis(50));
        m.record(100);
        let r = m.rate();
        assert!(r > 100.0 && r < 2100.0, "{r}");
    }
}
