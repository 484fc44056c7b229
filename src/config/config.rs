//! `Config`: every tunable of mimic, one section per pipeline stage. Defaults are documented on
//! each field (unit, default, reason). Load order: defaults, then a TOML file, then `--set k=v`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("config file {path} could not be read: {reason}")]
    Unreadable { path: PathBuf, reason: String },
    #[error("config file {path} is invalid: {reason}")]
    Invalid { path: PathBuf, reason: String },
    #[error("override `{given}` is not of the form key=value (e.g. robot.name=unitree_g1)")]
    OverrideSyntax { given: String },
    #[error("unknown config key `{key}`; valid keys here: {valid}")]
    UnknownKey { key: String, valid: String },
    #[error("override `{key}={value}` does not fit: {reason}")]
    OverrideValue { key: String, value: String, reason: String },
}

/// Every tunable of mimic.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub robot: RobotSection,
    pub input: InputSection,
}

/// How inputs are read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InputSection {
    /// Frame rate mocap is resampled to (Hz; default 30: the Unitree/BeyondMimic trajectory rate).
    pub fps: f64,
    /// Length unit of BVH files: "auto" (default; inferred from the rest-pose height), m, cm, mm, inch.
    pub units: String,
    /// ASF skeleton for an AMC file (default "": `NN.asf` beside `NN_MM.amc`).
    pub asf: String,
    /// Capture rate of AMC files, which do not store it (Hz; default 120: the CMU database's rate).
    pub amc_fps: f64,
    /// Frame rate of OMOMO `.pt` clips, which do not store it (Hz; default 30: OMOMO's published rate).
    pub omomo_fps: f64,
    /// Frame rate of joint-position `.npy` files, which do not store it (Hz; default 120: the
    /// holosoma climbing captures' rate).
    pub npy_fps: f64,
}

impl Default for InputSection {
    fn default() -> Self {
        Self { fps: 30.0, units: "auto".into(), asf: String::new(), amc_fps: 120.0, omomo_fps: 30.0, npy_fps: 120.0 }
    }
}

/// Which robot to use.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSection {
    /// Robot config folder under `robots/` (default "unitree_g1": the only robot mimic targets so far).
    pub name: String,
}

impl Default for RobotSection {
    fn default() -> Self {
        Self { name: "unitree_g1".into() }
    }
}

impl Config {
    /// Defaults, then `file` if given, then each `key=value` override in order.
    pub fn load(file: Option<&Path>, overrides: &[String]) -> Result<Self, ConfigError> {
        let mut config = match file {
            None => Config::default(),
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .map_err(|e| ConfigError::Unreadable { path: path.to_path_buf(), reason: e.to_string() })?;
                toml::from_str(&text).map_err(|e| ConfigError::Invalid { path: path.to_path_buf(), reason: e.to_string() })?
            }
        };
        for item in overrides {
            config.apply_override(item)?;
        }
        Ok(config)
    }

    /// Applies one `dotted.key=value` override; the value is read as TOML (bare words as strings).
    pub fn apply_override(&mut self, item: &str) -> Result<(), ConfigError> {
        let (key, raw) = item
            .split_once('=')
            .map(|(k, v)| (k.trim(), v.trim()))
            .filter(|(k, _)| !k.is_empty())
            .ok_or_else(|| ConfigError::OverrideSyntax { given: item.to_string() })?;
        let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(raw.to_string()));
        let mut tree = toml::Value::try_from(&*self).expect("config serialises to TOML");
        let mut node = &mut tree;
        let parts: Vec<&str> = key.split('.').collect();
        for (i, part) in parts.iter().enumerate() {
            let table = node.as_table_mut().ok_or_else(|| ConfigError::UnknownKey {
                key: key.to_string(),
                valid: format!("`{}` is a value, not a section", parts[..i].join(".")),
            })?;
            if !table.contains_key(*part) {
                let mut valid: Vec<String> = table.keys().map(|k| {
                    if i == 0 { k.clone() } else { format!("{}.{}", parts[..i].join("."), k) }
                }).collect();
                valid.sort();
                return Err(ConfigError::UnknownKey { key: key.to_string(), valid: valid.join(", ") });
            }
            node = table.get_mut(*part).expect("checked");
        }
        let fits = std::mem::discriminant(node) == std::mem::discriminant(&value)
            || matches!((&*node, &value), (toml::Value::Float(_), toml::Value::Integer(_)));
        let value = match (&*node, value) {
            (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
            (toml::Value::String(_), v) if !fits => toml::Value::String(v.to_string()),
            (_, v) => v,
        };
        if !fits && !node.is_str() {
            return Err(ConfigError::OverrideValue {
                key: key.to_string(),
                value: raw.to_string(),
                reason: format!("expected a {}", node.type_str()),
            });
        }
        *node = value;
        *self = tree.try_into().map_err(|e: toml::de::Error| ConfigError::OverrideValue {
            key: key.to_string(),
            value: raw.to_string(),
            reason: e.to_string(),
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn override_sets_a_nested_string_key() {
        let mut c = Config::default();
        c.apply_override("robot.name=my_robot").unwrap();
        assert_eq!(c.robot.name, "my_robot");
    }

    #[test]
    fn override_of_an_unknown_key_lists_the_valid_keys() {
        let mut c = Config::default();
        match c.apply_override("robot.nmae=x").unwrap_err() {
            ConfigError::UnknownKey { key, valid } => {
                assert_eq!(key, "robot.nmae");
                assert_eq!(valid, "robot.name");
            }
            e => panic!("unexpected {e}"),
        }
        assert!(matches!(c.apply_override("nosuch.key=1"), Err(ConfigError::UnknownKey { .. })));
        assert!(matches!(c.apply_override("no_equals_sign"), Err(ConfigError::OverrideSyntax { .. })));
    }

    #[test]
    fn config_file_with_an_unknown_key_is_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.toml");
        std::fs::write(&p, "[robot]\nname = \"unitree_g1\"\ncolour = 3\n").unwrap();
        assert!(matches!(Config::load(Some(&p), &[]), Err(ConfigError::Invalid { .. })));
    }
}
