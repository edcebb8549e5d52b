//! The `l2e.v1.Replay` gRPC service: ordered acked insert streams, paced sample streams and Status.

use crate::error::Error;
use crate::shard::{Outcome, Shard};
use crate::store::Batch;
use crate::workers::Workers;
use l2e_proto::v1 as pb;
use l2e_proto::v1::replay_server::Replay;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;
use std::time::Instant;
use tokio::sync::{mpsc, oneshot};
use tokio_stream::wrappers::ReceiverStream;
use tonic::{Request, Response, Status, Streaming};
use tracing::{debug, instrument, warn};

/// Episodes of one insert stream in flight at once (relabelling or committing).
pub const INSERT_IN_FLIGHT: usize = 8;
/// Batches a sample stream prepares ahead of the client.
pub const SAMPLE_PREFETCH: usize = 4;
/// Largest batch a Sample request may ask for.
pub const MAX_BATCH: u32 = 1 << 16;

/// The Replay service of one shard.
#[derive(Debug, Clone)]
pub struct ReplayService {
    shard: Arc<Shard>,
    workers: Arc<Workers>,
    started: Instant,
}

type AckResult = Result<pb::InsertAck, Status>;

impl ReplayService {
    /// Serves `shard`, relabelling on `workers`.
    pub fn new(shard: Arc<Shard>, workers: Arc<Workers>) -> Self {
        ReplayService {
            shard,
            workers,
            started: Instant::now(),
        }
    }

    /// The shard.
    pub fn shard(&self) -> &Arc<Shard> {
        &self.shard
    }

    fn ack(
        shard: &Shard,
        actor_id: String,
        sequence: u64,
        r: crate::Result<crate::InsertResult>,
    ) -> AckResult {
        let r = r.map_err(Status::from)?;
        let (status, error) = match r.outcome {
            Outcome::Stored(_) => (pb::InsertStatus::Stored, String::new()),
            Outcome::Duplicate => (pb::InsertStatus::Duplicate, String::new()),
            Outcome::Rejected(e) => (pb::InsertStatus::Rejected, e.ack_message()),
        };
        Ok(pb::InsertAck {
            actor_id,
            sequence,
            status: status as i32,
            error,
            stored_episodes: r.stored_episodes,
            stored_transitions: r.stored_transitions,
            shard_id: shard.config().shard_id,
        })
    }

    /// Submits one episode after the rate limiter lets it go; the receiver yields its ack.
    async fn submit(&self, ep: pb::Episode) -> oneshot::Receiver<AckResult> {
        let shard = self.shard.clone();
        let steps = u64::from(ep.steps);
        shard.note_received(&ep.actor_id, ep.sequence);
        shard.stats.limiter.acquire_insert(steps).await;
        shard.stats.queue_depth.fetch_add(1, Relaxed);
        self.workers.submit(move || {
            shard.stats.queue_depth.fetch_sub(1, Relaxed);
            let (actor, seq) = (ep.actor_id.clone(), ep.sequence);
            let r = shard.insert_blocking(ep);
            if !matches!(r, Ok(crate::InsertResult { outcome: Outcome::Stored(_), .. })) {
                shard.stats.limiter.refund_insert(steps);
            }
            if let Err(e) = &r {
                warn!(shard = shard.config().shard_id, actor = %actor, sequence = seq, error = %e, "insert failed");
            }
            Self::ack(&shard, actor, seq, r)
        })
    }
}

fn ready(ack: AckResult) -> oneshot::Receiver<AckResult> {
    let (tx, rx) = oneshot::channel();
    let _ = tx.send(ack);
    rx
}

#[tonic::async_trait]
impl Replay for ReplayService {
    type InsertEpisodesStream = ReceiverStream<AckResult>;
    type SampleStream = ReceiverStream<Result<pb::SampleBatch, Status>>;

    /// Acknowledges every episode in order, each once it is stored (and
    /// logged), a duplicate, or rejected; a bad episode gets a REJECTED ack
    /// naming the field and the stream goes on.
    #[instrument(skip_all, fields(shard = self.shard.config().shard_id))]
    async fn insert_episodes(
        &self,
        request: Request<Streaming<pb::InsertEpisodesRequest>>,
    ) -> Result<Response<Self::InsertEpisodesStream>, Status> {
        let mut input = request.into_inner();
        let (ack_tx, ack_rx) = mpsc::channel::<AckResult>(INSERT_IN_FLIGHT);
        let (job_tx, mut job_rx) = mpsc::channel::<oneshot::Receiver<AckResult>>(INSERT_IN_FLIGHT);
        let this = self.clone();
        tokio::spawn(async move {
            loop {
                let msg = match input.message().await {
                    Ok(Some(m)) => m,
                    Ok(None) => break,
                    Err(status) => {
                        debug!(error = %status, "insert stream ended by the client");
                        break;
                    }
                };
                let rx = match msg.episode {
                    Some(ep) => this.submit(ep).await,
                    None => {
                        this.shard.stats.reject(&Error::invalid(
                            "InsertEpisodesRequest.episode",
                            "is missing",
                        ));
                        ready(Self::ack(
                            &this.shard,
                            String::new(),
                            0,
                            Ok(crate::InsertResult {
                                outcome: Outcome::Rejected(Error::invalid(
                                    "InsertEpisodesRequest.episode",
                                    "is missing",
                                )),
                                stored_episodes: this.shard.stats.stored_episodes(),
                                stored_transitions: this.shard.stats.stored_real(),
                            }),
                        ))
                    }
                };
                if job_tx.send(rx).await.is_err() {
                    break;
                }
            }
        });
        tokio::spawn(async move {
            while let Some(rx) = job_rx.recv().await {
                let ack = rx.await.unwrap_or_else(|_| {
                    Err(Status::internal("relabelling worker dropped the episode"))
                });
                let failed = ack.is_err();
                if ack_tx.send(ack).await.is_err() || failed {
                    break;
                }
            }
        });
        Ok(Response::new(ReceiverStream::new(ack_rx)))
    }

    /// Streams batches drawn uniformly over all stored transitions, once the
    /// shard stores `max(min_size, replay.min_size)` real transitions, paced
    /// by the rate limiter.
    #[instrument(skip_all, fields(shard = self.shard.config().shard_id, batch_size, seed))]
    async fn sample(
        &self,
        request: Request<pb::SampleRequest>,
    ) -> Result<Response<Self::SampleStream>, Status> {
        let req = request.into_inner();
        let rows = if req.batch_size == 0 {
            self.shard.config().run.replay().batch_size as u32
        } else {
            req.batch_size
        };
        if rows > MAX_BATCH {
            return Err(Error::invalid(
                "SampleRequest.batch_size",
                format!("{rows} exceeds the limit of {MAX_BATCH}"),
            )
            .into());
        }
        tracing::Span::current().record("batch_size", rows);
        tracing::Span::current().record("seed", req.seed);
        let shard = self.shard.clone();
        let (tx, rx) = mpsc::channel(SAMPLE_PREFETCH);
        tokio::spawn(async move {
            let mut rng =
                ChaCha8Rng::seed_from_u64(req.seed ^ (u64::from(shard.config().shard_id) << 56));
            let mut buf = Batch::default();
            let mut index = 0u64;
            while req.num_batches == 0 || index < req.num_batches {
                let s = shard.clone();
                tokio::select! {
                    _ = tx.closed() => break,
                    _ = shard.stats.limiter.acquire_sample(u64::from(rows), req.min_size, move || s.stored_real()) => {}
                }
                let s = shard.clone();
                let job = tokio::task::spawn_blocking(move || {
                    let r = s.sample_blocking(&mut rng, rows as usize, &mut buf, false);
                    (rng, buf, r)
                });
                let (r2, b2, result) = match job.await {
                    Ok(v) => v,
                    Err(e) => {
                        let _ = tx
                            .send(Err(Status::internal(format!("sampler failed: {e}"))))
                            .await;
                        break;
                    }
                };
                rng = r2;
                buf = b2;
                if let Err(e) = result {
                    let _ = tx.send(Err(e.into())).await;
                    break;
                }
                let batch = pb::SampleBatch {
                    batch_size: rows,
                    obs_dim: buf.obs_dim as u32,
                    action_dim: buf.action_dim as u32,
                    obs: std::mem::take(&mut buf.obs).into(),
                    action: std::mem::take(&mut buf.action).into(),
                    reward: std::mem::take(&mut buf.reward).into(),
                    next_obs: std::mem::take(&mut buf.next_obs).into(),
                    done: std::mem::take(&mut buf.done).into(),
                    shard_id: shard.config().shard_id,
                    batch_index: index,
                    relabelled: buf.relabelled as u32,
                };
                if tx.send(Ok(batch)).await.is_err() {
                    break;
                }
                index += 1;
            }
        });
        Ok(Response::new(ReceiverStream::new(rx)))
    }

    #[instrument(skip_all, fields(shard = self.shard.config().shard_id))]
    async fn status(
        &self,
        _request: Request<pb::StatusRequest>,
    ) -> Result<Response<pb::Status>, Status> {
        let shard = self.shard.clone();
        let uptime = self.started.elapsed().as_secs_f64();
        let status = tokio::task::spawn_blocking(move || shard.status(uptime))
            .await
            .map_err(|e| Status::internal(e.to_string()))?;
        Ok(Response::new(status))
    }
}
