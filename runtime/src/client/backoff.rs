//! The one retry backoff of every client loop: exponential from a minimum to
//! a maximum delay, each delay stretched by a random part of itself (backon's
//! jittered `ExponentialBackoff`), so that many actors that lost a shard
//! together do not all come back in the same instant. The jitter's stream is
//! seeded from the run seed and the client's identity ([`seed_of`]): two
//! clients differ, one client is the same from run to run.

use std::time::Duration;

use backon::{BackoffBuilder, ExponentialBackoff, ExponentialBuilder};

/// The first delay of the actors' loops.
pub const MIN: Duration = Duration::from_millis(50);
/// The largest delay of the actors' loops.
pub const MAX: Duration = Duration::from_secs(2);

/// Retry delays: [`Backoff::next_delay`] until success, then [`Backoff::reset`].
#[derive(Debug)]
pub struct Backoff {
    builder: ExponentialBuilder,
    delays: ExponentialBackoff,
}

/// A jitter seed for the client `identity` (an actor id, `learner-shard-3`)
/// of a run seeded `run_seed`: FNV-1a over both.
pub fn seed_of(run_seed: u64, identity: &str) -> u64 {
    use std::hash::Hasher;
    let mut h = fnv::FnvHasher::default();
    h.write(&run_seed.to_le_bytes());
    h.write(identity.as_bytes());
    h.finish()
}

impl Backoff {
    /// Delays doubling from `min` up to `max`, each plus a jitter in
    /// [0, the delay), from the stream `seed` (see [`seed_of`]).
    pub fn new(min: Duration, max: Duration, seed: u64) -> Self {
        let builder = ExponentialBuilder::new()
            .with_min_delay(min)
            .with_max_delay(max)
            .with_factor(2.0)
            .with_jitter()
            .with_jitter_seed(seed)
            .without_max_times();
        Backoff {
            delays: builder.build(),
            builder,
        }
    }

    /// [`Backoff::new`] with the actors' [`MIN`] and [`MAX`].
    pub fn actor(seed: u64) -> Self {
        Self::new(MIN, MAX, seed)
    }

    /// The next delay to wait.
    pub fn next_delay(&mut self) -> Duration {
        self.delays
            .next()
            .unwrap_or_else(|| self.builder.build().next().unwrap_or(MAX))
    }

    /// Starts again from the minimum delay (after a success).
    pub fn reset(&mut self) {
        self.delays = self.builder.build();
    }

    /// Waits the next delay.
    pub async fn wait(&mut self) {
        tokio::time::sleep(self.next_delay()).await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn delays(seed: u64, n: usize) -> Vec<Duration> {
        let mut b = Backoff::new(Duration::from_millis(50), Duration::from_secs(2), seed);
        (0..n).map(|_| b.next_delay()).collect()
    }

    #[test]
    fn delays_grow_to_the_bound_with_jitter_and_reset() {
        let d = delays(seed_of(7, "actor-0"), 12);
        // each delay lies in [base, 2 base) of its doubling base, capped at the max
        let mut base = Duration::from_millis(50);
        for x in &d {
            assert!(
                *x >= base && *x < base * 2 + Duration::from_millis(1),
                "{x:?} for base {base:?}: {d:?}"
            );
            base = (base * 2).min(Duration::from_secs(2));
        }
        // reproducible per identity, different across identities
        assert_eq!(d, delays(seed_of(7, "actor-0"), 12));
        assert_ne!(d, delays(seed_of(7, "actor-1"), 12));
        let mut b = Backoff::actor(1);
        for _ in 0..10 {
            b.next_delay();
        }
        b.reset();
        assert!(b.next_delay() < Duration::from_millis(100));
    }
}
