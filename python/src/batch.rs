//! N sessions stepped in one call, with flat row-major outputs (the vectorised Gymnasium environment's engine).

use crate::error::{Error, Result};
use crate::session::{Session, StepInfo};
use l2e_core::Scenario;
use l2e_core::config::RunConfig;

/// Flat outputs of one batched step or reset, N rows each.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Rows {
    /// Observations, N x obs_dim.
    pub observation: Vec<f32>,
    /// Achieved goals in goal space, N x goal_dim.
    pub achieved_goal: Vec<f32>,
    /// Desired goals, N x goal_dim.
    pub desired_goal: Vec<f32>,
    /// Policy inputs, N x policy_input_dim.
    pub policy_obs: Vec<f32>,
    /// HER rewards.
    pub reward: Vec<f32>,
    /// FV-RS plan rewards.
    pub plan_reward: Vec<f32>,
    /// Success tests.
    pub success: Vec<bool>,
    /// Steps since each reset.
    pub steps: Vec<usize>,
}

/// N sessions of one configuration.
#[derive(Debug)]
pub struct Batch {
    sessions: Vec<Session>,
}

impl Batch {
    /// `n` sessions of `run` (n >= 1).
    pub fn new(run: &RunConfig, n: usize) -> Result<Self> {
        if n == 0 {
            return Err(Error::invalid("num_envs", "must be at least 1"));
        }
        let sessions = (0..n)
            .map(|_| Session::new(run.clone()))
            .collect::<Result<Vec<_>>>()?;
        Ok(Batch { sessions })
    }

    /// Number of sessions.
    pub fn len(&self) -> usize {
        self.sessions.len()
    }

    /// Always false (at least one session).
    pub fn is_empty(&self) -> bool {
        self.sessions.is_empty()
    }

    /// Session `i`.
    pub fn session(&self, i: usize) -> Result<&Session> {
        self.sessions
            .get(i)
            .ok_or_else(|| Error::invalid("index", format!("{i} >= {}", self.sessions.len())))
    }

    fn scenario(&self) -> Scenario {
        self.sessions[0].scenario()
    }

    /// Resets session i with `seeds[i]` wherever `seeds[i]` is `Some`.
    pub fn reset(&mut self, seeds: &[Option<u64>]) -> Result<()> {
        self.check_len("seeds", seeds.len())?;
        for (s, seed) in self.sessions.iter_mut().zip(seeds) {
            if let Some(seed) = seed {
                s.reset(*seed)?;
            }
        }
        Ok(())
    }

    /// Steps session i with row i of `actions` (N x action_dim) where
    /// `active[i]`; the others keep their state (their rows report it with
    /// reward 0).
    pub fn step(&mut self, actions: &[f32], active: &[bool]) -> Result<Vec<Option<StepInfo>>> {
        let ad = self.scenario().action_dim();
        self.check_len("active", active.len())?;
        if actions.len() != self.len() * ad {
            return Err(Error::invalid(
                "actions",
                format!(
                    "expected {} x {ad} values, got {}",
                    self.len(),
                    actions.len()
                ),
            ));
        }
        self.sessions
            .iter_mut()
            .zip(actions.chunks_exact(ad))
            .zip(active)
            .map(|((s, a), &on)| if on { s.step(a).map(Some) } else { Ok(None) })
            .collect()
    }

    /// Every session's current state as rows; `infos` from [`Batch::step`] fill the rewards.
    pub fn rows(&self, infos: Option<&[Option<StepInfo>]>) -> Result<Rows> {
        let mut r = Rows::default();
        for (i, s) in self.sessions.iter().enumerate() {
            r.observation.extend(s.observation());
            r.achieved_goal.extend(s.achieved_goal());
            r.desired_goal.extend(s.desired_goal()?);
            r.policy_obs.extend(s.policy_input()?);
            let info = infos.and_then(|v| v[i]);
            r.reward.push(info.map_or(0.0, |x| x.reward));
            r.plan_reward.push(info.map_or(0.0, |x| x.plan_reward));
            r.success.push(s.env().success());
            r.steps.push(s.env().steps());
        }
        Ok(r)
    }

    fn check_len(&self, what: &str, got: usize) -> Result<()> {
        if got != self.len() {
            return Err(Error::invalid(
                what,
                format!("expected {} values, got {got}", self.len()),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batch_equals_its_sessions_one_by_one() {
        let run = RunConfig::default_for(Scenario::Maze);
        let mut b = Batch::new(&run, 3).unwrap();
        let mut singles: Vec<Session> =
            (0..3).map(|_| Session::new(run.clone()).unwrap()).collect();
        b.reset(&[Some(10), Some(11), Some(12)]).unwrap();
        for (i, s) in singles.iter_mut().enumerate() {
            s.reset(10 + i as u64).unwrap();
        }
        let actions = [0.5, 0.5, -0.3, 0.2, 1.0, -1.0];
        let infos = b.step(&actions, &[true, false, true]).unwrap();
        singles[0].step(&actions[0..2]).unwrap();
        singles[2].step(&actions[4..6]).unwrap();
        let rows = b.rows(Some(&infos)).unwrap();
        let want: Vec<f32> = singles.iter().flat_map(|s| s.observation()).collect();
        assert_eq!(rows.observation, want);
        assert_eq!(rows.steps, vec![1, 0, 1]);
        assert!(Batch::new(&run, 0).is_err());
        assert!(b.step(&actions[..4], &[true; 3]).is_err());
    }
}
