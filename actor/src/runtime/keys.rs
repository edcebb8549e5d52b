//! Stable keys of an actor: its shard (FNV-1a 64 of the id modulo K) and every random stream it draws (from `run.seed` and the id).
//!
//! The shard hash must agree across processes, builds and platforms, so it is
//! not `std::hash`'s `DefaultHasher` (which may change between releases) but
//! FNV-1a, 64 bits (the `fnv` crate's: offset basis `0xcbf29ce484222325`,
//! prime `0x100000001b3`), over the id's UTF-8 bytes.
//! An actor's episodes all go to shard `fnv1a64(id) % K`.

use crate::env::seed::splitmix64;

/// FNV-1a, 64 bits, over `bytes`.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    use std::hash::Hasher;
    let mut h = fnv::FnvHasher::default();
    h.write(bytes);
    h.finish()
}

/// The shard (0 to `shards - 1`) that stores every episode of `actor_id`.
///
/// # Panics
/// When `shards` is 0.
pub fn shard_for(actor_id: &str, shards: usize) -> usize {
    assert!(shards > 0, "at least one shard");
    (fnv1a64(actor_id.as_bytes()) % shards as u64) as usize
}

/// What a random stream of an actor is for; each purpose gets its own streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// Environment resets of training episodes (index: episode wave).
    TrainEpisodes = 1,
    /// Environment resets of evaluation episodes (index: evaluation number).
    EvalEpisodes = 2,
    /// Exploration: uniform random actions, gSDE matrices, Gaussian action noise.
    Exploration = 3,
    /// Planner seeds (index: episode wave or evaluation number).
    Planner = 4,
}

/// The seeds of one actor: a pure function of `run.seed` and the actor id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Seeds {
    base: u64,
}

impl Seeds {
    /// The seeds of `actor_id` in a run seeded with `run_seed`.
    pub fn new(run_seed: u64, actor_id: &str) -> Self {
        Seeds {
            base: splitmix64(run_seed ^ splitmix64(fnv1a64(actor_id.as_bytes()))),
        }
    }

    /// The seed of stream `purpose` number `index`.
    pub fn seed(&self, purpose: Stream, index: u64) -> u64 {
        splitmix64(self.base ^ splitmix64((purpose as u64) << 56 ^ splitmix64(index)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv_reference_values() {
        // Published FNV-1a 64 test vectors.
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn shards_are_stable_and_spread() {
        assert_eq!(shard_for("anything", 1), 0);
        let mut counts = [0usize; 4];
        for i in 0..400 {
            counts[shard_for(&format!("actor-{i}"), 4)] += 1;
        }
        assert!(counts.iter().all(|&c| c > 60), "{counts:?}");
        assert_eq!(shard_for("actor-0", 2), shard_for("actor-0", 2));
    }

    #[test]
    fn seeds_differ_by_actor_purpose_and_index() {
        let a = Seeds::new(0, "a");
        let b = Seeds::new(0, "b");
        let c = Seeds::new(1, "a");
        assert_ne!(a.seed(Stream::Planner, 0), b.seed(Stream::Planner, 0));
        assert_ne!(a.seed(Stream::Planner, 0), c.seed(Stream::Planner, 0));
        assert_ne!(a.seed(Stream::Planner, 0), a.seed(Stream::Exploration, 0));
        assert_ne!(a.seed(Stream::Planner, 0), a.seed(Stream::Planner, 1));
        assert_eq!(a, Seeds::new(0, "a"));
    }
}
