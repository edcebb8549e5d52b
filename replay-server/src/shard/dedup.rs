//! Idempotency keys: per actor, every sequence below a watermark plus the sequences seen above it.

use std::collections::{BTreeSet, HashMap};
use std::sync::Arc;

/// Most sequences kept above an actor's watermark. A gap (an episode that
/// was rejected, or never arrived because its actor died) would otherwise
/// keep every later sequence in `above`; past this many the watermark jumps
/// over the oldest gap. An actor's spool (at most a few thousand episodes)
/// cannot resend a sequence that far back, so no real resend is mistaken
/// for a duplicate.
pub(crate) const MAX_ABOVE: usize = 1 << 16;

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
            if above.len() > MAX_ABOVE
                && let Some(first) = above.pop_first()
            {
                *below = first + 1;
                while above.remove(below) {
                    *below += 1;
                }
            }
        }
        key
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn watermark_follows_contiguous_keys_and_jumps_an_old_gap() {
        let mut d = Dedup::default();
        for s in [0, 1, 3, 2, 5] {
            d.insert("a", s);
        }
        assert_eq!(d.actors["a"].0, 4);
        assert!(d.contains("a", 2) && d.contains("a", 5) && !d.contains("a", 4));
        assert_eq!(d.next_sequences().collect::<Vec<_>>(), vec![("a", 6)]);
        // a gap at 4 with MAX_ABOVE + 1 keys above it: the watermark jumps it
        for s in 6..(6 + MAX_ABOVE as u64) {
            d.insert("a", s);
        }
        let (below, above) = &d.actors["a"];
        assert!(above.len() <= MAX_ABOVE);
        assert_eq!(*below, 6 + MAX_ABOVE as u64);
        assert!(d.contains("a", 4), "the gap is taken as seen");
        assert_eq!(d.next_sequences().next(), Some(("a", 6 + MAX_ABOVE as u64)));
    }
}
