//! The rate limiter: sampled transitions per inserted real transition with a tolerance, as Reverb's SampleToInsertRatio; the faster side waits.
//!
//! With `spi` sampled transitions per inserted transition, `min` the warm-up
//! size and `tol` the tolerance (all in transitions), let
//! `diff = inserted * spi - sampled`. An insert may go ahead while
//! `diff <= spi * min + tol`, a sample while `diff >= spi * min - tol` (and the
//! shard stores at least `min` real transitions). Both checks are made before
//! the operation, so some side may always go ahead (no deadlock, whatever the
//! episode and batch sizes) and the ratio overshoots its band by at most one
//! episode or one batch. Switched off, only the warm-up holds samples back.
//! Waits are counted (calls that had to wait, and the seconds waited) for
//! the status and the metrics.

use l2e_proto::v1 as pb;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::{Duration, Instant};
use tokio::sync::Notify;

/// Longest a waiter sleeps before it checks again (a guard against a missed wakeup).
const RECHECK: Duration = Duration::from_millis(50);

#[derive(Debug, Default, Clone, Copy)]
struct Counts {
    inserted: f64,
    sampled: f64,
}

/// The limiter of one shard.
#[derive(Debug)]
pub struct RateLimiter {
    enabled: bool,
    spi: f64,
    tol: f64,
    min_size: u64,
    counts: Mutex<Counts>,
    notify: Notify,
    insert_waits: Wait,
    sample_waits: Wait,
}

/// Calls that had to wait and the microseconds they waited (a cancelled wait counts too).
#[derive(Debug, Default)]
struct Wait {
    calls: AtomicU64,
    micros: AtomicU64,
}

/// Adds the time since it started to a [`Wait`] when dropped.
struct WaitTimer<'a> {
    wait: &'a Wait,
    started: Instant,
}

impl<'a> WaitTimer<'a> {
    fn start(wait: &'a Wait) -> Self {
        wait.calls.fetch_add(1, Relaxed);
        WaitTimer {
            wait,
            started: Instant::now(),
        }
    }
}

impl Drop for WaitTimer<'_> {
    fn drop(&mut self) {
        let us = u64::try_from(self.started.elapsed().as_micros()).unwrap_or(u64::MAX);
        self.wait.micros.fetch_add(us, Relaxed);
    }
}

/// How often and how long each side waited since start.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct Waits {
    /// Inserts that had to wait.
    pub inserts: u64,
    /// Seconds inserts waited in all.
    pub insert_seconds: f64,
    /// Sample batches that had to wait (for the ratio or the warm-up).
    pub samples: u64,
    /// Seconds sample batches waited in all.
    pub sample_seconds: f64,
}

impl RateLimiter {
    /// A limiter with `spi` sampled transitions per inserted transition, a
    /// tolerance of `tol` transitions and a warm-up of `min_size` transitions.
    pub fn new(enabled: bool, spi: f64, tol: f64, min_size: u64) -> Self {
        RateLimiter {
            enabled,
            spi,
            tol,
            min_size,
            counts: Mutex::new(Counts::default()),
            notify: Notify::new(),
            insert_waits: Wait::default(),
            sample_waits: Wait::default(),
        }
    }

    /// Starts from the restored count of environment steps at the centre of
    /// the band, as if the learner had kept up exactly (sampled counts are not logged).
    pub fn restore(&self, env_steps: u64) {
        let mut c = self.counts.lock().expect("limiter lock");
        c.inserted = env_steps as f64;
        c.sampled = (self.spi * (env_steps.saturating_sub(self.min_size)) as f64).max(0.0);
    }

    fn diff(&self, c: &Counts) -> f64 {
        c.inserted * self.spi - c.sampled
    }
    fn max_diff(&self) -> f64 {
        self.spi * self.min_size as f64 + self.tol
    }
    fn min_diff(&self) -> f64 {
        self.spi * self.min_size as f64 - self.tol
    }

    /// Wakes every waiter to check again (after the stored contents changed).
    pub fn wake(&self) {
        self.notify.notify_waiters();
    }

    /// Waits until an insert of `steps` transitions may go ahead and counts it.
    pub async fn acquire_insert(&self, steps: u64) {
        let mut timer = None;
        loop {
            let notified = self.notify.notified();
            {
                let mut c = self.counts.lock().expect("limiter lock");
                if !self.enabled || self.diff(&c) <= self.max_diff() {
                    c.inserted += steps as f64;
                    drop(c);
                    self.wake();
                    return;
                }
            }
            timer.get_or_insert_with(|| WaitTimer::start(&self.insert_waits));
            let _ = tokio::time::timeout(RECHECK, notified).await;
        }
    }

    /// Uncounts an insert that was not stored (duplicate, rejected, failed).
    pub fn refund_insert(&self, steps: u64) {
        let mut c = self.counts.lock().expect("limiter lock");
        c.inserted -= steps as f64;
        drop(c);
        self.wake();
    }

    /// Waits until a batch of `rows` may be sampled (the shard has stored at
    /// least `min_size` environment steps since the run began, as `env_steps`
    /// reports, and the ratio allows it) and counts it. Warm-up counts steps
    /// taken, not steps held, as the reference's `learning_starts` does: a
    /// shard whose capacity holds fewer real transitions than `min_size` (a
    /// strategy with many relabelled copies per episode) still warms up.
    pub async fn acquire_sample(&self, rows: u64, min_size: u64, env_steps: impl Fn() -> u64) {
        let mut timer = None;
        loop {
            let notified = self.notify.notified();
            if env_steps() >= min_size.max(self.min_size).max(1) {
                let mut c = self.counts.lock().expect("limiter lock");
                if !self.enabled || self.diff(&c) >= self.min_diff() {
                    c.sampled += rows as f64;
                    drop(c);
                    self.wake();
                    return;
                }
            }
            timer.get_or_insert_with(|| WaitTimer::start(&self.sample_waits));
            let _ = tokio::time::timeout(RECHECK, notified).await;
        }
    }

    /// How often and how long inserts and samples waited since start.
    pub fn waits(&self) -> Waits {
        let secs = |w: &Wait| w.micros.load(Relaxed) as f64 / 1e6;
        Waits {
            inserts: self.insert_waits.calls.load(Relaxed),
            insert_seconds: secs(&self.insert_waits),
            samples: self.sample_waits.calls.load(Relaxed),
            sample_seconds: secs(&self.sample_waits),
        }
    }

    /// Sampled transitions per inserted transition so far.
    pub fn ratio(&self) -> f64 {
        let c = *self.counts.lock().expect("limiter lock");
        if c.inserted > 0.0 {
            c.sampled / c.inserted
        } else {
            0.0
        }
    }

    /// The protocol view, given the environment steps stored since the run began.
    pub fn state(&self, env_steps: u64) -> pb::RateLimiterState {
        let c = *self.counts.lock().expect("limiter lock");
        let d = self.diff(&c);
        let throttle = if env_steps < self.min_size.max(1) {
            pb::Throttle::Warmup
        } else if !self.enabled {
            pb::Throttle::Open
        } else if d > self.max_diff() {
            pb::Throttle::Inserts
        } else if d < self.min_diff() {
            pb::Throttle::Samples
        } else {
            pb::Throttle::Open
        };
        pb::RateLimiterState {
            samples_per_insert: self.spi,
            tolerance: self.tol,
            current_ratio: if c.inserted > 0.0 {
                c.sampled / c.inserted
            } else {
                0.0
            },
            throttle: throttle as i32,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn the_faster_side_waits() {
        let rl = RateLimiter::new(true, 2.0, 10.0, 0);
        // inserts run ahead until diff > tol
        for _ in 0..6 {
            tokio::time::timeout(Duration::from_millis(200), rl.acquire_insert(1))
                .await
                .unwrap();
        }
        assert!(
            tokio::time::timeout(Duration::from_millis(120), rl.acquire_insert(1))
                .await
                .is_err()
        );
        assert_eq!(rl.state(6).throttle, pb::Throttle::Inserts as i32);
        let waits = rl.waits();
        assert_eq!(waits.inserts, 1, "the refused insert waited");
        assert!(waits.insert_seconds >= 0.1, "{waits:?}");
        assert_eq!(waits.samples, 0);
        // sampling unblocks inserts; sampling too far runs into the lower bound
        for _ in 0..12 {
            tokio::time::timeout(Duration::from_millis(200), rl.acquire_sample(2, 0, || 6))
                .await
                .unwrap();
        }
        assert!(
            tokio::time::timeout(Duration::from_millis(120), rl.acquire_sample(2, 0, || 6))
                .await
                .is_err()
        );
        let off = RateLimiter::new(false, 2.0, 0.0, 5);
        assert!(
            tokio::time::timeout(Duration::from_millis(120), off.acquire_sample(1, 0, || 4))
                .await
                .is_err(),
            "warm-up"
        );
        tokio::time::timeout(Duration::from_millis(200), off.acquire_sample(1, 0, || 5))
            .await
            .unwrap();
        assert_eq!(off.state(4).throttle, pb::Throttle::Warmup as i32);
    }
}
