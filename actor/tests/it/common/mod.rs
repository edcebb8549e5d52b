//! Helpers shared by the integration tests: a scripted pushing policy and random actions.

#![allow(dead_code)]

use l2e_actor::{Env, PushEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The scripted pusher of the benchmarks with random jitter: plenty of contact.
pub fn chase_action(env: &PushEnv, rng: &mut ChaCha8Rng) -> [f32; 3] {
    let jitter = [(); 3].map(|_| rng.random_range(-0.03f32..0.03));
    l2e_actor::env::scripted::pusher_action(env, jitter)
}

/// A uniform random action in [-0.1, 0.1]^dim.
pub fn random_action(rng: &mut ChaCha8Rng, dim: usize) -> Vec<f32> {
    (0..dim).map(|_| rng.random_range(-0.1f32..0.1)).collect()
}

/// Observations of one episode under the chasing policy (bits of every value).
pub fn chase_episode(env: &mut PushEnv, seed: u64, steps: usize) -> Vec<u32> {
    env.reset(seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xABCD);
    let mut out = Vec::new();
    let mut obs = [0.0f32; 10];
    env.observation(&mut obs);
    out.extend(obs.iter().map(|x| x.to_bits()));
    for _ in 0..steps {
        let a = chase_action(env, &mut rng);
        env.step(&a);
        env.observation(&mut obs);
        out.extend(obs.iter().map(|x| x.to_bits()));
    }
    out
}

/// Asserts two recorded runs are bitwise equal, naming the first difference
/// (step and component for records of `width` values per step).
pub fn assert_same_run(a: &[u32], b: &[u32], width: usize, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: runs of different length");
    if let Some(i) = a.iter().zip(b).position(|(x, y)| x != y) {
        panic!(
            "{what}: runs differ first at step {} component {}: {} vs {}",
            i / width,
            i % width,
            f32::from_bits(a[i]),
            f32::from_bits(b[i])
        );
    }
}
