//! Seed mixing: per-environment seeds derived from a batch seed with splitmix64.

/// One round of splitmix64 (Steele, Lea, Flood 2014): a bijective mixer of 64-bit words.
#[inline]
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of environment `index` in a batch reset with `seed`.
///
/// Mixing the index before combining keeps neighbouring (seed, index) pairs
/// far apart: `env_seed(s, i + 1)` and `env_seed(s + 1, i)` are unrelated.
#[inline]
pub fn env_seed(seed: u64, index: usize) -> u64 {
    splitmix64(seed ^ splitmix64((index as u64).wrapping_add(0xD1B5_4A32_D192_ED03)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn seeds_are_distinct_and_stable() {
        let mut seen = HashSet::new();
        for s in 0..64u64 {
            for i in 0..64 {
                assert!(seen.insert(env_seed(s, i)), "collision at ({s}, {i})");
            }
        }
        assert_eq!(env_seed(7, 3), env_seed(7, 3));
        // splitmix64 reference value for input 0.
        assert_eq!(splitmix64(0), 0xE220_A839_7B1D_CDAF);
    }
}
