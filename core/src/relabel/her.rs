//! Hindsight experience replay goal selection: (transition, goal step) pairs.
//!
//! Step t's achieved goal is the one measured after transition t. Pairs come
//! grouped by transition in ascending order; each transition's draws are made
//! in turn from the one rng, so a seed fixes the output.

use crate::error::{Error, Result};
use crate::relabel::strategy::{GoalPair, GoalRelabelling, HerGoals, StepIdx};
use crate::reward::is_success;
use crate::scenario::Scenario;
use rand::Rng;

/// Most steps an episode may have for HER (the step index type's range).
pub const MAX_HER_STEPS: usize = StepIdx::MAX as usize + 1;

/// The HER pairs of an episode of `steps` steps.
///
/// - future: for transition t, `k` goal steps drawn uniformly with replacement
///   from t+1..=T-1 (strictly later achieved goals); the last transition has none;
/// - episode: `k` goal steps drawn uniformly from 0..=T-1;
/// - final: one pair (t, T-1) per transition; `k` is ignored.
pub fn her_pairs<R: Rng + ?Sized>(
    goals: HerGoals,
    k: usize,
    steps: usize,
    rng: &mut R,
) -> Result<GoalRelabelling> {
    if steps == 0 {
        return Err(Error::invalid("achieved", "the episode has no steps"));
    }
    if steps > MAX_HER_STEPS {
        return Err(Error::invalid(
            "achieved",
            format!("{steps} steps exceed the {MAX_HER_STEPS} a HER step index holds"),
        ));
    }
    if k == 0 && goals != HerGoals::Final {
        return Err(Error::invalid("replay.k", "must be at least 1"));
    }
    let per = if goals == HerGoals::Final { 1 } else { k };
    let mut pairs = Vec::with_capacity(steps.saturating_mul(per).min(1 << 24));
    // `steps <= MAX_HER_STEPS`, so every index below fits a StepIdx.
    let idx = |v: usize| v as StepIdx;
    for t in 0..steps {
        match goals {
            HerGoals::Future => {
                if t + 1 < steps {
                    for _ in 0..k {
                        let g = rng.random_range(t + 1..steps);
                        pairs.push(GoalPair {
                            transition: idx(t),
                            goal: idx(g),
                        });
                    }
                }
            }
            HerGoals::Episode => {
                for _ in 0..k {
                    let g = rng.random_range(0..steps);
                    pairs.push(GoalPair {
                        transition: idx(t),
                        goal: idx(g),
                    });
                }
            }
            HerGoals::Final => pairs.push(GoalPair {
                transition: idx(t),
                goal: idx(steps - 1),
            }),
        }
    }
    Ok(GoalRelabelling { steps, pairs })
}

/// Whether the relabelled transition reaches its goal (the HER binary
/// reward's success): the achieved goal after `pair.transition` against the
/// one after `pair.goal`, with the scenario's success test (pushing: box x, y
/// within 0.1; maze: position within 0.05). `achieved` is T x D row-major.
pub fn goal_reached(scenario: Scenario, achieved: &[f32], pair: GoalPair) -> bool {
    let d = scenario.state_dim();
    let (t, g) = (pair.transition as usize, pair.goal as usize);
    is_success(
        scenario,
        &achieved[t * d..(t + 1) * d],
        &achieved[g * d..(g + 1) * d],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn future_is_strictly_later_and_last_gets_none() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let r = her_pairs(HerGoals::Future, 4, 10, &mut rng).unwrap();
        assert_eq!(r.pairs.len(), 9 * 4);
        assert!(r.pairs.iter().all(|p| p.goal > p.transition && p.goal < 10));
        assert!(r.pairs.iter().all(|p| p.transition != 9));
        let r = her_pairs(HerGoals::Future, 4, 1, &mut rng).unwrap();
        assert!(r.pairs.is_empty());
    }

    #[test]
    fn episode_and_final() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let r = her_pairs(HerGoals::Episode, 3, 7, &mut rng).unwrap();
        assert_eq!(r.pairs.len(), 21);
        assert!(r.pairs.iter().all(|p| p.goal < 7));
        let r = her_pairs(HerGoals::Final, 10, 7, &mut rng).unwrap();
        let want: Vec<GoalPair> = (0..7)
            .map(|t| GoalPair {
                transition: t,
                goal: 6,
            })
            .collect();
        assert_eq!(r.pairs, want);
    }

    #[test]
    fn validates() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        assert!(her_pairs(HerGoals::Future, 1, 0, &mut rng).is_err());
        assert!(her_pairs(HerGoals::Episode, 0, 5, &mut rng).is_err());
        let e = her_pairs(HerGoals::Final, 1, MAX_HER_STEPS + 1, &mut rng).unwrap_err();
        assert!(e.to_string().contains("65536"), "{e}");
        assert!(her_pairs(HerGoals::Final, 1, MAX_HER_STEPS, &mut rng).is_ok());
    }

    #[test]
    fn goal_reached_uses_the_box() {
        let ach = [
            0.0, 0.0, 0.14, 0.5, 0.5, 0.65, 1.0, 1.0, 0.14, 0.55, 0.5, 0.65,
        ];
        let p = GoalPair {
            transition: 0,
            goal: 1,
        };
        assert!(goal_reached(Scenario::PushBasic, &ach, p));
        let ach = [0.0, 0.0, 0.1, 0.0];
        assert!(!goal_reached(Scenario::Maze, &ach, p));
    }
}
