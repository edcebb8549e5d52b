//! Replay strategies (reference section 3) and the compact relabelling they produce.

use crate::error::{Error, Result};
use crate::relabel::pool::PlanId;
use std::fmt;
use std::str::FromStr;

/// Index of a time step inside an episode in HER output (episodes have at
/// most 65,536 steps).
pub type StepIdx = u16;

/// How an episode is replayed.
///
/// Serde form (TOML/JSON), tagged by `kind`: `{ kind = "none" }`,
/// `{ kind = "uniform", n = 1000 }`, `{ kind = "biased", n = 100, m = 1000 }`,
/// `{ kind = "her", goals = "future", k = 5 }`. The text form
/// ([`FromStr`]/[`Display`](fmt::Display)) is `none`, `uni:1000`,
/// `bias:100:1000`, `her:future:5`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Strategy {
    /// Only the real experience; no relabelled copies.
    None,
    /// S^uni_n: n plans drawn uniformly (with replacement) from the pool, all kept.
    Uniform {
        /// Number of relabelled copies.
        n: usize,
    },
    /// S^bias_{n,m}: m plans drawn uniformly, the n with the largest distinct returns kept.
    Biased {
        /// Number of copies kept.
        n: usize,
        /// Number of candidates drawn.
        m: usize,
    },
    /// Hindsight experience replay with goals taken from the episode's achieved goals.
    Her {
        /// Where the goals come from.
        goals: HerGoals,
        /// Goals per transition (ignored by [`HerGoals::Final`], which gives one).
        k: usize,
    },
}

/// The HER goal-selection strategies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HerGoals {
    /// k steps drawn uniformly from t+1..=T-1 for transition t (none for the last).
    Future,
    /// k steps drawn uniformly from 0..=T-1.
    Episode,
    /// The last step T-1, once per transition.
    Final,
}

impl HerGoals {
    /// The name used in configs and the text form.
    pub fn name(self) -> &'static str {
        match self {
            HerGoals::Future => "future",
            HerGoals::Episode => "episode",
            HerGoals::Final => "final",
        }
    }
}

impl Strategy {
    /// The published L2E strategy, S^bias_{100,1000}.
    pub const PUBLISHED: Strategy = Strategy::Biased { n: 100, m: 1000 };

    /// The run configuration's `replay.strategy` value for this strategy
    /// (`none`, `uniform`, `bias`, `her-future`, `her-episode`, `her-final`).
    pub fn config_name(&self) -> &'static str {
        match self {
            Strategy::None => "none",
            Strategy::Uniform { .. } => "uniform",
            Strategy::Biased { .. } => "bias",
            Strategy::Her {
                goals: HerGoals::Future,
                ..
            } => "her-future",
            Strategy::Her {
                goals: HerGoals::Episode,
                ..
            } => "her-episode",
            Strategy::Her {
                goals: HerGoals::Final,
                ..
            } => "her-final",
        }
    }

    /// Relabelled transitions stored per real transition: n for plan replay,
    /// k for HER future and episode, 1 for HER final.
    pub fn copies_per_transition(&self) -> usize {
        match *self {
            Strategy::None => 0,
            Strategy::Uniform { n } | Strategy::Biased { n, .. } => n,
            Strategy::Her {
                goals: HerGoals::Final,
                ..
            } => 1,
            Strategy::Her { k, .. } => k,
        }
    }

    /// Checks the counts: n, m, and k (future, episode) must be at least 1.
    pub fn validate(&self) -> Result<()> {
        let positive = |field: &str, v: usize| {
            if v == 0 {
                Err(Error::invalid(field, "must be at least 1"))
            } else {
                Ok(())
            }
        };
        match *self {
            Strategy::None => Ok(()),
            Strategy::Uniform { n } => positive("replay.n", n),
            Strategy::Biased { n, m } => {
                positive("replay.n", n)?;
                positive("replay.m", m)
            }
            Strategy::Her {
                goals: HerGoals::Final,
                ..
            } => Ok(()),
            Strategy::Her { k, .. } => positive("replay.k", k),
        }
    }

    /// Whether this strategy draws plans from the pool.
    pub fn uses_plans(&self) -> bool {
        matches!(self, Strategy::Uniform { .. } | Strategy::Biased { .. })
    }
}

impl fmt::Display for Strategy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Strategy::None => f.write_str("none"),
            Strategy::Uniform { n } => write!(f, "uni:{n}"),
            Strategy::Biased { n, m } => write!(f, "bias:{n}:{m}"),
            Strategy::Her { goals, k } => write!(f, "her:{}:{k}", goals.name()),
        }
    }
}

impl FromStr for Strategy {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let bad = || {
            Error::invalid(
                "replay.strategy",
                format!("{s:?} is not none, uni:N, bias:N:M or her:future|episode|final:K"),
            )
        };
        let num = |v: &str| v.parse::<usize>().map_err(|_| bad());
        let parts: Vec<&str> = s.split(':').collect();
        let strategy = match parts.as_slice() {
            ["none"] => Strategy::None,
            ["uni", n] => Strategy::Uniform { n: num(n)? },
            ["bias", n, m] => Strategy::Biased {
                n: num(n)?,
                m: num(m)?,
            },
            ["her", g, k] => {
                let goals = match *g {
                    "future" => HerGoals::Future,
                    "episode" => HerGoals::Episode,
                    "final" => HerGoals::Final,
                    _ => return Err(bad()),
                };
                Strategy::Her { goals, k: num(k)? }
            }
            _ => return Err(bad()),
        };
        strategy.validate()?;
        Ok(strategy)
    }
}

/// What relabelling one episode produced: compact references, never copied
/// observations.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Relabelling {
    /// [`Strategy::None`]: nothing to add.
    None,
    /// S^uni or S^bias: the plans the episode is replayed with.
    Plans(PlanRelabelling),
    /// HER: (transition, goal step) pairs.
    Goals(GoalRelabelling),
}

impl Relabelling {
    /// Number of relabelled copies: plans (each a whole episode) or goal pairs (each one transition).
    pub fn len(&self) -> usize {
        match self {
            Relabelling::None => 0,
            Relabelling::Plans(p) => p.plan_ids.len(),
            Relabelling::Goals(g) => g.pairs.len(),
        }
    }

    /// Whether nothing was relabelled.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The plans kept for one episode, with their rewards.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlanRelabelling {
    /// Number of steps T of the episode.
    pub steps: usize,
    /// Ids (in the pool) of the kept plans. S^uni: in draw order (may repeat);
    /// S^bias: in ascending candidate order.
    pub plan_ids: Vec<PlanId>,
    /// Return of each kept plan: its T rewards summed in step order in f64.
    pub returns: Vec<f64>,
    /// Rewards, `plan_ids.len()` rows of T (row i belongs to `plan_ids[i]`);
    /// row i, step t is the reward of reaching achieved goal t under that plan.
    pub rewards: Vec<f32>,
}

impl PlanRelabelling {
    /// The T rewards of the i-th kept plan.
    pub fn rewards_of(&self, i: usize) -> &[f32] {
        &self.rewards[i * self.steps..(i + 1) * self.steps]
    }
}

/// A HER relabelled transition: transition `transition` of the episode with
/// the goal set to the achieved goal after step `goal`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct GoalPair {
    /// Index t of the transition (s_t, a_t, s_t+1).
    pub transition: StepIdx,
    /// Step whose achieved goal becomes the goal.
    pub goal: StepIdx,
}

/// The goal pairs of one episode, grouped by transition in ascending order.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct GoalRelabelling {
    /// Number of steps T of the episode.
    pub steps: usize,
    /// The pairs.
    pub pairs: Vec<GoalPair>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_form_round_trips_and_rejects() {
        for s in [
            "none",
            "uni:1000",
            "bias:100:1000",
            "her:future:5",
            "her:final:1",
        ] {
            let st: Strategy = s.parse().unwrap();
            assert_eq!(st.to_string(), s);
        }
        assert_eq!(
            "bias:10:100".parse::<Strategy>().unwrap(),
            Strategy::Biased { n: 10, m: 100 }
        );
        for s in ["", "bias:10", "uni:x", "her:past:3", "bias:1:2:3"] {
            let e = s.parse::<Strategy>().unwrap_err();
            assert!(e.to_string().contains("replay.strategy"), "{e}");
        }
        let e = "bias:0:100".parse::<Strategy>().unwrap_err();
        assert_eq!(e, Error::invalid("replay.n", "must be at least 1"));
        assert!("her:future:0".parse::<Strategy>().is_err());
        assert!("her:final:0".parse::<Strategy>().is_ok(), "final ignores k");
    }

    #[test]
    fn serde_form() {
        let s: Strategy = serde_json::from_str(r#"{"kind":"biased","n":100,"m":1000}"#).unwrap();
        assert_eq!(s, Strategy::Biased { n: 100, m: 1000 });
        let s: Strategy = toml::from_str("kind = \"her\"\ngoals = \"future\"\nk = 5").unwrap();
        assert_eq!(
            s,
            Strategy::Her {
                goals: HerGoals::Future,
                k: 5
            }
        );
        let s: Strategy = serde_json::from_str(r#"{"kind":"none"}"#).unwrap();
        assert_eq!(s, Strategy::None);
        let j = serde_json::to_string(&Strategy::Uniform { n: 3 }).unwrap();
        assert_eq!(j, r#"{"kind":"uniform","n":3}"#);
        assert!(serde_json::from_str::<Strategy>(r#"{"kind":"uniform","n":3,"m":4}"#).is_err());
    }

    #[test]
    fn relabelling_serialises() {
        let plans = Relabelling::Plans(PlanRelabelling {
            steps: 2,
            plan_ids: vec![4],
            returns: vec![0.75],
            rewards: vec![0.25, 0.5],
        });
        let goals = Relabelling::Goals(GoalRelabelling {
            steps: 3,
            pairs: vec![GoalPair {
                transition: 0,
                goal: 2,
            }],
        });
        for r in [plans, goals, Relabelling::None] {
            let j = serde_json::to_string(&r).unwrap();
            assert_eq!(serde_json::from_str::<Relabelling>(&j).unwrap(), r, "{j}");
        }
    }
}
