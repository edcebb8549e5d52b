//! Action clipping and the published action perturbations (reference 4.1 pushing, 4.3 maze).
//!
//! Pushing, as the published environment (gym-physx `PhysxPushingEnv.step`)
//! does it: each component of the incoming action is perturbed with its own
//! rho uniform in [0, 1):
//! - drift: `a_i += u * ||a|| * 2 * (rho_i - 1)` (always <= 0, mean `-u * ||a||`);
//! - no drift: `a_i += u * ||a|| * (2 rho_i - 1)` (mean 0);
//!
//! and the result is clipped to [-0.1, 0.1]. With `clip_first`
//! (`env.clip_before_perturb`, this system's earlier reading) the action is
//! clipped to [-0.1, 0.1] before it is perturbed as well, so that `||a||` is
//! the norm of an action the finger could execute. The two agree for actions
//! inside [-0.1, 0.1]. The published environment perturbs the caller's array
//! in place: [`Perturbed::perturbed`] is what it leaves there. Three rho
//! values are drawn on every step, whatever `u`, so the random stream does
//! not depend on it.

use l2e_core::geometry::ACTION_LIMIT;
use rand::Rng;

/// Clips one component to [-ACTION_LIMIT, ACTION_LIMIT] (NaN becomes 0).
#[inline]
pub fn clip(x: f32) -> f32 {
    if x.is_nan() {
        0.0
    } else {
        x.clamp(-ACTION_LIMIT, ACTION_LIMIT)
    }
}

/// One pushing action through the perturbation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Perturbed {
    /// The perturbed action before the final clip (what the published
    /// environment leaves in the caller's array).
    pub perturbed: [f32; 3],
    /// The action the finger executes: `perturbed` clipped to [-0.1, 0.1].
    pub executed: [f32; 3],
}

/// The pushing perturbation: (with `clip_first`, clip), perturb with
/// uncertainty `u` (`drift` selects the one-sided variant), clip.
#[inline]
pub fn perturb_push<R: Rng + ?Sized>(
    action: [f32; 3],
    u: f32,
    drift: bool,
    clip_first: bool,
    rng: &mut R,
) -> Perturbed {
    let a = if clip_first { action.map(clip) } else { action };
    let norm = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let scale = u * norm;
    let mut perturbed = [0.0f32; 3];
    for i in 0..3 {
        let rho: f32 = rng.random();
        let delta = if drift {
            scale * 2.0 * (rho - 1.0)
        } else {
            scale * (2.0 * rho - 1.0)
        };
        perturbed[i] = a[i] + delta;
    }
    Perturbed {
        perturbed,
        executed: perturbed.map(clip),
    }
}

/// The maze perturbation: clip, add uniform noise in [-`half_width`,
/// `half_width`) per axis, clip again.
#[inline]
pub fn perturb_maze<R: Rng + ?Sized>(action: [f32; 2], half_width: f32, rng: &mut R) -> [f32; 2] {
    let mut out = [0.0f32; 2];
    for i in 0..2 {
        let rho: f32 = rng.random();
        out[i] = clip(clip(action[i]) + half_width * (2.0 * rho - 1.0));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn mean_perturbation(drift: bool, u: f32, a: [f32; 3]) -> ([f64; 3], [f32; 2]) {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = 20_000;
        let mut sum = [0.0f64; 3];
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for _ in 0..n {
            let p = perturb_push(a, u, drift, false, &mut rng).executed;
            for i in 0..3 {
                let d = p[i] - a[i];
                sum[i] += d as f64;
                lo = lo.min(d);
                hi = hi.max(d);
            }
        }
        (sum.map(|s| s / n as f64), [lo, hi])
    }

    #[test]
    fn drift_is_one_sided_and_negative() {
        // Small action so that clipping does not hide the noise.
        let a = [0.03, -0.02, 0.01];
        let norm = (0.03f64 * 0.03 + 0.02 * 0.02 + 0.01 * 0.01).sqrt();
        let (mean, [lo, hi]) = mean_perturbation(true, 0.1, a);
        for m in mean {
            // Expected mean -u * ||a|| (rho uniform).
            assert!((m + 0.1 * norm).abs() < 0.1 * norm * 0.05, "mean {m}");
        }
        assert!(hi <= 1e-7, "drift never pushes forward: max {hi}");
        assert!(lo >= -(2.0 * 0.1 * norm as f32) - 1e-6, "min {lo}");
    }

    #[test]
    fn no_drift_is_centred() {
        let a = [0.03, -0.02, 0.01];
        let norm = (0.03f64 * 0.03 + 0.02 * 0.02 + 0.01 * 0.01).sqrt();
        let (mean, [lo, hi]) = mean_perturbation(false, 0.5, a);
        for m in mean {
            assert!(m.abs() < 0.5 * norm * 0.03, "mean {m}");
        }
        assert!(hi > 0.4 * 0.5 * norm as f32 && lo < -0.4 * 0.5 * norm as f32);
        assert!(hi <= 0.5 * norm as f32 + 1e-6 && lo >= -0.5 * norm as f32 - 1e-6);
    }

    #[test]
    fn clipping_before_and_after() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..1000 {
            for clip_first in [false, true] {
                let p = perturb_push([5.0, -5.0, f32::NAN], 0.5, false, clip_first, &mut rng);
                assert!(p.executed.iter().all(|x| x.abs() <= ACTION_LIMIT));
            }
            let m = perturb_maze([1.0, -1.0], 0.01, &mut rng);
            assert!(m.iter().all(|x| x.abs() <= ACTION_LIMIT));
            assert!(m[0] >= 0.09 && m[1] <= -0.09);
        }
        // The norm is that of the clipped action: |a| = 0.1 * sqrt(2) for (5, -5, 0).
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let p = perturb_push([0.0, 0.0, 0.0], 0.5, true, false, &mut rng);
        assert_eq!(p.executed, [0.0; 3], "zero action: zero noise");
    }

    #[test]
    fn the_order_matters_only_outside_the_action_bounds() {
        // the same draws for both orders
        let run = |a: [f32; 3], clip_first: bool| {
            perturb_push(a, 0.1, true, clip_first, &mut ChaCha8Rng::seed_from_u64(3))
        };
        let inside = [0.06, -0.04, 0.01];
        assert_eq!(run(inside, false), run(inside, true));
        // outside: perturbed as it comes, the noise scales with its own norm
        // (0.5 here), and the drift of at most 0.1 * 0.5 * 2 leaves x above
        // the bound, so the finger moves the full 0.1
        let outside = [0.5, 0.0, 0.0];
        let published = run(outside, false);
        assert_eq!(published.executed[0], ACTION_LIMIT);
        assert!(published.perturbed[0] > 0.39 && published.perturbed[0] < 0.5);
        // clipped first, the drift acts on 0.1 and the finger moves less
        let earlier = run(outside, true);
        assert!(earlier.executed[0] < ACTION_LIMIT && earlier.executed[0] >= 0.08);
        // y and z: drift from 0 in proportion to each norm
        assert!(published.executed[1] < earlier.executed[1]);
    }
}
