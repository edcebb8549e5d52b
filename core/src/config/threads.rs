//! How a local cluster splits the machine's cores between the learner's compute threads and the other services.

use super::sections::ClusterConfig;

/// The learner's threads and what the rest of the machine is left for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ThreadSplit {
    /// Cores of the machine.
    pub cores: usize,
    /// Compute threads of the learner (`sac.threads`).
    pub learner: usize,
    /// Cores left to the actors (one each, as far as they go).
    pub actors: usize,
    /// Cores left to the planner, the replay shards and the evaluator.
    pub services: usize,
}

impl ThreadSplit {
    /// The split for a cluster on `cores` cores: every actor process keeps a
    /// core (its environments step on one thread), the planner, shards and
    /// evaluator share one more, and the learner takes what is left, at least
    /// one thread. The rate limiter ties every environment step to a gradient
    /// step, so neither side may starve the other: on 2 cores with one actor
    /// the learner gets 1 thread (docs/benchmarks.md: the cluster at 71-75 %
    /// of the learner alone; 2 threads in a cluster not yet measured).
    pub fn for_cluster(cores: usize, cluster: &ClusterConfig) -> Self {
        let cores = cores.max(1);
        let services = 1;
        let actors = cluster.actors.min(cores.saturating_sub(1));
        let learner = cores.saturating_sub(actors + services).max(1);
        Self {
            cores,
            learner,
            actors,
            services,
        }
    }

    /// One line for the user: `learner 1 thread, actors 1 core, services 1 (2 cores)`.
    pub fn describe(&self) -> String {
        format!(
            "learner {} thread{}, actors {} core{}, planner/replay/evaluator {} ({} cores)",
            self.learner,
            if self.learner == 1 { "" } else { "s" },
            self.actors,
            if self.actors == 1 { "" } else { "s" },
            self.services,
            self.cores
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cluster(actors: usize) -> ClusterConfig {
        ClusterConfig {
            replay_shards: 1,
            actors,
            envs_per_actor: 4,
            planner_workers: 1,
            evaluator: true,
            host: "127.0.0.1".into(),
        }
    }

    #[test]
    fn the_learner_keeps_at_least_one_thread() {
        assert_eq!(ThreadSplit::for_cluster(2, &cluster(1)).learner, 1);
        assert_eq!(ThreadSplit::for_cluster(2, &cluster(4)).learner, 1);
        assert_eq!(ThreadSplit::for_cluster(1, &cluster(1)).learner, 1);
        assert_eq!(ThreadSplit::for_cluster(0, &cluster(1)).cores, 1);
    }

    #[test]
    fn larger_machines_give_the_learner_the_rest() {
        let s = ThreadSplit::for_cluster(16, &cluster(4));
        assert_eq!((s.learner, s.actors, s.services), (11, 4, 1));
        assert_eq!(s.learner + s.actors + s.services, 16);
        assert!(
            s.describe().contains("learner 11 threads"),
            "{}",
            s.describe()
        );
    }
}
