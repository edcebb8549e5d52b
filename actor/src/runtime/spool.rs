//! The bounded episode spool and the sender that streams it to the actor's shard: resent on reconnect, released only by an acknowledgement.
//!
//! The rollout thread [`Spool::push`]es every finished episode; when the spool
//! holds `capacity` unacknowledged episodes the push blocks, so the actor stops
//! stepping until the shard catches up or comes back. [`run_sender`] keeps one
//! `InsertEpisodes` stream open to the shard and sends every spooled episode
//! in sequence order; an episode leaves the spool only when its ack arrives:
//! STORED or DUPLICATE (a resend of an episode the shard already has), or
//! REJECTED, which is logged as an error and counted (the shard would reject
//! it again). When the stream breaks, the sender reconnects with exponential
//! backoff and sends again every episode still in the spool; the shard's
//! idempotency keys (actor id, sequence) make the resends harmless.
//! Broken connections are noticed by the transport (reset, or HTTP/2
//! keepalive pings unanswered), not by an ack deadline: a shard's rate
//! limiter may legitimately hold an insert for a long time.

use crate::error::{Error, Result};
use crate::runtime::status::Counters;
use crate::runtime::stop::Stop;
use l2e_proto::v1 as pb;
use l2e_proto::v1::replay_client::ReplayClient;
use l2e_runtime::client::backoff::Backoff;
use l2e_runtime::client::{self, ClientSecurity};
use std::collections::VecDeque;
use std::sync::atomic::Ordering::Relaxed;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{Notify, mpsc};
use tokio_stream::wrappers::ReceiverStream;
use tracing::{debug, error, info, warn};

/// Episodes sent on a stream ahead of their acknowledgements (HTTP/2 flow control bounds it too).
const IN_FLIGHT: usize = 64;
pub use l2e_runtime::serve::MAX_MESSAGE_BYTES;

struct Entry {
    sequence: u64,
    episode: Arc<pb::Episode>,
    since: Instant,
    sent: bool,
}

struct Inner {
    /// Unacknowledged episodes in sequence order.
    queue: VecDeque<Entry>,
    /// Index in `queue` of the first episode not sent on the current stream.
    unsent: usize,
    /// No more episodes will be pushed.
    closed: bool,
}

/// Finished episodes waiting for their acknowledgement, at most `capacity`.
pub struct Spool {
    inner: Mutex<Inner>,
    not_full: Condvar,
    work: Notify,
    capacity: usize,
    counters: Arc<Counters>,
    backpressure: Mutex<Backpressure>,
}

/// How often pauses for a full spool are summarised in the log at most. A
/// pause is normal backpressure (the rate limiter holds inserts while the
/// learner catches up), so it is counted (`spool_full_waits`,
/// `spool_wait_s`) and logged per event only at DEBUG.
pub const BACKPRESSURE_LOG_EVERY: Duration = Duration::from_secs(60);

/// Pauses since the last summary line.
#[derive(Debug)]
pub struct Backpressure {
    since: Instant,
    pauses: u64,
    paused_s: f64,
}

/// One summary line's numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BackpressureSummary {
    /// Pauses since the last summary.
    pub pauses: u64,
    /// Seconds paused in all.
    pub paused_s: f64,
    /// Seconds the summary covers.
    pub over_s: f64,
}

impl Backpressure {
    /// Nothing counted yet, as of `now`.
    pub fn new(now: Instant) -> Self {
        Backpressure {
            since: now,
            pauses: 0,
            paused_s: 0.0,
        }
    }

    /// Counts a pause of `waited` seconds; a summary when [`BACKPRESSURE_LOG_EVERY`] has passed.
    pub fn note(&mut self, waited: f64, now: Instant) -> Option<BackpressureSummary> {
        self.pauses += 1;
        self.paused_s += waited;
        let over = now.saturating_duration_since(self.since);
        if over < BACKPRESSURE_LOG_EVERY {
            return None;
        }
        let s = BackpressureSummary {
            pauses: self.pauses,
            paused_s: self.paused_s,
            over_s: over.as_secs_f64(),
        };
        *self = Backpressure::new(now);
        Some(s)
    }
}

impl std::fmt::Debug for Spool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Spool")
            .field("capacity", &self.capacity)
            .field("depth", &self.depth())
            .finish_non_exhaustive()
    }
}

impl Spool {
    /// An empty spool of `capacity` episodes (at least 1).
    pub fn new(capacity: usize, counters: Arc<Counters>) -> Self {
        Spool {
            inner: Mutex::new(Inner {
                queue: VecDeque::new(),
                unsent: 0,
                closed: false,
            }),
            not_full: Condvar::new(),
            work: Notify::new(),
            capacity: capacity.max(1),
            counters,
            // the first pause is summarised at once, later ones every BACKPRESSURE_LOG_EVERY
            backpressure: Mutex::new(Backpressure::new(
                Instant::now()
                    .checked_sub(BACKPRESSURE_LOG_EVERY)
                    .unwrap_or_else(Instant::now),
            )),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().expect("spool lock")
    }

    /// Episodes waiting now.
    pub fn depth(&self) -> usize {
        self.lock().queue.len()
    }

    /// Adds an episode, blocking (this is the rollout thread, never a tokio
    /// worker) while the spool is full. Returns the time it waited, or `None`
    /// when `stop` was raised before there was room (the episode is not spooled).
    pub fn push(&self, episode: pb::Episode, stop: &Stop) -> Option<Duration> {
        let t0 = Instant::now();
        let mut inner = self.lock();
        let mut paused = false;
        while inner.queue.len() >= self.capacity {
            if stop.is_raised() {
                return None;
            }
            paused = true;
            inner = self
                .not_full
                .wait_timeout(inner, Duration::from_millis(50))
                .expect("spool lock")
                .0;
        }
        if paused {
            let waited = t0.elapsed().as_secs_f64();
            self.counters.spool_full_waits.fetch_add(1, Relaxed);
            debug!(
                capacity = self.capacity,
                waited_s = waited,
                "spool was full: stepping paused"
            );
            let now = Instant::now();
            if let Some(s) = self
                .backpressure
                .lock()
                .expect("spool lock")
                .note(waited, now)
            {
                info!(
                    pauses = s.pauses,
                    paused_s = s.paused_s,
                    over_s = s.over_s,
                    "backpressure: stepping paused while the shard held inserts (its rate limiter waits for the learner)"
                );
            }
        }
        inner.queue.push_back(Entry {
            sequence: episode.sequence,
            episode: Arc::new(episode),
            since: Instant::now(),
            sent: false,
        });
        self.counters
            .spool_depth
            .store(inner.queue.len() as u64, Relaxed);
        drop(inner);
        self.work.notify_one();
        Some(t0.elapsed())
    }

    /// No more episodes come; the sender ends once the spool is empty.
    pub fn close(&self) {
        self.lock().closed = true;
        self.work.notify_one();
    }

    /// Closed and empty: every episode was acknowledged.
    fn finished(&self) -> bool {
        let inner = self.lock();
        inner.closed && inner.queue.is_empty()
    }

    /// A new stream begins: every spooled episode is to be sent again.
    fn rewind(&self) {
        let mut inner = self.lock();
        let resent = inner.queue.iter().filter(|e| e.sent).count() as u64;
        self.counters.episodes_resent.fetch_add(resent, Relaxed);
        inner.unsent = 0;
    }

    fn has_unsent(&self) -> bool {
        let inner = self.lock();
        inner.unsent < inner.queue.len()
    }

    /// The next episode to send on this stream, marked sent.
    fn next_unsent(&self) -> Option<Arc<pb::Episode>> {
        let mut inner = self.lock();
        let i = inner.unsent;
        let entry = inner.queue.get_mut(i)?;
        entry.sent = true;
        let ep = entry.episode.clone();
        inner.unsent += 1;
        Some(ep)
    }

    /// Releases the acknowledged episode.
    fn ack(&self, ack: &pb::InsertAck) {
        let status =
            pb::InsertStatus::try_from(ack.status).unwrap_or(pb::InsertStatus::Unspecified);
        let mut inner = self.lock();
        let Some(i) = inner.queue.iter().position(|e| e.sequence == ack.sequence) else {
            debug!(
                sequence = ack.sequence,
                "ack for an episode no longer spooled"
            );
            return;
        };
        let entry = inner.queue.remove(i).expect("index found");
        if i < inner.unsent {
            inner.unsent -= 1;
        }
        let depth = inner.queue.len();
        drop(inner);
        let c = &self.counters;
        c.spool_depth.store(depth as u64, Relaxed);
        c.ack_latency_s.add(entry.since.elapsed().as_secs_f64());
        match status {
            pb::InsertStatus::Stored => {
                c.episodes_stored.fetch_add(1, Relaxed);
            }
            pb::InsertStatus::Duplicate => {
                c.episodes_duplicate.fetch_add(1, Relaxed);
                debug!(sequence = ack.sequence, "episode was already stored");
            }
            pb::InsertStatus::Rejected | pb::InsertStatus::Unspecified => {
                c.episodes_rejected.fetch_add(1, Relaxed);
                error!(
                    actor = %ack.actor_id,
                    sequence = ack.sequence,
                    shard = ack.shard_id,
                    status = ?status,
                    error = %ack.error,
                    "episode REJECTED by the shard; it is not retried"
                );
            }
        }
        self.not_full.notify_all();
    }
}

/// The channel type of every client of the actor: the token (when one is
/// configured) is added to each call.
pub type Chan = l2e_runtime::client::AuthChannel;

/// A channel to `endpoint` with the TLS and token of `security`, connecting
/// within `timeout` (at most the client's default deadline), TCP_NODELAY and
/// HTTP/2 keep-alive ([`l2e_runtime::client::Settings`]).
pub async fn connect_channel(
    endpoint: &str,
    timeout: Duration,
    security: &ClientSecurity,
) -> Result<Chan> {
    let settings = client::Settings::connecting_within(timeout);
    client::connect_authed_with(endpoint, security, &settings)
        .await
        .map_err(|e| Error::Transport {
            endpoint: endpoint.to_owned(),
            message: e.to_string(),
        })
}

/// A channel balanced over every address `endpoint` resolves to (replicas
/// behind a headless Service; see [`l2e_runtime::client::balance`]), each with
/// [`settings`] and the TLS and token of `security`. Fails only when the
/// name resolves to nothing; connections are made on first use.
pub async fn balanced_channel(
    endpoint: &str,
    timeout: Duration,
    resolver: l2e_runtime::client::balance::Resolver,
    security: &ClientSecurity,
) -> Result<Chan> {
    let channel = l2e_runtime::client::balance::balanced_channel(
        endpoint,
        security,
        resolver,
        l2e_runtime::client::balance::REFRESH,
        move |e| client::Settings::connecting_within(timeout).apply(e),
    )
    .await
    .map_err(|e| Error::Transport {
        endpoint: endpoint.to_owned(),
        message: e.to_string(),
    })?;
    Ok(security.wrap(channel))
}

/// Streams the spool to the shard at `endpoint` until it is closed and empty
/// (or the task is dropped). Connection failures are retried forever with backoff.
pub async fn run_sender(
    spool: Arc<Spool>,
    endpoint: String,
    shard: usize,
    timeout: Duration,
    jitter_seed: u64,
    security: ClientSecurity,
) {
    let mut backoff = Backoff::actor(jitter_seed);
    let mut failures = 0u64;
    let target = Target {
        endpoint: &endpoint,
        shard,
        timeout,
        security: &security,
    };
    while !spool.finished() {
        let Some((tx, acks)) = target.open(&mut failures, &mut backoff).await else {
            continue;
        };
        spool.counters.insert_streams.fetch_add(1, Relaxed);
        if failures > 0 {
            info!(shard, endpoint = %endpoint, depth = spool.depth(), "shard reachable again; resending the spool");
        }
        spool.rewind();
        let end = pump(&spool, tx, acks).await;
        let Some(reason) = end.broken else {
            return;
        };
        failures += 1;
        warn!(shard, endpoint = %endpoint, error = %reason, depth = spool.depth(), "insert stream broken; reconnecting");
        if end.acked {
            backoff.reset();
        }
        backoff.wait().await;
    }
}

/// The shard a sender streams to.
struct Target<'a> {
    endpoint: &'a str,
    shard: usize,
    timeout: Duration,
    security: &'a ClientSecurity,
}

/// An open insert stream: its requests' sender and the acks.
type InsertStream = (
    mpsc::Sender<pb::InsertEpisodesRequest>,
    tonic::Streaming<pb::InsertAck>,
);

impl Target<'_> {
    /// Connects and opens the insert stream; `None` after a failure (logged,
    /// waited out with `backoff` where the shard answered or was unreachable).
    async fn open(&self, failures: &mut u64, backoff: &mut Backoff) -> Option<InsertStream> {
        let shard = self.shard;
        let channel = match connect_channel(self.endpoint, self.timeout, self.security).await {
            Ok(c) => c,
            Err(e) => {
                *failures += 1;
                if *failures == 1 || failures.is_multiple_of(20) {
                    warn!(shard, endpoint = %self.endpoint, error = %e, failures = *failures, "shard unreachable; episodes wait in the spool");
                }
                backoff.wait().await;
                return None;
            }
        };
        let mut client = ReplayClient::new(channel)
            .max_decoding_message_size(MAX_MESSAGE_BYTES)
            .max_encoding_message_size(MAX_MESSAGE_BYTES);
        let (tx, rx) = mpsc::channel::<pb::InsertEpisodesRequest>(IN_FLIGHT);
        let opened = tokio::time::timeout(
            self.timeout,
            client.insert_episodes(ReceiverStream::new(rx)),
        )
        .await;
        match opened {
            Ok(Ok(r)) => Some((tx, r.into_inner())),
            Ok(Err(status)) => {
                warn!(shard, error = %status, "opening the insert stream failed");
                backoff.wait().await;
                None
            }
            Err(_) => {
                warn!(shard, "opening the insert stream timed out");
                None
            }
        }
    }
}

/// How an insert stream ended.
struct StreamEnd {
    /// Why it broke; `None` when the spool finished.
    broken: Option<String>,
    /// Whether the shard acknowledged anything on it.
    acked: bool,
}

/// Sends the spool's unsent episodes and applies the acks until the spool
/// finishes or the stream breaks (the request stream closes on return).
async fn pump(
    spool: &Spool,
    tx: mpsc::Sender<pb::InsertEpisodesRequest>,
    mut acks: tonic::Streaming<pb::InsertAck>,
) -> StreamEnd {
    let mut acked = false;
    let broken = loop {
        if spool.finished() {
            break None;
        }
        let unsent = spool.has_unsent();
        tokio::select! {
            biased;
            msg = acks.message() => match msg {
                Ok(Some(ack)) => {
                    acked = true;
                    spool.ack(&ack);
                }
                Ok(None) => break Some("the shard ended the stream".to_owned()),
                Err(status) => break Some(status.to_string()),
            },
            permit = tx.reserve(), if unsent => match permit {
                Ok(permit) => {
                    if let Some(ep) = spool.next_unsent() {
                        permit.send(pb::InsertEpisodesRequest { episode: Some((*ep).clone()) });
                    }
                }
                Err(_) => break Some("the request stream closed".to_owned()),
            },
            () = spool.work.notified(), if !unsent => {}
        }
    };
    StreamEnd { broken, acked }
}

#[cfg(test)]
mod tests {
    #[test]
    fn backpressure_is_summarised_once_per_interval_not_per_pause() {
        let t0 = Instant::now();
        let mut b = Backpressure::new(t0);
        // a thousand pauses within the interval: not one line
        for k in 0..1000u32 {
            let at = t0 + BACKPRESSURE_LOG_EVERY * k / 1001;
            assert_eq!(b.note(0.01, at), None, "pause {k}");
        }
        let s = b
            .note(0.5, t0 + BACKPRESSURE_LOG_EVERY)
            .expect("one line when the interval is over");
        assert_eq!(s.pauses, 1001);
        assert!((s.paused_s - 10.5).abs() < 1e-9, "{s:?}");
        assert!((s.over_s - BACKPRESSURE_LOG_EVERY.as_secs_f64()).abs() < 1e-9);
        // and the count starts again
        assert_eq!(b.note(0.1, t0 + BACKPRESSURE_LOG_EVERY * 3 / 2), None);
    }

    use super::*;

    fn episode(sequence: u64) -> pb::Episode {
        pb::Episode {
            actor_id: "a".into(),
            sequence,
            ..Default::default()
        }
    }

    fn ack(sequence: u64, status: pb::InsertStatus) -> pb::InsertAck {
        pb::InsertAck {
            actor_id: "a".into(),
            sequence,
            status: status as i32,
            ..Default::default()
        }
    }

    #[test]
    fn episodes_leave_only_when_acked_and_are_resent_after_a_rewind() {
        let c = Arc::new(Counters::default());
        let spool = Spool::new(3, c.clone());
        let stop = Stop::new();
        for s in 0..3 {
            spool.push(episode(s), &stop).unwrap();
        }
        assert_eq!(c.spool_depth.load(Relaxed), 3);
        assert_eq!(spool.next_unsent().unwrap().sequence, 0);
        assert_eq!(spool.next_unsent().unwrap().sequence, 1);
        spool.ack(&ack(0, pb::InsertStatus::Stored));
        assert_eq!(spool.depth(), 2);
        // The stream broke: 1 was sent and is sent again, 2 was never sent.
        spool.rewind();
        assert_eq!(c.episodes_resent.load(Relaxed), 1);
        assert_eq!(spool.next_unsent().unwrap().sequence, 1);
        spool.ack(&ack(1, pb::InsertStatus::Duplicate));
        assert_eq!(spool.next_unsent().unwrap().sequence, 2);
        assert!(spool.next_unsent().is_none());
        spool.ack(&ack(2, pb::InsertStatus::Rejected));
        assert_eq!(spool.depth(), 0);
        assert_eq!(
            (
                c.episodes_stored.load(Relaxed),
                c.episodes_duplicate.load(Relaxed),
                c.episodes_rejected.load(Relaxed)
            ),
            (1, 1, 1)
        );
        spool.close();
        assert!(spool.finished());
    }

    #[test]
    fn a_full_spool_blocks_until_stopped() {
        let spool = Spool::new(1, Arc::new(Counters::default()));
        let stop = Stop::new();
        spool.push(episode(0), &stop).unwrap();
        let s2 = stop.clone();
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(100));
            s2.raise();
        });
        let t0 = Instant::now();
        assert!(spool.push(episode(1), &stop).is_none());
        assert!(t0.elapsed() >= Duration::from_millis(90));
        t.join().unwrap();
    }
}
