//! Typed run configuration: one versioned TOML file per run, unknown keys rejected, resolved with the chosen scenario's published defaults.
//!
//! Every key is optional in the file; a missing key takes the published value
//! for the scenario in `run.scenario` (reference sections 2-7). Loading is two
//! steps, as in quickwit's node config:
//!
//! 1. the file form (`version`, `[run]`, `[env]`, `[plan]`, `[reward]`,
//!    `[replay]`, `[sac]`, `[cluster]`) is deserialised with unknown keys
//!    rejected at every level; [`ConfigSource`] holds it as a TOML tree so that
//!    flags and environment variables can override single dotted keys;
//! 2. it is resolved into a [`RunConfig`] (plain fields, all defaults filled
//!    in) and validated once; every validation error names the full key
//!    (`invalid replay.n: must be >= 1`).
//!
//! [`RunConfig::to_toml_string`] writes the resolved config with every key
//! explicit; reading that back gives an identical [`RunConfig`], and
//! [`RunConfig::digest`] (FNV-1a 64 of that text) identifies the config in
//! service status.
//!
//! Defaults that follow other keys: `reward.gamma` follows `sac.gamma`
//! (potential-based shaping needs the RL discount), `replay.min_size` follows
//! `sac.learning_starts`, `replay.batch_size` follows `sac.batch_size` and
//! `replay.samples_per_insert` follows `sac.gradient_steps_per_env_step`.

mod overrides;
mod raw;
mod resolve;
mod sections;
mod threads;
/// The keys of the same section that setting `parts` drops: they belong to the previous choice.
fn stale_keys(parts: &[&str]) -> &'static [&'static str] {
    match parts {
        ["replay", "strategy"] => &["n", "m", "k"],
        ["sac", "ent_coef"] => &["ent_coef_init"],
        _ => &[],
    }
}

#[cfg(test)]
mod tests;
mod validate;

pub use overrides::{ENV_PREFIX, SECTIONS, env_var_key};
pub use resolve::CONFIG_VERSION;
pub use sections::{
    Backend, CapacityCounts, ClusterConfig, Device, EntCoef, EnvConfig, Fsync, HerGoals, HerReward,
    MAX_AGENTS, MAX_LEARNER_THREADS, OwnPlanJoins, PlanConfig, ReplayConfig, RunSettings,
    SacConfig, Strategy, TargetEntropy, TimeLimitDone,
};
pub use threads::ThreadSplit;

use crate::encoder::{PlanEncoder, encoding_dim};
use crate::error::{Error, Result};
use crate::reward::{RewardFn, RewardParams};
use crate::scenario::Scenario;
use raw::RawConfig;
use std::path::Path;

/// A resolved, validated run configuration.
///
/// Built only by [`RunConfig::from_toml_str`], [`RunConfig::load`],
/// [`RunConfig::default_for`] or [`ConfigSource::build`], and changed only by
/// [`RunConfig::apply_override`], so it always holds a valid combination.
#[derive(Debug, Clone, PartialEq)]
pub struct RunConfig {
    run: RunSettings,
    env: EnvConfig,
    plan: PlanConfig,
    reward: RewardParams,
    replay: ReplayConfig,
    sac: SacConfig,
    cluster: ClusterConfig,
}

fn parse_error(origin: Option<&str>, e: impl std::fmt::Display) -> Error {
    let e = e.to_string();
    let e = e.trim_end();
    Error::Config {
        message: match origin {
            Some(o) => format!("{o}: {e}"),
            None => e.to_owned(),
        },
    }
}

fn read(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| parse_error(Some(&path.display().to_string()), e))
}

impl RunConfig {
    /// The published configuration of a scenario (an empty file with only `run.scenario`).
    pub fn default_for(scenario: Scenario) -> Self {
        let mut raw = RawConfig::default();
        raw.run.scenario = Some(scenario.name().to_owned());
        resolve::resolve(raw).expect("the published defaults are valid")
    }

    /// Parses and resolves a TOML document.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        let raw: RawConfig = toml::from_str(text).map_err(|e| parse_error(None, e))?;
        resolve::resolve(raw)
    }

    /// Reads, parses and resolves a TOML file; IO and parse errors name the path.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = read(path)?;
        let raw: RawConfig =
            toml::from_str(&text).map_err(|e| parse_error(Some(&path.display().to_string()), e))?;
        resolve::resolve(raw)
    }

    /// The resolved configuration as TOML with every key written out; reading
    /// it back gives an identical `RunConfig`.
    pub fn to_toml_string(&self) -> String {
        let body = toml::to_string(&resolve::to_raw(self))
            .expect("a validated config holds only values TOML can write");
        format!("# L2E run configuration, resolved: every key explicit.\n{body}")
    }

    /// Stable identifier of the configuration: FNV-1a 64 of [`RunConfig::to_toml_string`], 16 hex digits.
    pub fn digest(&self) -> String {
        format!("{:016x}", fnv1a64(self.to_toml_string().as_bytes()))
    }

    /// Sets one dotted key (`sac.learning_rate`, `replay.strategy`) to a value
    /// written as in TOML (`1e-4`, `true`, `[64, 64]`; bare words are strings)
    /// and validates the result; on error `self` is unchanged.
    ///
    /// The other keys keep their resolved values. `run.scenario` cannot change
    /// here (its defaults are already resolved): set it on a [`ConfigSource`]
    /// before building.
    pub fn apply_override(&mut self, key: &str, value: &str) -> Result<()> {
        if key == "run.scenario" {
            let same = match overrides::parse_value(value) {
                toml::Value::String(s) => s == self.run.scenario.name(),
                _ => false,
            };
            if same {
                return Ok(());
            }
            return Err(Error::invalid(
                "run.scenario",
                format!(
                    "cannot change the scenario of a resolved config (its defaults were \
                     resolved for {}); override it before building (ConfigSource::set)",
                    self.run.scenario
                ),
            ));
        }
        let mut source = ConfigSource::from_config(self);
        source.set(key, value)?;
        *self = source.build()?;
        Ok(())
    }

    /// `[run]`.
    pub fn run(&self) -> &RunSettings {
        &self.run
    }
    /// `[env]`.
    pub fn env(&self) -> &EnvConfig {
        &self.env
    }
    /// `[plan]`.
    pub fn plan(&self) -> &PlanConfig {
        &self.plan
    }
    /// `[reward]`.
    pub fn reward(&self) -> &RewardParams {
        &self.reward
    }
    /// `[replay]`.
    pub fn replay(&self) -> &ReplayConfig {
        &self.replay
    }
    /// `[sac]`.
    pub fn sac(&self) -> &SacConfig {
        &self.sac
    }
    /// `[cluster]`.
    pub fn cluster(&self) -> &ClusterConfig {
        &self.cluster
    }
    /// The scenario (`run.scenario`).
    pub fn scenario(&self) -> Scenario {
        self.run.scenario
    }

    /// The validated reward function.
    pub fn reward_fn(&self) -> RewardFn {
        RewardFn::new(self.run.scenario, self.reward).expect("validated when the config was built")
    }

    /// The plan encoder the actors and the replay server use.
    pub fn plan_encoder(&self) -> PlanEncoder {
        PlanEncoder::new(
            self.plan.encoding,
            self.run.scenario,
            self.plan.length,
            self.plan.keyframes,
            self.env.random_finger_start,
        )
        .expect("validated when the config was built")
    }

    /// Number of values of one plan encoding.
    pub fn encoding_dim(&self) -> usize {
        encoding_dim(
            self.plan.encoding,
            self.run.scenario,
            self.plan.length,
            self.plan.keyframes,
            self.env.random_finger_start,
        )
        .expect("validated when the config was built")
    }

    /// Whether the agent is goal-conditioned (the HER baselines: a HER
    /// strategy): the policy then sees a goal ([`Scenario::goal_dim`] wide:
    /// the final goal, or the current subgoal with `plan.subgoals`) instead of
    /// the plan's encoding.
    pub fn goal_conditioned(&self) -> bool {
        matches!(self.replay.strategy, Strategy::Her { .. })
    }

    /// Width of what the policy sees beside the observation: the plan
    /// encoding, or the goal of a goal-conditioned agent.
    pub fn condition_dim(&self) -> usize {
        if self.goal_conditioned() {
            self.run.scenario.goal_dim()
        } else {
            self.encoding_dim()
        }
    }

    /// Size of the policy's and critics' state input: observation plus plan
    /// encoding (or goal, see [`RunConfig::goal_conditioned`]).
    pub fn policy_input_dim(&self) -> usize {
        self.run.scenario.obs_dim() + self.condition_dim()
    }

    /// The SAC target entropy as a number (auto: -dim(action)).
    pub fn target_entropy(&self) -> f64 {
        self.sac
            .target_entropy
            .value(self.run.scenario.action_dim())
    }
}

/// The unresolved form of a configuration: a TOML tree (the file's keys plus
/// overrides) that [`ConfigSource::build`] resolves. Binaries load the file,
/// apply `--set key=value` and `L2E_...` variables, then build.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ConfigSource {
    table: toml::Table,
    origin: Option<String>,
}

impl ConfigSource {
    /// An empty source: every key takes its published default (push-basic).
    pub fn new() -> Self {
        ConfigSource::default()
    }

    /// Parses a TOML document; unknown keys and wrong types are rejected here.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        Self::parse(text, None)
    }

    /// Reads and parses a TOML file; errors name the path.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        Self::parse(&read(path)?, Some(path.display().to_string()))
    }

    fn parse(text: &str, origin: Option<String>) -> Result<Self> {
        // Deserialise the text itself first: its errors carry line and column.
        toml::from_str::<RawConfig>(text).map_err(|e| parse_error(origin.as_deref(), e))?;
        let table = text
            .parse::<toml::Table>()
            .map_err(|e| parse_error(origin.as_deref(), e))?;
        Ok(ConfigSource { table, origin })
    }

    /// A source holding every key of a resolved config.
    pub fn from_config(config: &RunConfig) -> Self {
        let table = toml::Table::try_from(resolve::to_raw(config))
            .expect("a validated config holds only values TOML can write");
        ConfigSource {
            table,
            origin: None,
        }
    }

    /// Sets a dotted key (`sac.learning_rate`, `run.scenario`, `version`) to a
    /// value written as in TOML; a bare word is a string, and so is a value
    /// that only fits the key as a string (`run.name=7`). Unknown keys and
    /// values of the wrong type are rejected here; ranges are checked by build.
    ///
    /// Setting `replay.strategy` drops `replay.n`, `m` and `k` (the new
    /// strategy's defaults apply; set them after it, or use [`Self::set_all`]),
    /// and setting `sac.ent_coef` drops `sac.ent_coef_init`.
    pub fn set(&mut self, key: &str, value: &str) -> Result<()> {
        let parts = overrides::split_key(key)?;
        let parsed = overrides::parse_value(value);
        let first = self.try_set(&parts, parsed.clone());
        match first {
            Ok(table) => {
                self.table = table;
                Ok(())
            }
            Err(e) if !parsed.is_str() => match self.try_set(&parts, overrides::string(value)) {
                Ok(table) => {
                    self.table = table;
                    Ok(())
                }
                Err(_) => Err(override_error(key, value, e)),
            },
            Err(e) => Err(override_error(key, value, e)),
        }
    }

    /// Sets several keys as one change, in an order that makes their order
    /// irrelevant: keys that drop others (`replay.strategy`, `sac.ent_coef`)
    /// first. The error names the key that failed.
    pub fn set_all<'a>(
        &mut self,
        pairs: impl IntoIterator<Item = (&'a str, String)>,
    ) -> std::result::Result<(), (String, Error)> {
        let mut pairs: Vec<(&str, String)> = pairs.into_iter().collect();
        pairs.sort_by_key(|(k, _)| {
            let parts: Vec<&str> = k.split('.').collect();
            stale_keys(&parts).is_empty()
        });
        for (k, v) in pairs {
            self.set(k, &v).map_err(|e| (k.to_owned(), e))?;
        }
        Ok(())
    }

    /// The tree with `parts` set, if it still deserialises.
    fn try_set(&self, parts: &[&str], value: toml::Value) -> Result<toml::Table> {
        let mut table = self.table.clone();
        if let Some(toml::Value::Table(section)) = table.get_mut(parts[0]) {
            for key in stale_keys(parts) {
                section.remove(*key);
            }
        }
        overrides::set_in(&mut table, parts, value)?;
        table
            .clone()
            .try_into::<RawConfig>()
            .map_err(|e| parse_error(None, e))?;
        Ok(table)
    }

    /// Applies every `L2E_<SECTION>_<KEY>` variable (see [`env_var_key`]) and
    /// returns how many there were; other variables are ignored.
    pub fn apply_env<I, K, V>(&mut self, vars: I) -> Result<usize>
    where
        I: IntoIterator<Item = (K, V)>,
        K: AsRef<str>,
        V: AsRef<str>,
    {
        let mut applied = 0;
        for (name, value) in vars {
            if let Some(key) = env_var_key(name.as_ref()) {
                self.set(&key, value.as_ref()).map_err(|e| Error::Config {
                    message: format!("{}: {e}", name.as_ref()),
                })?;
                applied += 1;
            }
        }
        Ok(applied)
    }

    /// Applies one `--set` flag, written `section.key=value`.
    pub fn set_flag(&mut self, flag: &str) -> Result<()> {
        let Some((key, value)) = flag.split_once('=') else {
            return Err(Error::invalid(
                "--set",
                format!("{flag}: expected KEY=VALUE"),
            ));
        };
        self.set(key.trim(), value.trim())
    }

    /// The configuration of a service binary: `file` (default: the published
    /// push-basic settings), then the `L2E_*` variables of `env`, then the
    /// `--set` flags in order; resolved and validated.
    pub fn for_service<I, K, V>(file: Option<&Path>, env: I, flags: &[String]) -> Result<RunConfig>
    where
        I: IntoIterator<Item = (K, V)>,
        K: AsRef<str>,
        V: AsRef<str>,
    {
        let mut source = match file {
            Some(path) => ConfigSource::load(path)?,
            None => {
                let mut s = ConfigSource::new();
                s.set("run.scenario", Scenario::PushBasic.name())?;
                s
            }
        };
        source.apply_env(env)?;
        for flag in flags {
            source.set_flag(flag)?;
        }
        source.build()
    }

    /// Resolves and validates.
    pub fn build(&self) -> Result<RunConfig> {
        let raw = self
            .table
            .clone()
            .try_into::<RawConfig>()
            .map_err(|e| parse_error(self.origin.as_deref(), e))?;
        resolve::resolve(raw)
    }
}

fn override_error(key: &str, value: &str, e: Error) -> Error {
    let message = match e {
        Error::Config { message } => message,
        other => other.to_string(),
    };
    Error::Config {
        message: format!("override {key}={value}: {message}"),
    }
}

/// FNV-1a, 64 bits (the `fnv` crate's).
fn fnv1a64(bytes: &[u8]) -> u64 {
    use std::hash::Hasher;
    let mut h = fnv::FnvHasher::default();
    h.write(bytes);
    h.finish()
}
