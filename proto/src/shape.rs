//! Shape checks for the messages that carry flat arrays (plans, episodes and
//! sampled batches), so that every server rejects malformed data the same way.

use crate::v1::{Episode, Plan, SampleBatch, Scenario};
use crate::{Error, Result};

/// Fails unless `actual == expected`.
fn check_len(
    message: &'static str,
    field: &'static str,
    expected: usize,
    actual: usize,
) -> Result<()> {
    if actual == expected {
        Ok(())
    } else {
        Err(Error::BadLength {
            message,
            field,
            expected,
            actual,
        })
    }
}

/// Fails when `value` is zero.
fn check_nonzero(message: &'static str, field: &'static str, value: u32) -> Result<()> {
    if value == 0 {
        Err(Error::Missing { message, field })
    } else {
        Ok(())
    }
}

impl Plan {
    /// Checks that `states` holds `length * dim` values (both non-zero) and
    /// that `keyframes` holds x, y pairs.
    pub fn validate(&self) -> Result<()> {
        check_nonzero("Plan", "length", self.length)?;
        check_nonzero("Plan", "dim", self.dim)?;
        check_len(
            "Plan",
            "states",
            self.length as usize * self.dim as usize,
            self.states.len(),
        )?;
        check_len(
            "Plan",
            "keyframes",
            self.keyframes.len() & !1,
            self.keyframes.len(),
        )
    }

    /// Plan state `k` (`dim` values); `None` when `k` is out of range.
    pub fn state(&self, k: usize) -> Option<&[f32]> {
        let d = self.dim as usize;
        self.states.get(k * d..(k + 1) * d)
    }
}

impl Episode {
    /// Checks the idempotency key, the scenario, the plan and that every flat
    /// array has the rows its dimensions and `steps` call for (T + 1
    /// observations, T actions, T achieved goals of the plan's dimension).
    pub fn validate(&self) -> Result<()> {
        if self.actor_id.is_empty() {
            return Err(Error::Missing {
                message: "Episode",
                field: "actor_id",
            });
        }
        if self.scenario() == Scenario::Unspecified {
            return Err(Error::Missing {
                message: "Episode",
                field: "scenario",
            });
        }
        let plan = self.plan.as_ref().ok_or(Error::Missing {
            message: "Episode",
            field: "plan",
        })?;
        plan.validate()?;
        check_nonzero("Episode", "steps", self.steps)?;
        check_nonzero("Episode", "obs_dim", self.obs_dim)?;
        check_nonzero("Episode", "action_dim", self.action_dim)?;
        check_len(
            "Episode",
            "goal_dim",
            plan.dim as usize,
            self.goal_dim as usize,
        )?;
        let t = self.steps as usize;
        check_len(
            "Episode",
            "observations",
            (t + 1) * self.obs_dim as usize,
            self.observations.len(),
        )?;
        check_len(
            "Episode",
            "actions",
            t * self.action_dim as usize,
            self.actions.len(),
        )?;
        check_len(
            "Episode",
            "achieved_goals",
            t * self.goal_dim as usize,
            self.achieved_goals.len(),
        )
    }
}

impl SampleBatch {
    /// Checks that every column holds `batch_size` rows of its width, as
    /// little-endian f32 values (4 bytes each).
    pub fn validate(&self) -> Result<()> {
        check_nonzero("SampleBatch", "batch_size", self.batch_size)?;
        check_nonzero("SampleBatch", "obs_dim", self.obs_dim)?;
        check_nonzero("SampleBatch", "action_dim", self.action_dim)?;
        let b = self.batch_size as usize;
        let obs = b * self.obs_dim as usize;
        let action = b * self.action_dim as usize;
        check_column("obs", obs, &self.obs)?;
        check_column("action", action, &self.action)?;
        check_column("reward", b, &self.reward)?;
        check_column("next_obs", obs, &self.next_obs)?;
        check_column("done", b, &self.done)
    }
}

/// Fails unless the byte column `bytes` holds exactly `expected` f32 values.
fn check_column(field: &'static str, expected: usize, bytes: &[u8]) -> Result<()> {
    if !bytes.len().is_multiple_of(4) {
        return Err(Error::BadByteLength { len: bytes.len() });
    }
    check_len("SampleBatch", field, expected, bytes.len() / 4)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::conv::f32s_to_le_bytes;

    fn plan() -> Plan {
        Plan {
            length: 3,
            dim: 2,
            states: vec![0.0, 0.0, 0.5, 0.5, 1.0, 1.0],
            encoding: vec![0.0, 0.0, 1.0, 1.0],
            keyframes: vec![],
            id: None,
        }
    }

    fn episode() -> Episode {
        Episode {
            actor_id: "actor-0".into(),
            sequence: 1,
            scenario: Scenario::Maze as i32,
            plan: Some(plan()),
            steps: 2,
            obs_dim: 2,
            observations: vec![0.0; 6],
            action_dim: 2,
            actions: vec![0.1; 4],
            goal_dim: 2,
            achieved_goals: vec![0.2; 4],
            ..Default::default()
        }
    }

    #[test]
    fn plan_checks() {
        let p = plan();
        p.validate().unwrap();
        assert_eq!(p.state(1), Some(&[0.5, 0.5][..]));
        assert_eq!(p.state(3), None);

        let mut bad = plan();
        bad.states.pop();
        assert_eq!(
            bad.validate(),
            Err(Error::BadLength {
                message: "Plan",
                field: "states",
                expected: 6,
                actual: 5
            })
        );
        let mut bad = plan();
        bad.keyframes = vec![1.0, 2.0, 3.0];
        assert!(bad.validate().is_err());
        let mut bad = plan();
        bad.dim = 0;
        assert_eq!(
            bad.validate().unwrap_err().to_string(),
            "Plan.dim is missing"
        );
    }

    #[test]
    fn episode_checks() {
        episode().validate().unwrap();

        let mut bad = episode();
        bad.observations.pop();
        assert_eq!(
            bad.validate().unwrap_err().to_string(),
            "Episode.observations has 5 values, expected 6"
        );
        let mut bad = episode();
        bad.plan = None;
        assert!(matches!(
            bad.validate(),
            Err(Error::Missing { field: "plan", .. })
        ));
        let mut bad = episode();
        bad.goal_dim = 6;
        assert!(bad.validate().is_err());
        let mut bad = episode();
        bad.actor_id.clear();
        assert!(bad.validate().is_err());
        let mut bad = episode();
        bad.scenario = Scenario::Unspecified as i32;
        assert!(bad.validate().is_err());
        let mut bad = episode();
        bad.actions.push(0.0);
        assert!(bad.validate().is_err());
    }

    #[test]
    fn sample_batch_checks() {
        let batch = SampleBatch {
            batch_size: 2,
            obs_dim: 3,
            action_dim: 1,
            obs: f32s_to_le_bytes(&[0.0; 6]).into(),
            action: f32s_to_le_bytes(&[0.0; 2]).into(),
            reward: f32s_to_le_bytes(&[0.0; 2]).into(),
            next_obs: f32s_to_le_bytes(&[0.0; 6]).into(),
            done: f32s_to_le_bytes(&[0.0; 2]).into(),
            ..Default::default()
        };
        batch.validate().unwrap();
        let mut bad = batch.clone();
        bad.done = f32s_to_le_bytes(&[0.0; 3]).into();
        assert_eq!(
            bad.validate().unwrap_err().to_string(),
            "SampleBatch.done has 3 values, expected 2"
        );
        let mut bad = batch.clone();
        bad.obs = vec![0u8; 23].into();
        assert_eq!(bad.validate(), Err(Error::BadByteLength { len: 23 }));
    }
}
