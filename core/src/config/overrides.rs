//! Overrides of single keys (`--set sac.learning_rate=1e-4`, `L2E_SAC_LEARNING_RATE=1e-4`) applied to the TOML tree before it is deserialised.

use crate::error::{Error, Result};

/// The sections of a config file, in file order.
pub const SECTIONS: [&str; 7] = ["run", "env", "plan", "reward", "replay", "sac", "cluster"];

/// Prefix of the environment variables that override config keys.
pub const ENV_PREFIX: &str = "L2E_";

/// Reads an override's text as a TOML value (`1e-4`, `true`, `[64, 64]`,
/// `"text"`); anything that is not one (`cuda`, `smoke-1`) is a string.
pub(crate) fn parse_value(text: &str) -> toml::Value {
    let doc = format!("v = {text}");
    match doc.parse::<toml::Table>() {
        Ok(mut t) if t.len() == 1 => t.remove("v").unwrap_or_else(|| string(text)),
        _ => string(text),
    }
}

pub(crate) fn string(text: &str) -> toml::Value {
    toml::Value::String(text.to_owned())
}

/// Checks a dotted key (`sac.learning_rate`, `version`) and splits it.
pub(crate) fn split_key(key: &str) -> Result<Vec<&str>> {
    let parts: Vec<&str> = key.split('.').collect();
    let well_formed = parts.iter().all(|p| {
        !p.is_empty()
            && p.chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    });
    if !well_formed {
        return Err(Error::Config {
            message: format!("override key {key:?} is not a dotted key such as sac.learning_rate"),
        });
    }
    match parts.as_slice() {
        ["version"] => Ok(parts),
        [section, _] if SECTIONS.contains(section) => Ok(parts),
        [section, ..] if SECTIONS.contains(section) => Err(Error::Config {
            message: format!("override key {key:?}: {section} has no nested tables"),
        }),
        _ => Err(Error::Config {
            message: format!(
                "override key {key:?}: unknown section (expected version or one of {})",
                SECTIONS.join(", ")
            ),
        }),
    }
}

/// Sets `key` (already split) to `value` in `table`, creating the section if needed.
pub(crate) fn set_in(table: &mut toml::Table, parts: &[&str], value: toml::Value) -> Result<()> {
    match parts {
        [leaf] => {
            table.insert((*leaf).to_owned(), value);
            Ok(())
        }
        [section, rest @ ..] => {
            let entry = table
                .entry((*section).to_owned())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            match entry {
                toml::Value::Table(t) => set_in(t, rest, value),
                _ => Err(Error::Config {
                    message: format!("{section} is not a table"),
                }),
            }
        }
        [] => Err(Error::Config {
            message: "empty override key".to_owned(),
        }),
    }
}

/// The config key an environment variable overrides: `L2E_SAC_LEARNING_RATE`
/// -> `sac.learning_rate`, `L2E_VERSION` -> `version`. Variables whose word
/// after the prefix is not a section (`L2E_LOG`) are not config overrides: None.
pub fn env_var_key(name: &str) -> Option<String> {
    let rest = name.strip_prefix(ENV_PREFIX)?.to_ascii_lowercase();
    if rest == "version" {
        return Some(rest);
    }
    let (section, key) = rest.split_once('_')?;
    if !SECTIONS.contains(&section) || key.is_empty() {
        return None;
    }
    Some(format!("{section}.{key}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_parse_as_toml_or_fall_back_to_strings() {
        assert_eq!(parse_value("1e-4"), toml::Value::Float(1e-4));
        assert_eq!(parse_value("3"), toml::Value::Integer(3));
        assert_eq!(parse_value("true"), toml::Value::Boolean(true));
        assert_eq!(parse_value("cuda"), string("cuda"));
        assert_eq!(parse_value("\"cuda\""), string("cuda"));
        assert_eq!(parse_value("[64, 64]").as_array().map(Vec::len), Some(2));
        assert_eq!(parse_value("1\nx = 2"), string("1\nx = 2"));
    }

    #[test]
    fn keys_are_checked() {
        assert_eq!(
            split_key("sac.learning_rate").unwrap(),
            ["sac", "learning_rate"]
        );
        assert_eq!(split_key("version").unwrap(), ["version"]);
        for bad in [
            "", "sac.", ".x", "sac..x", "foo.bar", "seed", "sac.a.b", "sac.a b",
        ] {
            assert!(split_key(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn env_vars_map_to_keys() {
        assert_eq!(
            env_var_key("L2E_SAC_LEARNING_RATE").as_deref(),
            Some("sac.learning_rate")
        );
        assert_eq!(env_var_key("L2E_REPLAY_N").as_deref(), Some("replay.n"));
        assert_eq!(env_var_key("L2E_VERSION").as_deref(), Some("version"));
        assert_eq!(env_var_key("L2E_LOG"), None);
        assert_eq!(env_var_key("L2E_SAC_"), None);
        assert_eq!(env_var_key("HOME"), None);
    }
}
