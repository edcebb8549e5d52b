//! The actor's configuration: the run configuration plus the process's id, endpoints, weight source, mode and limits, validated once.

use crate::error::{Error, Result};
use l2e_core::config::RunConfig;
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::Arc;
use std::time::Duration;

/// Default bound of the episode spool (finished episodes not yet acknowledged).
pub const DEFAULT_SPOOL_EPISODES: usize = 1024;
/// Default deadline of one unary RPC (PlanBatch, Status).
pub const DEFAULT_RPC_TIMEOUT: Duration = Duration::from_secs(30);
/// Default time the spool gets to drain after shutdown begins or the step limit is reached.
pub const DEFAULT_DRAIN_TIMEOUT: Duration = Duration::from_secs(10);
/// Default interval between the evaluator's polls of the shards' Status.
pub const DEFAULT_EVAL_POLL: Duration = Duration::from_millis(500);

/// Where the policy weights come from.
#[derive(Debug, Clone, PartialEq)]
pub enum WeightsSource {
    /// The learner's iceoryx2 service on this host (`l2e_runtime::weights_bus`), named after `run.name`.
    Shm,
    /// The learner's `SubscribeWeights` stream at this endpoint (other hosts).
    Grpc(String),
    /// A policy export read once from a file (evaluating a saved policy).
    File(PathBuf),
    /// Fixed safetensors bytes given in process (benchmarks, tests).
    Static(Arc<Vec<u8>>),
    /// No weights: uniform random actions throughout.
    None,
}

impl FromStr for WeightsSource {
    type Err = Error;

    /// `shm`, `grpc://HOST:PORT`, `file:PATH` or `none`.
    fn from_str(s: &str) -> Result<Self> {
        if s == "shm" {
            Ok(WeightsSource::Shm)
        } else if s == "none" {
            Ok(WeightsSource::None)
        } else if let Some(addr) = s.strip_prefix("grpc://") {
            if addr.is_empty() {
                return Err(Error::invalid("weights", "grpc:// needs HOST:PORT"));
            }
            Ok(WeightsSource::Grpc(addr.to_owned()))
        } else if let Some(path) = s.strip_prefix("file:") {
            Ok(WeightsSource::File(PathBuf::from(path)))
        } else {
            Err(Error::invalid(
                "weights",
                format!("{s:?} is not shm, grpc://HOST:PORT, file:PATH or none"),
            ))
        }
    }
}

/// What the process does with its environments.
#[derive(Debug, Clone, PartialEq)]
pub enum Mode {
    /// A training actor: exploring policy, every finished episode streamed to its shard.
    Train,
    /// An evaluator: the deterministic policy every `run.eval_interval`
    /// environment steps (as the shards count them); rows appended to `curve`.
    Evaluate {
        /// The learning-curve CSV file.
        curve: PathBuf,
    },
}

/// Everything [`crate::runtime::run`] needs.
#[derive(Debug, Clone, PartialEq)]
pub struct ActorConfig {
    /// The run configuration (scenario, env, plan, sac, cluster, run.seed).
    pub run: RunConfig,
    /// The actor's id: first half of its episodes' idempotency keys, input of
    /// its shard choice and of its seeds. Letters, digits, `.`, `_`, `-`.
    pub actor_id: String,
    /// The planner endpoint (`host:port` or URL).
    pub planner: String,
    /// The replay shards' endpoints, shard 0 first.
    pub replay: Vec<String>,
    /// The shard this actor's episodes go to; `None`: a hash of its id
    /// ([`ActorConfig::shard`]). Replicas with ordinals (a StatefulSet) set
    /// `ordinal % K` so that shards get actors evenly.
    pub shard: Option<usize>,
    /// The agent of the run's group this actor runs (0 to `run.agents - 1`):
    /// its weights, its episodes' table and its seeds (`run.seed + agent`).
    pub agent: u32,
    /// Where weights come from.
    pub weights: WeightsSource,
    /// Training actor or evaluator.
    pub mode: Mode,
    /// Stop after this many environment steps: the actor's own steps when
    /// training, the shards' count when evaluating (after a last evaluation).
    pub max_env_steps: Option<u64>,
    /// Most finished episodes waiting for an acknowledgement; when full the actor stops stepping.
    pub spool_episodes: usize,
    /// Deadline of one unary RPC.
    pub rpc_timeout: Duration,
    /// Time the spool gets to drain at the end.
    pub drain_timeout: Duration,
    /// Interval of the evaluator's Status polls.
    pub eval_poll: Duration,
    /// Step the M environments on the rayon pool.
    pub parallel_envs: bool,
    /// TLS and token of the Agent status server, and (its client side) of
    /// the calls to the planner, the shards and the learner.
    pub security: l2e_runtime::security::ServerSecurity,
}

impl ActorConfig {
    /// A training actor with the defaults.
    pub fn new(
        run: RunConfig,
        actor_id: impl Into<String>,
        planner: impl Into<String>,
        replay: Vec<String>,
    ) -> Self {
        ActorConfig {
            run,
            actor_id: actor_id.into(),
            planner: planner.into(),
            replay,
            shard: None,
            agent: 0,
            weights: WeightsSource::Shm,
            mode: Mode::Train,
            max_env_steps: None,
            spool_episodes: DEFAULT_SPOOL_EPISODES,
            rpc_timeout: DEFAULT_RPC_TIMEOUT,
            drain_timeout: DEFAULT_DRAIN_TIMEOUT,
            eval_poll: DEFAULT_EVAL_POLL,
            parallel_envs: false,
            security: l2e_runtime::security::ServerSecurity::plain(),
        }
    }

    /// The shard of this actor's episodes: the one given, else the hash of its id.
    pub fn shard(&self) -> usize {
        self.shard
            .unwrap_or_else(|| crate::runtime::keys::shard_for(&self.actor_id, self.replay.len()))
    }

    /// The seed of everything random this actor does: its agent's seed
    /// (`run.seed + agent`), so that agent `g` of a group explores and is
    /// evaluated as a one-agent run of seed `run.seed + g` would be.
    pub fn seed(&self) -> u64 {
        self.run.run().agent_seed(self.agent as usize)
    }

    /// Whether this is an evaluator.
    pub fn is_evaluator(&self) -> bool {
        matches!(self.mode, Mode::Evaluate { .. })
    }

    /// Checks what the run configuration does not cover; errors name the flag.
    pub fn validate(&self) -> Result<()> {
        let id = &self.actor_id;
        if id.is_empty() || id.len() > 128 {
            return Err(Error::invalid("id", "must have 1 to 128 characters"));
        }
        if let Some(c) = id
            .chars()
            .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-')))
        {
            return Err(Error::invalid(
                "id",
                format!("{id:?} has {c:?}; use letters, digits, '.', '_' and '-'"),
            ));
        }
        if self.planner.trim().is_empty() {
            return Err(Error::invalid("planner", "is empty"));
        }
        if self.replay.is_empty() || self.replay.iter().any(|r| r.trim().is_empty()) {
            return Err(Error::invalid(
                "replay",
                "needs one non-empty endpoint per shard",
            ));
        }
        if let Some(k) = self.shard.filter(|&k| k >= self.replay.len()) {
            return Err(Error::invalid(
                "shard",
                format!(
                    "{k} is not a shard of --replay ({} endpoints)",
                    self.replay.len()
                ),
            ));
        }
        if self.agent as usize >= self.run.run().agents {
            return Err(Error::invalid(
                "agent",
                format!(
                    "{} is not an agent of the run (run.agents is {})",
                    self.agent,
                    self.run.run().agents
                ),
            ));
        }
        if self.spool_episodes == 0 {
            return Err(Error::invalid("spool-episodes", "must be >= 1"));
        }
        if self.run.cluster().envs_per_actor == 0 {
            return Err(Error::invalid("cluster.envs_per_actor", "must be >= 1"));
        }
        // an evaluator's limit is the shards' count: 0 evaluates once, now, and exits
        if self.max_env_steps == Some(0) && !self.is_evaluator() {
            return Err(Error::invalid("max-env-steps", "must be >= 1"));
        }
        if self.is_evaluator() && self.run.run().eval_episodes == 0 {
            return Err(Error::invalid("run.eval_episodes", "must be >= 1"));
        }
        if self.is_evaluator() && self.run.run().eval_interval == 0 {
            return Err(Error::invalid("run.eval_interval", "must be >= 1"));
        }
        for (name, d) in [
            ("rpc-timeout", self.rpc_timeout),
            ("eval-poll", self.eval_poll),
        ] {
            if d.is_zero() {
                return Err(Error::invalid(name, "must be positive"));
            }
        }
        Ok(())
    }

    /// The instance name in Status and logs (`actor-ID` or `evaluator-ID`).
    pub fn instance(&self) -> String {
        let role = if self.is_evaluator() {
            "evaluator"
        } else {
            "actor"
        };
        format!("{role}-{}", self.actor_id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use l2e_core::Scenario;

    #[test]
    fn weight_sources_parse_and_bad_ones_are_named() {
        assert_eq!("shm".parse::<WeightsSource>().unwrap(), WeightsSource::Shm);
        assert_eq!(
            "grpc://h:5".parse::<WeightsSource>().unwrap(),
            WeightsSource::Grpc("h:5".into())
        );
        assert_eq!(
            "file:/x.st".parse::<WeightsSource>().unwrap(),
            WeightsSource::File("/x.st".into())
        );
        let e = "tcp://h".parse::<WeightsSource>().unwrap_err().to_string();
        assert!(e.contains("weights"), "{e}");
    }

    #[test]
    fn an_explicit_shard_is_used_and_must_exist() {
        let run = RunConfig::default_for(Scenario::Maze);
        let mut c = ActorConfig::new(run, "a-1", "h:1", vec!["h:2".into(), "h:3".into()]);
        assert_eq!(c.shard(), crate::runtime::keys::shard_for("a-1", 2));
        for k in 0..2 {
            c.shard = Some(k);
            c.validate().unwrap();
            assert_eq!(c.shard(), k);
        }
        c.shard = Some(2);
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("shard") && e.contains("2 endpoints"), "{e}");
    }

    #[test]
    fn validation_names_the_flag() {
        let run = RunConfig::default_for(Scenario::Maze);
        let mut c = ActorConfig::new(run, "a-1", "h:1", vec!["h:2".into()]);
        c.validate().unwrap();
        c.actor_id = "a b".into();
        assert!(c.validate().unwrap_err().to_string().contains("invalid id"));
        c.actor_id = "a".into();
        c.replay.clear();
        assert!(c.validate().unwrap_err().to_string().contains("replay"));
        c.replay = vec!["h:2".into()];
        c.spool_episodes = 0;
        assert!(c.validate().unwrap_err().to_string().contains("spool"));
    }
}
