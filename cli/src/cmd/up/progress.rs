//! The progress line of `l2e up`: environment steps (from the shards), updates (from the learner) and the last success rate (from the curve), a rate over the last 30 s and the time left.

use std::collections::VecDeque;
use std::path::Path;
use std::time::{Duration, Instant};

/// What the progress line shows.
#[derive(Debug, Default, Clone)]
pub(super) struct Progress {
    pub(super) env_steps: u64,
    /// Each agent's environment steps over every shard (a group only).
    pub(super) agent_env_steps: Vec<u64>,
    pub(super) updates: u64,
    updates_per_s: f64,
    success: Option<(u64, f64)>,
}

/// The addresses a progress poll asks.
pub(super) struct Addrs {
    pub(super) shards: Vec<String>,
    pub(super) learner: String,
    /// The run's agents (`run.agents`).
    pub(super) agents: usize,
}

/// Asks every shard and the learner for their Status and reads the curve's last row.
pub(super) async fn poll(addrs: &Addrs, curve: &Path) -> Progress {
    let timeout = Duration::from_secs(2);
    let mut p = Progress {
        agent_env_steps: vec![0; if addrs.agents > 1 { addrs.agents } else { 0 }],
        ..Progress::default()
    };
    for a in &addrs.shards {
        let row = crate::cmd::status::query(a, timeout).await;
        p.env_steps += row["env_steps"].as_u64().unwrap_or(0);
        for (g, n) in p.agent_env_steps.iter_mut().enumerate() {
            *n += row[l2e_proto::agent_env_steps_counter(g as u32)]
                .as_u64()
                .unwrap_or(0);
        }
    }
    let row = crate::cmd::status::query(&addrs.learner, timeout).await;
    p.updates = row["gradient_steps"].as_u64().unwrap_or(0);
    p.updates_per_s = row["updates_per_second"].as_f64().unwrap_or(0.0);
    p.success = last_curve_row(curve);
    p
}

impl Progress {
    /// Whether every agent has made `per_agent` environment steps (a single
    /// agent: the shards' total), so that each evaluator's last evaluation
    /// at the limit comes.
    pub(super) fn reached(&self, per_agent: u64) -> bool {
        match self.agent_env_steps.iter().min() {
            Some(&fewest) => fewest >= per_agent,
            None => self.env_steps >= per_agent,
        }
    }
}

/// (env steps, success rate) of the last complete row of a learning curve;
/// for a group, the mean of every agent's last success at the fewest steps among them.
fn last_curve_row(curve: &Path) -> Option<(u64, f64)> {
    let curve = crate::plot::read_curve(curve).ok()?;
    let last: Vec<_> = curve
        .by_agent()
        .into_iter()
        .filter_map(|(_, c)| c.points.last().copied())
        .collect();
    let steps = last.iter().map(|p| p.env_steps).min()?;
    let success = last.iter().map(|p| p.success_rate).sum::<f64>() / last.len() as f64;
    Some((steps, success))
}

/// `h:mm:ss`, or `-` for an unknown time.
pub(super) fn fmt_eta(secs: f64) -> String {
    if !secs.is_finite() || secs < 0.0 {
        return "-".into();
    }
    let s = secs as u64;
    format!("{}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60)
}

/// The progress line over time: the step rate over the last 30 s and the
/// time left to `max` environment steps.
pub(super) struct Meter {
    started: Instant,
    max: Option<u64>,
    window: VecDeque<(Instant, u64)>,
}

impl Meter {
    /// A meter started now, towards `max` environment steps (if any).
    pub(super) fn new(max: Option<u64>) -> Self {
        Meter {
            started: Instant::now(),
            max,
            window: VecDeque::new(),
        }
    }

    /// Records `p` (polled at `now`) and returns its line.
    pub(super) fn line(&mut self, p: &Progress, now: Instant) -> String {
        self.window.push_back((now, p.env_steps));
        while self.window.len() > 2
            && now.duration_since(self.window[0].0) > Duration::from_secs(30)
        {
            self.window.pop_front();
        }
        let steps_per_s = match (self.window.front(), self.window.back()) {
            (Some(a), Some(b)) if b.0 > a.0 => {
                b.1.saturating_sub(a.1) as f64 / b.0.duration_since(a.0).as_secs_f64()
            }
            _ => 0.0,
        };
        let eta = self
            .max
            .map(|m| (m.saturating_sub(p.env_steps)) as f64 / steps_per_s);
        format!(
            "env steps {}{} ({:.0}/s) | updates {} ({:.1}/s) | success {} | elapsed {} | eta {}",
            p.env_steps,
            self.max.map(|m| format!("/{m}")).unwrap_or_default(),
            steps_per_s,
            p.updates,
            p.updates_per_s,
            p.success
                .map(|(s, r)| format!("{:.0}% @ {s}", r * 100.0))
                .unwrap_or_else(|| "-".into()),
            fmt_eta(self.started.elapsed().as_secs_f64()),
            eta.map(fmt_eta).unwrap_or_else(|| "-".into()),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::Progress;

    #[test]
    fn a_group_reaches_its_limit_only_when_its_slowest_agent_does() {
        let group = Progress {
            env_steps: 9000,
            agent_env_steps: vec![3200, 2950, 2850],
            ..Progress::default()
        };
        assert!(!group.reached(3000), "the total is no agent's count");
        let done = Progress {
            agent_env_steps: vec![3200, 3050, 3000],
            ..group
        };
        assert!(done.reached(3000));
        let one = Progress {
            env_steps: 3000,
            ..Progress::default()
        };
        assert!(one.reached(3000) && !one.reached(3001));
    }
}
