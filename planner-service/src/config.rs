//! The planner service's configuration: the run configuration plus service limits, and the per-scenario defaults it implies.

use crate::error::{Error, Result};
use l2e_core::config::RunConfig;
use l2e_planning::{DEFAULT_MAX_PLAN_LEN, PlanDefaults};
use std::time::Duration;

/// Default largest number of problems in one PlanBatch call: with the slowest
/// problem (an unsolvable maze, all RRT* iterations) about 2.5 ms on one
/// worker, one call is at most about 0.6 s of work.
pub const DEFAULT_MAX_BATCH: usize = 256;
/// Default largest response of one call: every plan's states and encoding.
pub const DEFAULT_MAX_RESPONSE_BYTES: usize = 16 << 20;
/// Problems of one call handed to the workers at a time: calls take turns
/// chunk by chunk, so a single plan waits for at most one chunk of another
/// call's batch, not for all of it.
pub const FAIR_CHUNK_PER_WORKER: usize = 2;
/// Default time in-flight calls get to finish after shutdown begins.
pub const DEFAULT_DRAIN_TIMEOUT: Duration = Duration::from_secs(10);

/// Everything `run` needs: the run configuration and the service's limits.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerConfig {
    /// The run configuration (its digest is reported by Status).
    pub run: RunConfig,
    /// Worker threads that plan (default `cluster.planner_workers`).
    pub workers: usize,
    /// Largest number of problems in one PlanBatch call.
    pub max_batch: usize,
    /// Largest plan length L a problem may ask for.
    pub max_plan_len: usize,
    /// Largest response of one call, in bytes (plans' states and encodings).
    pub max_response_bytes: usize,
    /// After shutdown begins, connections still open after this long are
    /// closed (a client that never answers the server's GOAWAY would
    /// otherwise hold the shutdown up).
    pub drain_timeout: Duration,
    /// TLS and the token check of the server (default: plain).
    pub security: l2e_runtime::security::ServerSecurity,
}

impl PlannerConfig {
    /// The service configuration of a run: `cluster.planner_workers` workers and the default limits.
    pub fn new(run: RunConfig) -> Self {
        PlannerConfig {
            workers: run.cluster().planner_workers,
            run,
            max_batch: DEFAULT_MAX_BATCH,
            max_plan_len: DEFAULT_MAX_PLAN_LEN,
            max_response_bytes: DEFAULT_MAX_RESPONSE_BYTES,
            drain_timeout: DEFAULT_DRAIN_TIMEOUT,
            security: l2e_runtime::security::ServerSecurity::plain(),
        }
    }

    /// Checks the limits.
    pub fn validate(&self) -> Result<()> {
        let minimum = [
            ("--workers", self.workers, 1),
            ("--max-batch", self.max_batch, 1),
            ("max_plan_len", self.max_plan_len, 2),
            ("--max-response-bytes", self.max_response_bytes, 1024),
        ];
        match minimum.iter().find(|(_, v, min)| v < min) {
            Some((name, _, min)) => Err(Error::Config {
                reason: format!("{name} must be >= {min}"),
            }),
            None => Ok(()),
        }
    }

    /// The defaults and bounds problems are validated and planned with.
    pub fn defaults(&self) -> PlanDefaults<'_> {
        PlanDefaults {
            run: &self.run,
            max_plan_len: self.max_plan_len,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use l2e_core::Scenario;
    use l2e_core::encoder::Encoding;

    #[test]
    fn defaults_follow_the_run_for_its_scenario() {
        let mut run = RunConfig::default_for(Scenario::PushBasic);
        run.apply_override("plan.length", "12").unwrap();
        run.apply_override("plan.encoding", "none").unwrap();
        let c = PlannerConfig::new(run);
        assert_eq!(c.workers, 2);
        assert!(c.validate().is_ok());
        let d = c.defaults();
        assert_eq!(d.max_plan_len, c.max_plan_len);
        assert_eq!(d.default_len(Scenario::PushBasic), 12);
        assert_eq!(d.default_len(Scenario::PushObstacle), 100);
        assert_eq!(d.default_len(Scenario::Maze), 20);
        assert_eq!(d.default_keyframes(Scenario::PushObstacle), 1);
        assert_eq!(d.encoding(Scenario::PushBasic), (Encoding::None, false));
        assert_eq!(
            d.encoding(Scenario::PushObstacle),
            (Encoding::Analytical, false)
        );
        assert_eq!(d.encoding(Scenario::Maze), (Encoding::None, false));
        let bad = PlannerConfig { max_batch: 0, ..c };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("--max-batch")
        );
    }
}
