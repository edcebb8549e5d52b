//! FV-RS plan-based reward shaping (reference section 2) and its variants, plus the success tests.
//!
//! The relaxed reward for achieved goal g under plan p (L states of D dims):
//! r = 1 on success, otherwise `c * exp(-d*^2 / (2 w^2)) * (o + k*/L)` where
//! d* is the smallest Euclidean distance from g to a plan state and k* its
//! 0-based index (the first minimum on ties). All arithmetic is f32 in a
//! fixed order (squared distance summed over d = 0..D with fused
//! multiply-adds, see [`sq_dist`]), so the vectorised relabelling kernel
//! reproduces these numbers bit for bit.

use crate::error::{Error, Result};
use crate::geometry::{MAZE_SUCCESS_TOL, PUSH_SUCCESS_TOL};
use crate::scenario::Scenario;

/// Which shaping term is added to the sparse goal reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Shaping {
    /// The published FV-RS "relaxed" gaussian bonus (the default).
    Relaxed,
    /// The relaxed bonus, set to 0 where d* exceeds `cutoff`.
    CutOff,
    /// `c * (2/L) * sum_k (k/L) * exp(-d_k^2 / (2 w^2))` over all plan states.
    Sum,
    /// Minus the box distance (maze: position distance) to the plan's final position.
    BoxDistance,
    /// Classic potential-based shaping `gamma * Phi(g') - Phi(g)`, Phi the relaxed bonus, added to the sparse reward.
    Potential,
}

/// Parameters of the reward; [`RewardParams::published`] gives the paper's.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardParams {
    /// Shaping function.
    pub shaping: Shaping,
    /// Scale c of the bonus.
    pub scale: f32,
    /// Width w of the gaussian.
    pub width: f32,
    /// Offset o added to k*/L.
    pub offset: f32,
    /// Distance beyond which the cut-off bonus is 0.
    pub cutoff: f32,
    /// Discount used by potential-based shaping.
    pub gamma: f32,
}

impl RewardParams {
    /// The published parameters: pushing c = 0.5, w = 0.5, o = 0; maze c = 0.5, w = 0.05, o = 0.9.
    pub fn published(scenario: Scenario) -> Self {
        let (width, offset) = if scenario.is_push() {
            (0.5, 0.0)
        } else {
            (0.05, 0.9)
        };
        RewardParams {
            shaping: Shaping::Relaxed,
            scale: 0.5,
            width,
            offset,
            cutoff: 0.5,
            gamma: scenario.default_gamma() as f32,
        }
    }
}

/// A validated reward function for one scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardFn {
    scenario: Scenario,
    params: RewardParams,
    /// Precomputed `-1 / (2 w^2)`.
    neg_inv_two_w2: f32,
}

impl RewardFn {
    /// Validates the parameters (finite; width, cutoff > 0; the relaxed bonus below 1).
    pub fn new(scenario: Scenario, params: RewardParams) -> Result<Self> {
        let checks = [
            ("reward.scale", params.scale),
            ("reward.width", params.width),
            ("reward.offset", params.offset),
            ("reward.cutoff", params.cutoff),
            ("reward.gamma", params.gamma),
        ];
        for (field, v) in checks {
            if !v.is_finite() {
                return Err(Error::invalid(field, "not a finite number"));
            }
        }
        if params.width <= 0.0 {
            return Err(Error::invalid("reward.width", "must be > 0"));
        }
        if params.cutoff <= 0.0 {
            return Err(Error::invalid("reward.cutoff", "must be > 0"));
        }
        if params.scale < 0.0 || params.offset < 0.0 || params.scale * (params.offset + 1.0) >= 1.0
        {
            return Err(Error::invalid(
                "reward.scale",
                "scale * (offset + 1) must be in [0, 1) so that shaping never beats the goal",
            ));
        }
        Ok(RewardFn {
            scenario,
            params,
            neg_inv_two_w2: -1.0 / (2.0 * params.width * params.width),
        })
    }

    /// The published reward function of a scenario.
    pub fn published(scenario: Scenario) -> Self {
        RewardFn::new(scenario, RewardParams::published(scenario))
            .expect("published params are valid")
    }

    /// The scenario.
    pub fn scenario(&self) -> Scenario {
        self.scenario
    }

    /// The parameters.
    pub fn params(&self) -> &RewardParams {
        &self.params
    }

    /// `-1 / (2 w^2)`, the factor the gaussian's exponent uses.
    pub fn neg_inv_two_w2(&self) -> f32 {
        self.neg_inv_two_w2
    }

    /// Success test: pushing compares the box (x, y) of `achieved` with the box
    /// (x, y) of the plan's last state (< 0.1); the maze compares positions (< 0.05).
    #[inline]
    pub fn is_success(&self, achieved: &[f32], plan_last: &[f32]) -> bool {
        is_success(self.scenario, achieved, plan_last)
    }

    /// The relaxed bonus `c * exp(-d*^2/(2w^2)) * (o + k*/L)` (no success test).
    #[inline]
    pub fn relaxed_bonus(&self, plan: &[f32], achieved: &[f32]) -> f32 {
        let dim = achieved.len();
        let len = plan.len() / dim;
        let (k, d2) = nearest(plan, achieved);
        self.gauss_bonus(k, d2, len)
    }

    /// The bonus for a nearest index and squared distance, in the kernel's exact arithmetic.
    #[inline]
    pub fn gauss_bonus(&self, k: usize, d2: f32, len: usize) -> f32 {
        let p = &self.params;
        p.scale * (d2 * self.neg_inv_two_w2).exp() * (p.offset + k as f32 / len as f32)
    }

    /// Reward of reaching `achieved` under `plan` (row-major, D = achieved.len()).
    /// `prev` is the achieved goal before the step; only potential-based shaping reads it
    /// (None: treated as equal to `achieved`).
    pub fn reward(&self, plan: &[f32], prev: Option<&[f32]>, achieved: &[f32]) -> f32 {
        let dim = achieved.len();
        debug_assert_eq!(dim, self.scenario.state_dim());
        let len = plan.len() / dim;
        let last = &plan[(len - 1) * dim..];
        let success = self.is_success(achieved, last);
        let p = &self.params;
        match p.shaping {
            Shaping::Relaxed => {
                if success {
                    1.0
                } else {
                    self.relaxed_bonus(plan, achieved)
                }
            }
            Shaping::CutOff => {
                if success {
                    return 1.0;
                }
                let (k, d2) = nearest(plan, achieved);
                if d2.sqrt() > p.cutoff {
                    0.0
                } else {
                    self.gauss_bonus(k, d2, len)
                }
            }
            Shaping::Sum => {
                if success {
                    return 1.0;
                }
                let mut s = 0.0f32;
                for (k, state) in plan.chunks_exact(dim).enumerate() {
                    let d2 = sq_dist(state, achieved);
                    s += (k as f32 / len as f32) * (d2 * self.neg_inv_two_w2).exp();
                }
                p.scale * (2.0 / len as f32) * s
            }
            Shaping::BoxDistance => {
                if success {
                    return 1.0;
                }
                let (a, g) = if self.scenario.is_push() {
                    (&achieved[3..5], &last[3..5])
                } else {
                    (achieved, last)
                };
                -sq_dist(a, g).sqrt()
            }
            Shaping::Potential => {
                let sparse = if success { 1.0 } else { 0.0 };
                let phi_now = self.relaxed_bonus(plan, achieved);
                let phi_prev = prev.map_or(phi_now, |q| self.relaxed_bonus(plan, q));
                sparse + p.gamma * phi_now - phi_prev
            }
        }
    }

    /// Per-step rewards of a whole trajectory of achieved goals (T x D,
    /// row-major) under `plan`, written to `out` (length T). `initial` is the
    /// achieved goal before the first step (potential-based shaping only).
    pub fn episode_rewards(
        &self,
        plan: &[f32],
        initial: Option<&[f32]>,
        achieved: &[f32],
        out: &mut [f32],
    ) {
        let dim = self.scenario.state_dim();
        debug_assert_eq!(achieved.len(), out.len() * dim);
        let mut prev = initial;
        for (t, g) in achieved.chunks_exact(dim).enumerate() {
            out[t] = self.reward(plan, prev, g);
            prev = Some(g);
        }
    }
}

/// Success test of a scenario (see [`RewardFn::is_success`]).
#[inline]
pub fn is_success(scenario: Scenario, achieved: &[f32], plan_last: &[f32]) -> bool {
    if scenario.is_push() {
        let dx = achieved[3] - plan_last[3];
        let dy = achieved[4] - plan_last[4];
        (dx * dx + dy * dy).sqrt() < PUSH_SUCCESS_TOL
    } else {
        let dx = achieved[0] - plan_last[0];
        let dy = achieved[1] - plan_last[1];
        (dx * dx + dy * dy).sqrt() < MAZE_SUCCESS_TOL
    }
}

/// Squared Euclidean distance, summed in index order with fused
/// multiply-adds: `s = 0`, then `s = d.mul_add(d, s)` for each `d = a_i - b_i`.
///
/// `f32::mul_add` rounds once and is exact (IEEE fma) on every target; it is
/// one instruction where the CPU has FMA and a (correct, slower) libm call
/// where it has not. The relabelling kernels ([`crate::relabel::kernel`])
/// use the same fused operations in the same order, so they reproduce this
/// function bit for bit.
#[inline]
pub fn sq_dist(a: &[f32], b: &[f32]) -> f32 {
    let mut s = 0.0f32;
    for (x, y) in a.iter().zip(b) {
        let d = x - y;
        s = d.mul_add(d, s);
    }
    s
}

/// Index k* (0-based, first minimum on ties) and squared distance d*^2 of the
/// plan state nearest to `g`; D = g.len().
///
/// On x86-64 CPUs with FMA this runs a copy compiled with the `fma` target
/// feature, so `mul_add` is one instruction instead of a libm call; both
/// copies compute the same fused operations, so the result is identical.
#[inline]
pub fn nearest(plan: &[f32], g: &[f32]) -> (usize, f32) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports FMA, checked just above (std caches the answer).
            return unsafe { nearest_fma(plan, g) };
        }
    }
    nearest_generic(plan, g)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
unsafe fn nearest_fma(plan: &[f32], g: &[f32]) -> (usize, f32) {
    nearest_generic(plan, g)
}

#[inline(always)]
fn nearest_generic(plan: &[f32], g: &[f32]) -> (usize, f32) {
    let mut best = f32::INFINITY;
    let mut best_k = 0;
    for (k, state) in plan.chunks_exact(g.len()).enumerate() {
        let mut d2 = 0.0f32;
        for (x, y) in state.iter().zip(g) {
            let d = x - y;
            d2 = d.mul_add(d, d2);
        }
        if d2 < best {
            best = d2;
            best_k = k;
        }
    }
    (best_k, best)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line_plan(len: usize) -> Vec<f32> {
        // finger fixed, box moving from (0,0) to (1,0).
        (0..len)
            .flat_map(|k| {
                let x = k as f32 / (len - 1) as f32;
                [0.0, 0.0, 0.14, x, 0.0, 0.65]
            })
            .collect()
    }

    #[test]
    fn success_gives_exactly_one() {
        let r = RewardFn::published(Scenario::PushBasic);
        let plan = line_plan(50);
        let g = [0.3, 0.3, 0.14, 0.95, 0.02, 0.65];
        assert_eq!(r.reward(&plan, None, &g), 1.0);
        let g = [0.3, 0.3, 0.14, 0.85, 0.0, 0.65];
        assert!(r.reward(&plan, None, &g) < 1.0);
    }

    #[test]
    fn relaxed_matches_the_formula() {
        let r = RewardFn::published(Scenario::PushBasic);
        let plan = line_plan(50);
        let g = [0.0, 0.1, 0.14, 0.5, 0.0, 0.65];
        // nearest state: box x = 0.5 lies between k = 24 (0.4898) and 25 (0.5102);
        // both are equally far in exact arithmetic up to rounding: check against a direct computation.
        let (k, d2) = nearest(&plan, &g);
        let expect = 0.5 * (-(d2 as f64) / (2.0 * 0.25)).exp() * (k as f64 / 50.0);
        let got = r.reward(&plan, None, &g) as f64;
        assert!((got - expect).abs() < 1e-6, "{got} vs {expect}");
        assert!(k == 24 || k == 25);
    }

    #[test]
    fn ties_take_the_first_minimum() {
        let plan = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        // states 0 and 2 are the same point; state 1 and 3 too.
        let (k, d2) = nearest(&plan, &[0.9, 0.0]);
        assert_eq!((k, d2), (1, (1.0f32 - 0.9) * (1.0f32 - 0.9)));
        let (k, _) = nearest(&plan, &[0.0, 0.0]);
        assert_eq!(k, 0);
        let (k, _) = nearest(&plan, &[0.5, 0.0]);
        assert_eq!(k, 0, "equidistant states: the first wins");
    }

    #[test]
    fn maze_parameters_and_offset() {
        let r = RewardFn::published(Scenario::Maze);
        let plan = [0.1, 0.1, 0.5, 0.5, 0.9, 0.9];
        // exactly on state 0: bonus = 0.5 * 1 * (0.9 + 0) = 0.45
        assert!((r.reward(&plan, None, &[0.1, 0.1]) - 0.45).abs() < 1e-7);
        // on state 1: 0.5 * (0.9 + 1/3)
        assert!((r.reward(&plan, None, &[0.5, 0.5]) - 0.5 * (0.9 + 1.0 / 3.0)).abs() < 1e-6);
        assert_eq!(r.reward(&plan, None, &[0.9, 0.93]), 1.0);
        assert!(r.reward(&plan, None, &[0.9, 0.96]) < 1.0);
    }

    #[test]
    fn variants_behave() {
        let plan = line_plan(50);
        let mk = |shaping| {
            RewardFn::new(
                Scenario::PushBasic,
                RewardParams {
                    shaping,
                    ..RewardParams::published(Scenario::PushBasic)
                },
            )
            .unwrap()
        };
        let far = [0.0, 0.0, 0.14, 0.5, 1.0, 0.65];
        assert_eq!(mk(Shaping::CutOff).reward(&plan, None, &far), 0.0);
        assert!(mk(Shaping::Relaxed).reward(&plan, None, &far) > 0.0);
        let near = [0.0, 0.0, 0.14, 0.5, 0.1, 0.65];
        let s = mk(Shaping::Sum).reward(&plan, None, &near);
        assert!(s > 0.0 && s < 1.0);
        let bd = mk(Shaping::BoxDistance).reward(&plan, None, &near);
        assert!((bd + (0.25f32 + 0.01).sqrt()).abs() < 1e-6);
        let pot = mk(Shaping::Potential);
        let a = [0.0, 0.0, 0.14, 0.2, 0.0, 0.65];
        let b = [0.0, 0.0, 0.14, 0.4, 0.0, 0.65];
        assert!(
            pot.reward(&plan, Some(&a), &b) > 0.0,
            "moving along the plan is rewarded"
        );
        assert!(
            pot.reward(&plan, Some(&b), &a) < 0.0,
            "moving back is penalised"
        );
    }

    #[test]
    fn bad_params_are_rejected() {
        let mut p = RewardParams::published(Scenario::PushBasic);
        p.width = 0.0;
        let e = RewardFn::new(Scenario::PushBasic, p).unwrap_err();
        assert!(e.to_string().contains("reward.width"), "{e}");
        let mut p = RewardParams::published(Scenario::Maze);
        p.scale = 0.6;
        assert!(RewardFn::new(Scenario::Maze, p).is_err());
    }

    mod props {
        use super::*;
        use proptest::prelude::*;

        fn scenario() -> impl Strategy<Value = Scenario> {
            prop::sample::select(Scenario::ALL.to_vec())
        }

        proptest! {
            /// Shaping never reaches the goal reward: the bonus stays below 1,
            /// and every success scores exactly 1, for every shaping variant.
            #[test]
            fn bonus_below_one_and_success_exactly_one(
                sc in scenario(),
                len in 2usize..30,
                seed in any::<u64>(),
                shaping in prop::sample::select(vec![
                    Shaping::Relaxed, Shaping::CutOff, Shaping::Sum, Shaping::BoxDistance,
                ]),
                scale in 0.0f32..0.52,
                width in 0.01f32..2.0,
            ) {
                use rand::{Rng, SeedableRng};
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
                let dim = sc.state_dim();
                let plan: Vec<f32> = (0..len * dim).map(|_| rng.random_range(-1.5f32..1.5)).collect();
                let params = RewardParams {
                    shaping,
                    scale,
                    width,
                    offset: if sc.is_push() { 0.0 } else { 0.9 },
                    ..RewardParams::published(sc)
                };
                let r = RewardFn::new(sc, params).unwrap();
                let last = &plan[(len - 1) * dim..];
                for _ in 0..20 {
                    let mut g: Vec<f32> = (0..dim).map(|_| rng.random_range(-1.5f32..1.5)).collect();
                    if rng.random_bool(0.3) {
                        // Land near the goal.
                        for (gi, li) in g.iter_mut().zip(last) {
                            *gi = li + rng.random_range(-0.06f32..0.06);
                        }
                    }
                    let v = r.reward(&plan, None, &g);
                    if r.is_success(&g, last) {
                        prop_assert_eq!(v, 1.0);
                    } else {
                        prop_assert!(v < 1.0, "reward {} without success", v);
                        prop_assert!(r.relaxed_bonus(&plan, &g) < 1.0);
                    }
                }
            }
        }
    }
}
