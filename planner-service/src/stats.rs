//! Lock-free service counters and a log-scale histogram of per-problem planning time, for Status.

use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::Duration;

/// Histogram buckets per octave of nanoseconds (about 9 % wide each).
const PER_OCTAVE: f64 = 8.0;
/// Buckets: up to 2^36 ns (about 69 s); longer times land in the last one.
const BUCKETS: usize = 36 * PER_OCTAVE as usize;

/// A histogram of durations in log-spaced buckets, updated with relaxed atomics.
#[derive(Debug)]
pub struct Histogram {
    counts: Box<[AtomicU64]>,
}

impl Default for Histogram {
    fn default() -> Self {
        Histogram {
            counts: (0..BUCKETS).map(|_| AtomicU64::new(0)).collect(),
        }
    }
}

impl Histogram {
    /// Records one duration.
    pub fn record(&self, d: Duration) {
        let ns = d.as_nanos().max(1) as f64;
        let i = ((ns.log2() * PER_OCTAVE) as usize).min(BUCKETS - 1);
        self.counts[i].fetch_add(1, Relaxed);
    }

    /// The `q` quantile (0 to 1) in milliseconds, as the geometric centre of
    /// its bucket; 0 when nothing was recorded.
    pub fn quantile_ms(&self, q: f64) -> f64 {
        let counts: Vec<u64> = self.counts.iter().map(|c| c.load(Relaxed)).collect();
        let total: u64 = counts.iter().sum();
        if total == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * total as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, c) in counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return 2f64.powf((i as f64 + 0.5) / PER_OCTAVE) / 1e6;
            }
        }
        unreachable!("rank <= total")
    }
}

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
    pub latency: Histogram,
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
    fn quantiles_are_within_a_bucket() {
        let h = Histogram::default();
        assert_eq!(h.quantile_ms(0.5), 0.0);
        for us in 1..=100u64 {
            h.record(Duration::from_micros(us * 10));
        }
        // p50 = 0.5 ms, p99 = 0.99 ms, within one bucket (9 %).
        let p50 = h.quantile_ms(0.5);
        let p99 = h.quantile_ms(0.99);
        assert!((p50 / 0.5 - 1.0).abs() < 0.1, "{p50}");
        assert!((p99 / 0.99 - 1.0).abs() < 0.1, "{p99}");
        h.record(Duration::from_secs(1000));
        assert!(h.quantile_ms(1.0) > 60_000.0);
    }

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
