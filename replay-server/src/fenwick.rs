//! A Fenwick (binary indexed) tree over episode weights, for drawing a stored transition uniformly in O(log n).

/// Prefix sums over `n` slots of u64 weights.
#[derive(Debug, Clone)]
pub struct Fenwick {
    tree: Vec<u64>,
    weights: Vec<u64>,
    total: u64,
}

impl Fenwick {
    /// `n` slots of weight 0.
    pub fn new(n: usize) -> Self {
        Fenwick {
            tree: vec![0; n + 1],
            weights: vec![0; n],
            total: 0,
        }
    }

    /// Number of slots.
    pub fn len(&self) -> usize {
        self.weights.len()
    }

    /// Sum of all weights.
    pub fn total(&self) -> u64 {
        self.total
    }

    /// Weight of slot `i`.
    pub fn get(&self, i: usize) -> u64 {
        self.weights[i]
    }

    /// Sets the weight of slot `i`.
    pub fn set(&mut self, i: usize, w: u64) {
        let old = self.weights[i];
        if old == w {
            return;
        }
        self.weights[i] = w;
        self.total = self.total - old + w;
        let mut j = i + 1;
        while j < self.tree.len() {
            self.tree[j] = self.tree[j].wrapping_sub(old).wrapping_add(w);
            j += j & j.wrapping_neg();
        }
    }

    /// The slot holding unit `u` (0 <= u < total) and `u`'s offset inside it:
    /// the first slot whose inclusive prefix sum exceeds `u`.
    pub fn find(&self, mut u: u64) -> Option<(usize, u64)> {
        if u >= self.total {
            return None;
        }
        let n = self.weights.len();
        let mut pos = 0;
        let mut step = n.next_power_of_two();
        while step > 0 {
            let next = pos + step;
            if next <= n && self.tree[next] <= u {
                pos = next;
                u -= self.tree[next];
            }
            step >>= 1;
        }
        Some((pos, u))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn find_matches_a_linear_scan(weights in proptest::collection::vec(0u64..20, 1..40), sets in proptest::collection::vec((0usize..40, 0u64..20), 0..20)) {
            let mut f = Fenwick::new(weights.len());
            let mut w = weights.clone();
            for (i, &x) in weights.iter().enumerate() { f.set(i, x); }
            for (i, x) in sets { let i = i % w.len(); w[i] = x; f.set(i, x); }
            prop_assert_eq!(f.total(), w.iter().sum::<u64>());
            for u in 0..f.total() {
                let mut acc = 0;
                let want = w.iter().enumerate().find_map(|(i, &x)| { acc += x; (u < acc).then(|| (i, u - (acc - x))) });
                prop_assert_eq!(f.find(u), want);
            }
            prop_assert_eq!(f.find(f.total()), None);
        }
    }
}
