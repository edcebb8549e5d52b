//! Idempotency keys: per actor, every sequence below a watermark plus the sequences seen above it.

use std::collections::{BTreeSet, HashMap};
use std::sync::Arc;

/// Idempotency keys seen, per actor: every sequence below `below`, plus those in `above`.
#[derive(Debug, Default)]
pub(crate) struct Dedup {
    pub(crate) actors: HashMap<Arc<str>, (u64, BTreeSet<u64>)>,
}

impl Dedup {
    pub(crate) fn contains(&self, actor: &str, seq: u64) -> bool {
        self.actors
            .get(actor)
            .is_some_and(|(below, above)| seq < *below || above.contains(&seq))
    }
    /// By actor, the sequence after the highest one seen.
    pub(crate) fn next_sequences(&self) -> impl Iterator<Item = (&str, u64)> {
        self.actors.iter().map(|(id, (below, above))| {
            let next = above.last().map_or(*below, |&s| (s + 1).max(*below));
            (&**id, next)
        })
    }

    /// Records a key; returns the actor's interned id.
    pub(crate) fn insert(&mut self, actor: &str, seq: u64) -> Arc<str> {
        let key: Arc<str> = match self.actors.get_key_value(actor) {
            Some((k, _)) => k.clone(),
            None => Arc::from(actor),
        };
        let (below, above) = self.actors.entry(key.clone()).or_default();
        if seq >= *below {
            above.insert(seq);
            while above.remove(below) {
                *below += 1;
            }
        }
        key
    }
}
