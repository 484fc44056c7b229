//! A scenario file (`scenarios/<name>.toml`): an input under the data root with its sha256,
//! config overrides, threshold overrides, per-metric regression tolerances, and tags.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{path}: {reason}")]
    Read { path: PathBuf, reason: String },
    #[error("{scenario}: the input {input} is not under the data root {root}; fix: pass --data-root DIR or set MIMIC_DATA (default ../shared/data)")]
    MissingInput { scenario: String, input: String, root: PathBuf },
    #[error("{scenario}: {input} has sha256 {actual}, the scenario expects {expected}; fix: the data changed: restore it, or update the scenario's sha256 and its baseline on purpose")]
    ChangedInput { scenario: String, input: String, expected: String, actual: String },
    #[error("shard '{given}' is not I/N with 1 ≤ I ≤ N; fix: e.g. --shard 2/4")]
    Shard { given: String },
    #[error("no scenario in {dir} has the tag '{tag}'; tags there: {valid}")]
    NoScenario { dir: PathBuf, tag: String, valid: String },
}

/// One scenario as written.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Default: the file stem.
    #[serde(default)]
    pub name: String,
    /// Relative to the data root.
    pub input: String,
    pub sha256: String,
    #[serde(default)]
    pub tags: Vec<String>,
    /// Config overrides, `key = value` as `--set key=value` takes them.
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
    /// Overrides of `validate.*` thresholds by their key (e.g. `max_sliding_p95_mm = 12.0`).
    #[serde(default)]
    pub thresholds: BTreeMap<String, toml::Value>,
    /// Per-metric regression tolerance (absolute, in the metric's unit) over the defaults.
    #[serde(default)]
    pub tolerance: BTreeMap<String, f64>,
}

impl Scenario {
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let err = |reason: String| ScenarioError::Read { path: path.to_path_buf(), reason };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let mut s: Scenario = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
        if s.name.is_empty() {
            s.name = path.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        }
        Ok(s)
    }

    /// Every `*.toml` in `dir` (sorted by name), keeping those with `tag` when given.
    pub fn load_dir(dir: &Path, tag: Option<&str>) -> Result<Vec<Self>, ScenarioError> {
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| ScenarioError::Read { path: dir.to_path_buf(), reason: e.to_string() })?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        files.sort();
        let all: Vec<Scenario> = files.iter().map(|p| Scenario::load(p)).collect::<Result<_, _>>()?;
        let Some(tag) = tag else { return Ok(all) };
        let kept: Vec<Scenario> = all.iter().filter(|s| s.tags.iter().any(|t| t == tag)).cloned().collect();
        if kept.is_empty() {
            let mut tags: Vec<&str> = all.iter().flat_map(|s| s.tags.iter().map(String::as_str)).collect();
            tags.sort();
            tags.dedup();
            return Err(ScenarioError::NoScenario { dir: dir.to_path_buf(), tag: tag.into(), valid: tags.join(", ") });
        }
        Ok(kept)
    }

    /// The input's path under `root`, its sha256 checked.
    pub fn resolve_input(&self, root: &Path) -> Result<PathBuf, ScenarioError> {
        let path = root.join(&self.input);
        if !path.is_file() {
            return Err(ScenarioError::MissingInput { scenario: self.name.clone(), input: self.input.clone(), root: root.to_path_buf() });
        }
        let actual = crate::report::sha256_of(&path).map_err(|e| ScenarioError::Read { path: path.clone(), reason: e.to_string() })?;
        if actual != self.sha256 {
            return Err(ScenarioError::ChangedInput { scenario: self.name.clone(), input: self.input.clone(), expected: self.sha256.clone(), actual });
        }
        Ok(path)
    }

    /// `--set key=value` arguments for the overrides and thresholds.
    pub fn set_args(&self) -> Vec<String> {
        let value = |v: &toml::Value| match v {
            toml::Value::String(s) => s.clone(),
            other => other.to_string(),
        };
        self.set.iter().map(|(k, v)| format!("{k}={}", value(v))).chain(self.thresholds.iter().map(|(k, v)| format!("validate.{k}={}", value(v)))).collect()
    }
}

/// A stable shard: scenario i of the name-sorted suite goes to shard (FNV-1a(name) mod N) + 1,
/// so adding a scenario moves no other.
pub fn in_shard(name: &str, shard: (usize, usize)) -> bool {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in name.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    (h % shard.1 as u64) as usize + 1 == shard.0
}

/// Parses "I/N".
pub fn parse_shard(s: &str) -> Result<(usize, usize), ScenarioError> {
    let bad = || ScenarioError::Shard { given: s.into() };
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if n == 0 || i == 0 || i > n {
        return Err(bad());
    }
    Ok((i, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_every_name_exactly_once() {
        let names: Vec<String> = (0..50).map(|i| format!("scenario_{i}")).collect();
        for n in 1..=5 {
            for name in &names {
                assert_eq!((1..=n).filter(|i| in_shard(name, (*i, n))).count(), 1, "{name} in {n} shards");
            }
        }
    }

    #[test]
    fn a_bad_shard_is_refused() {
        assert_eq!(parse_shard("2/4").unwrap(), (2, 4));
        for s in ["0/3", "4/3", "x/2", "3", "1/0"] {
            assert!(parse_shard(s).is_err(), "{s}");
        }
    }

    #[test]
    fn overrides_become_set_arguments() {
        let s: Scenario = toml::from_str("input = \"a.bvh\"\nsha256 = \"x\"\n[set]\n\"ground.smooth_weight\" = 50.0\n\"perceive.backend\" = \"mediapipe\"\n[thresholds]\nmax_sliding_p95_mm = 12.0\n").unwrap();
        assert_eq!(s.set_args(), ["ground.smooth_weight=50.0", "perceive.backend=mediapipe", "validate.max_sliding_p95_mm=12.0"]);
    }
}
