//! Property tests of the relabelling invariants (proptest).

use super::{
    HerGoals, KernelKind, PlanId, PlanPool, Relabeler, Relabelling, her_pairs, select_biased,
};
use crate::reward::{RewardFn, RewardParams, Shaping};
use crate::scenario::Scenario;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A random episode and pool: (scenario, plan length, achieved, plans), with
/// some steps placed on a plan's goal so that successes occur.
fn episode() -> impl Strategy<Value = (Scenario, usize, Vec<f32>, Vec<Vec<f32>>)> {
    (0usize..3, 2usize..40, 1usize..70, 1usize..6, 1usize..12).prop_flat_map(
        |(s, l, t, p, every)| {
            let scenario = Scenario::ALL[s];
            let d = scenario.state_dim();
            // continuous values, and a coarse grid that makes equal distances (ties) common
            let v = prop_oneof![
                (-1.3f32..1.3).boxed(),
                (-5i8..=5).prop_map(|i| f32::from(i) * 0.25).boxed()
            ];
            (
                Just(scenario),
                Just(l),
                prop::collection::vec(v.clone(), t * d),
                prop::collection::vec(prop::collection::vec(v, l * d), p),
                prop::collection::vec(any::<bool>(), t),
            )
                .prop_map(move |(scenario, l, mut ach, plans, on_goal)| {
                    for (t, &g) in on_goal.iter().enumerate() {
                        if g && t % every == 0 {
                            let goal = &plans[t % plans.len()][(l - 1) * d..];
                            ach[t * d..(t + 1) * d].copy_from_slice(goal);
                        }
                    }
                    (scenario, l, ach, plans)
                })
        },
    )
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn kernels_equal_the_reward_function((scenario, l, ach, plans) in episode(), cut in any::<bool>()) {
        let shaping = if cut { Shaping::CutOff } else { Shaping::Relaxed };
        let rf = RewardFn::new(scenario, RewardParams { shaping, ..RewardParams::published(scenario) }).unwrap();
        let pool = PlanPool::from_plans(scenario, l, &plans).unwrap();
        let ids: Vec<PlanId> = pool.ids().collect();
        let d = scenario.state_dim();
        for kind in KernelKind::available() {
            let mut rl = Relabeler::with_kernel(rf, kind).unwrap();
            let returns = rl.candidate_returns(&ach, &pool, &ids).unwrap().to_vec();
            for (i, plan) in plans.iter().enumerate() {
                let want: Vec<f32> = ach.chunks_exact(d).map(|g| rf.reward(plan, None, g)).collect();
                prop_assert_eq!(bits(rl.candidate_rewards(i)), bits(&want), "{:?} plan {}", kind, i);
                let ret = want.iter().fold(0.0f64, |s, &r| s + f64::from(r));
                prop_assert_eq!(returns[i].to_bits(), ret.to_bits());
            }
        }
    }

    #[test]
    fn select_biased_follows_the_rule(
        returns in prop::collection::vec((0u8..8).prop_map(f64::from), 0..40),
        n in 1usize..45,
    ) {
        let keep = select_biased(&returns, n);
        let m = returns.len();
        prop_assert_eq!(keep.len(), n.min(m));
        prop_assert!(keep.windows(2).all(|w| w[0] < w[1]), "ascending, no repeats");
        let mut distinct: Vec<f64> = returns.clone();
        distinct.sort_by(|a, b| b.total_cmp(a));
        distinct.dedup();
        if m <= n {
            prop_assert_eq!(keep, (0..m).collect::<Vec<_>>());
        } else if distinct.len() >= n {
            // the n largest distinct values, each at its first occurrence
            let mut want: Vec<usize> = distinct[..n]
                .iter()
                .map(|v| returns.iter().position(|r| r == v).unwrap())
                .collect();
            want.sort_unstable();
            prop_assert_eq!(keep, want);
        } else {
            // the n largest returns; at the boundary value, the lowest indices
            let mut sorted = returns.clone();
            sorted.sort_by(|a, b| b.total_cmp(a));
            let mut kept: Vec<f64> = keep.iter().map(|&i| returns[i]).collect();
            kept.sort_by(|a, b| b.total_cmp(a));
            prop_assert_eq!(&kept, &sorted[..n].to_vec());
            let edge = sorted[n - 1];
            for i in 0..m {
                if returns[i] == edge && !keep.contains(&i) {
                    prop_assert!(keep.iter().filter(|&&j| returns[j] == edge).all(|&j| j < i));
                }
            }
        }
    }

    #[test]
    fn plan_strategies_sizes_and_ids(
        (scenario, l, ach, plans) in episode(),
        n in 1usize..30,
        m in 1usize..60,
        seed in any::<u64>(),
    ) {
        let pool = PlanPool::from_plans(scenario, l, &plans).unwrap();
        let mut rl = Relabeler::new(RewardFn::published(scenario));
        let steps = ach.len() / scenario.state_dim();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let Relabelling::Plans(u) = rl.relabel(super::Strategy::Uniform { n }, &ach, &pool, &mut rng).unwrap() else {
            panic!("plans expected")
        };
        prop_assert_eq!(u.plan_ids.len(), n);
        prop_assert!(u.plan_ids.iter().all(|&id| pool.contains(id)));
        prop_assert_eq!((u.returns.len(), u.rewards.len()), (n, n * steps));
        let Relabelling::Plans(b) = rl.relabel(super::Strategy::Biased { n, m }, &ach, &pool, &mut rng).unwrap() else {
            panic!("plans expected")
        };
        prop_assert_eq!(b.plan_ids.len(), n.min(m));
        prop_assert_eq!(b.rewards.len(), n.min(m) * steps);
        prop_assert!(b.plan_ids.iter().all(|&id| pool.contains(id)));
        // rewards and returns match the plans they are reported for
        for (i, &id) in b.plan_ids.iter().enumerate() {
            let mut out = vec![0.0; steps];
            let ret = rl.plan_rewards(&ach, pool.get(id).unwrap(), &mut out).unwrap();
            prop_assert_eq!(b.rewards_of(i), &out[..]);
            prop_assert_eq!(b.returns[i], ret);
        }
        // same seed, same output
        let again = |s| rl.clone().relabel(s, &ach, &pool, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        let s = super::Strategy::Biased { n, m };
        prop_assert_eq!(again(s), again(s));
    }

    #[test]
    fn her_goals_are_in_range(steps in 1usize..300, k in 1usize..8, seed in any::<u64>()) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let f = her_pairs(HerGoals::Future, k, steps, &mut rng).unwrap();
        prop_assert_eq!(f.pairs.len(), (steps - 1) * k);
        prop_assert!(f.pairs.iter().all(|p| p.goal > p.transition && (p.goal as usize) < steps));
        prop_assert!(f.pairs.windows(2).all(|w| w[0].transition <= w[1].transition));
        let e = her_pairs(HerGoals::Episode, k, steps, &mut rng).unwrap();
        prop_assert_eq!(e.pairs.len(), steps * k);
        prop_assert!(e.pairs.iter().all(|p| (p.goal as usize) < steps));
        let fin = her_pairs(HerGoals::Final, k, steps, &mut rng).unwrap();
        prop_assert_eq!(fin.pairs.len(), steps);
        prop_assert!(fin.pairs.iter().enumerate().all(|(t, p)| p.transition as usize == t && p.goal as usize == steps - 1));
    }
}
