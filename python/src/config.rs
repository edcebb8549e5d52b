//! Run configurations for a local environment: a TOML file (optional), `key=value` overrides and the scenario the environment class simulates.

use crate::error::{Error, Result};
use l2e_core::Scenario;
use l2e_core::config::{ConfigSource, RunConfig};
use std::path::Path;

/// Builds a run configuration as every service does (file, then overrides),
/// for `scenario` when given: without a file the published configuration of
/// that scenario; with one, the file's scenario must be it.
pub fn run_config(
    scenario: Option<Scenario>,
    path: Option<&Path>,
    overrides: &[(String, String)],
) -> Result<RunConfig> {
    let mut src = match path {
        Some(p) => ConfigSource::load(p)?,
        None => ConfigSource::new(),
    };
    if let Some(s) = scenario {
        let file_scenario = match path {
            Some(_) => src.build()?.scenario(),
            None => s,
        };
        if file_scenario != s {
            return Err(Error::invalid(
                "config",
                format!("the file is for scenario {file_scenario}, this environment is {s}"),
            ));
        }
        src.set("run.scenario", s.name())?;
    }
    for (k, v) in overrides {
        if k == "run.scenario" && scenario.is_some_and(|s| s.name() != v) {
            return Err(Error::invalid(
                "run.scenario",
                "fixed by the environment class (use l2e.envs.make_env for another scenario)",
            ));
        }
        src.set(k, v)?;
    }
    Ok(src.build()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenario_defaults_and_overrides() {
        let c = run_config(Some(Scenario::Maze), None, &[]).unwrap();
        assert_eq!(c, RunConfig::default_for(Scenario::Maze));
        let c = run_config(
            Some(Scenario::PushObstacle),
            None,
            &[("env.action_noise".into(), "0.25".into())],
        )
        .unwrap();
        assert_eq!(c.scenario(), Scenario::PushObstacle);
        assert_eq!(c.env().action_noise, 0.25);
        let e = run_config(
            Some(Scenario::Maze),
            None,
            &[("run.scenario".into(), "push-basic".into())],
        )
        .unwrap_err();
        assert!(e.to_string().contains("run.scenario"), "{e}");
        assert!(run_config(None, None, &[("no.such".into(), "1".into())]).is_err());
    }

    #[test]
    fn a_file_of_another_scenario_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.toml");
        std::fs::write(&p, "version = 1\n[run]\nscenario = \"maze\"\n").unwrap();
        let e = run_config(Some(Scenario::PushBasic), Some(&p), &[]).unwrap_err();
        assert!(e.to_string().contains("maze"), "{e}");
        let c = run_config(None, Some(&p), &[]).unwrap();
        assert_eq!(c.scenario(), Scenario::Maze);
    }
}
