//! Every example config in deploy/configs parses, validates, names its scenario and writes out every key.

use l2e_core::Scenario;
use l2e_core::config::{RunConfig, Strategy};
use std::collections::BTreeSet;
use std::path::PathBuf;

fn configs_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../deploy/configs")
}

fn configs() -> Vec<(String, PathBuf)> {
    let mut out: Vec<_> = std::fs::read_dir(configs_dir())
        .expect("deploy/configs exists")
        .map(|e| e.expect("readable entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| (p.file_stem().unwrap().to_string_lossy().into_owned(), p))
        .collect();
    out.sort();
    out
}

/// The scenario a file's name promises (`push-basic*`, `push-obstacle*`, `maze*`).
fn expected_scenario(stem: &str) -> Option<Scenario> {
    Scenario::ALL
        .into_iter()
        .find(|s| stem.starts_with(s.name()))
}

/// Dotted keys of a TOML document.
fn keys(text: &str) -> BTreeSet<String> {
    let table: toml::Table = text.parse().expect("valid TOML");
    let mut out = BTreeSet::new();
    for (k, v) in table {
        match v {
            toml::Value::Table(t) => out.extend(t.keys().map(|kk| format!("{k}.{kk}"))),
            _ => {
                out.insert(k);
            }
        }
    }
    out
}

#[test]
fn every_config_validates_and_names_its_scenario() {
    let all = configs();
    let stems: Vec<&str> = all.iter().map(|(s, _)| s.as_str()).collect();
    for want in ["push-basic", "push-obstacle", "maze", "maze-smoke"] {
        assert!(
            stems.contains(&want),
            "deploy/configs/{want}.toml is missing"
        );
    }
    for (stem, path) in &all {
        let c = RunConfig::load(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if let Some(sc) = expected_scenario(stem) {
            assert_eq!(c.scenario(), sc, "{}", path.display());
        }
        assert_eq!(c.run().name, *stem, "run.name matches the file name");
        // Every key is written out (max_env_steps may be left unset).
        let text = std::fs::read_to_string(path).unwrap();
        let mut want = keys(&c.to_toml_string());
        want.remove("run.max_env_steps");
        let mut have = keys(&text);
        have.remove("run.max_env_steps");
        assert_eq!(
            have,
            want,
            "{}: keys differ from the resolved config",
            path.display()
        );
        // The stored resolved form reads back identically.
        assert_eq!(RunConfig::from_toml_str(&c.to_toml_string()).unwrap(), c);
    }
}

#[test]
fn paper_configs_hold_the_published_settings() {
    for sc in Scenario::ALL {
        let path = configs_dir().join(format!("{}.toml", sc.name()));
        let c = RunConfig::load(&path).unwrap();
        let mut published = RunConfig::default_for(sc);
        if let Some(max) = c.run().max_env_steps {
            published
                .apply_override("run.max_env_steps", &max.to_string())
                .unwrap();
        }
        assert_eq!(
            c,
            published,
            "{} differs from the published defaults",
            path.display()
        );
    }
}

#[test]
fn smoke_config_is_small() {
    let c = RunConfig::load(configs_dir().join("maze-smoke.toml")).unwrap();
    assert_eq!(c.scenario(), Scenario::Maze);
    assert_eq!(c.sac().net_arch, vec![64, 64]);
    assert_eq!(c.replay().strategy, Strategy::Biased { n: 10, m: 100 });
    assert_eq!(c.replay().capacity, 200_000);
    assert!(c.replay().min_size <= 1000);
    assert!(c.run().max_env_steps.is_some_and(|m| m <= 50_000));
    assert_eq!(c.run().eval_interval, 5000);
    assert_eq!(c.cluster().replay_shards, 1);
    assert!(c.cluster().actors <= 2);
}
