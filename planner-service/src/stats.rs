//! Lock-free service counters and the histogram of per-problem planning time ([`Latency`]), for Status.

use l2e_runtime::latency::Latency;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::Duration;

/// Counters of the planner service since start.
#[derive(Debug, Default)]
pub struct Stats {
    /// Plan and PlanBatch calls answered (rejected ones included).
    pub requests: AtomicU64,
    /// Calls rejected as a whole (INVALID_ARGUMENT).
    pub invalid_requests: AtomicU64,
    /// Problems planned (plans and failures).
    pub problems: AtomicU64,
    /// Plans produced.
    pub plans_served: AtomicU64,
    /// Valid problems that produced an error instead of a plan (no RRT* path, no plan clear of the bar).
    pub failures: AtomicU64,
    /// Time to plan one problem, on a worker.
    pub latency: Latency,
}

impl Stats {
    /// Records one planned problem.
    pub fn record_problem(&self, took: Duration, ok: bool) {
        self.problems.fetch_add(1, Relaxed);
        if ok {
            self.plans_served.fetch_add(1, Relaxed);
        } else {
            self.failures.fetch_add(1, Relaxed);
        }
        self.latency.record(took);
    }

    /// Reads a counter.
    pub fn get(counter: &AtomicU64) -> u64 {
        counter.load(Relaxed)
    }

    /// Adds one to a counter.
    pub fn bump(counter: &AtomicU64) {
        counter.fetch_add(1, Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn problems_count_plans_and_failures() {
        let s = Stats::default();
        s.record_problem(Duration::from_millis(1), true);
        s.record_problem(Duration::from_millis(1), false);
        assert_eq!(Stats::get(&s.problems), 2);
        assert_eq!(Stats::get(&s.plans_served), 1);
        assert_eq!(Stats::get(&s.failures), 1);
    }
}
