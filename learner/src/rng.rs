//! The learner's random source: a ChaCha8 stream whose position can be saved, so a
//! resumed run draws the same noise as an uninterrupted one (libtorch's generator
//! state is not reachable through tch).

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Seedable, checkpointable normal sampler.
#[derive(Debug, Clone)]
pub struct NoiseRng {
    rng: ChaCha8Rng,
}

/// The saved state of a [`NoiseRng`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RngState {
    /// The 32-byte seed.
    pub seed: [u8; 32],
    /// Stream number.
    pub stream: u64,
    /// Position in the stream, in 32-bit words.
    pub word_pos: u128,
}

impl NoiseRng {
    /// A sampler seeded from `seed` (the run seed).
    pub fn new(seed: u64) -> Self {
        NoiseRng {
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x05ac_1ea4_04e4),
        }
    }

    /// The current state.
    pub fn state(&self) -> RngState {
        RngState {
            seed: self.rng.get_seed(),
            stream: self.rng.get_stream(),
            word_pos: self.rng.get_word_pos(),
        }
    }

    /// A sampler at a saved state.
    pub fn from_state(state: RngState) -> Self {
        let mut rng = ChaCha8Rng::from_seed(state.seed);
        rng.set_stream(state.stream);
        rng.set_word_pos(state.word_pos);
        NoiseRng { rng }
    }

    /// A uniform draw in (0, 1].
    fn uniform_open0(&mut self) -> f64 {
        // 53 random bits; adding one excludes 0 so ln() is finite.
        ((self.rng.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64)
    }

    /// `n` standard normal values (Box-Muller, both values of a pair used).
    pub fn normals(&mut self, n: usize) -> Vec<f32> {
        let mut out = Vec::with_capacity(n + 1);
        while out.len() < n {
            let r = (-2.0 * self.uniform_open0().ln()).sqrt();
            let theta = std::f64::consts::TAU * self.uniform_open0();
            out.push((r * theta.cos()) as f32);
            out.push((r * theta.sin()) as f32);
        }
        out.truncate(n);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_round_trip_continues_the_stream() {
        let mut a = NoiseRng::new(7);
        a.normals(11);
        let mut b = NoiseRng::from_state(a.state());
        assert_eq!(a.normals(9), b.normals(9));
    }

    #[test]
    fn normals_have_unit_moments() {
        let v = NoiseRng::new(1).normals(200_000);
        let mean = v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / v.len() as f64;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "var {var}");
    }
}
