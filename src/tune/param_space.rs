//! One searched config key: `KEY=LOW:HIGH[:log][:int]`, checked against the config so an
//! unknown or non-numeric key is an error before any trial runs.

use serde::{Deserialize, Serialize};

use super::TuneError;
use crate::config::Config;

/// A config key searched over [low, high], uniformly or in log scale, as a float or an int.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamSpec {
    pub key: String,
    pub low: f64,
    pub high: f64,
    pub log: bool,
    pub int: bool,
}

impl ParamSpec {
    /// Parses `KEY=LOW:HIGH[:log][:int]` and checks that `config` takes the key as a number.
    pub fn parse(given: &str, config: &Config) -> Result<Self, TuneError> {
        let err = |reason: &str| TuneError::ParamSyntax { given: given.to_string(), reason: reason.to_string() };
        let (key, range) = given.split_once('=').ok_or_else(|| err("no `=`"))?;
        let mut parts = range.split(':');
        let number = |s: Option<&str>, what: &str| -> Result<f64, TuneError> {
            s.and_then(|s| s.trim().parse::<f64>().ok()).filter(|v| v.is_finite()).ok_or_else(|| err(&format!("{what} is not a finite number")))
        };
        let low = number(parts.next(), "LOW")?;
        let high = number(parts.next(), "HIGH")?;
        let (mut log, mut int) = (false, false);
        for flag in parts {
            match flag {
                "log" => log = true,
                "int" => int = true,
                other => return Err(err(&format!("unknown flag `{other}` (valid: log, int)"))),
            }
        }
        if low >= high {
            return Err(err("LOW must be below HIGH"));
        }
        if log && low <= 0.0 {
            return Err(err("a log range needs LOW > 0"));
        }
        if int && (low.fract() != 0.0 || high.fract() != 0.0) {
            return Err(err("an int range needs whole LOW and HIGH"));
        }
        let spec = Self { key: key.trim().to_string(), low, high, log, int };
        // the key must exist and take a number of this kind
        let mut probe = config.clone();
        for v in [low, high] {
            probe.apply_override(&spec.assignment(v)).map_err(|e| TuneError::ParamKey { key: spec.key.clone(), reason: e.to_string() })?;
            let taken = spec.value_in(&probe);
            if taken.is_none_or(|x| (x - v).abs() > 1e-9 * v.abs().max(1.0)) {
                return Err(TuneError::ParamKey { key: spec.key.clone(), reason: "not a numeric key; fix: name a float or integer key (docs/config.md)".into() });
            }
        }
        Ok(spec)
    }

    /// `key=value` as `--set` takes it (ints without a decimal point).
    pub fn assignment(&self, value: f64) -> String {
        if self.int { format!("{}={}", self.key, value.round() as i64) } else { format!("{}={value}", self.key) }
    }

    /// The key's value in `config` (the defaults' point of the search), if numeric.
    pub fn value_in(&self, config: &Config) -> Option<f64> {
        let v = toml::Value::try_from(config).ok()?;
        let mut node = &v;
        for part in self.key.split('.') {
            node = node.get(part)?;
        }
        node.as_float().or_else(|| node.as_integer().map(|i| i as f64))
    }

    /// Where `value` sits in the range, 0 at LOW and 1 at HIGH (in log scale for log ranges).
    pub fn unit(&self, value: f64) -> f64 {
        if self.log { (value.ln() - self.low.ln()) / (self.high.ln() - self.low.ln()) } else { (value - self.low) / (self.high - self.low) }
    }

    /// The value at unit position `u` (inverse of `unit`).
    pub fn at_unit(&self, u: f64) -> f64 {
        if self.log { (self.low.ln() + u * (self.high.ln() - self.low.ln())).exp() } else { self.low + u * (self.high - self.low) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_range_over_a_config_key_parses_and_maps_to_the_unit_interval() {
        let c = Config::default();
        let p = ParamSpec::parse("ground.slide_weight=1:10000:log", &c).unwrap();
        assert!(p.log && !p.int && p.low == 1.0 && p.high == 10000.0);
        assert!((p.unit(100.0) - 0.5).abs() < 1e-12, "100 is halfway between 1 and 10⁴ in log scale");
        for u in [0.0, 0.3, 1.0] {
            assert!((p.unit(p.at_unit(u)) - u).abs() < 1e-12);
        }
        assert_eq!(p.value_in(&c), Some(c.ground.slide_weight));
    }

    #[test]
    fn an_int_key_takes_whole_values() {
        let p = ParamSpec::parse("ground.iterations=1:6:int", &Config::default()).unwrap();
        assert_eq!(p.assignment(2.6), "ground.iterations=3");
        assert!(ParamSpec::parse("ground.iterations=1.5:6:int", &Config::default()).is_err());
    }

    #[test]
    fn unknown_keys_and_bad_ranges_are_named() {
        let c = Config::default();
        let e = ParamSpec::parse("ground.no_such_weight=1:2", &c).unwrap_err().to_string();
        assert!(e.contains("no_such_weight") && e.contains("slide_weight"), "{e}");
        for bad in ["ground.slide_weight=5:1", "ground.slide_weight=0:1:log", "ground.slide_weight=1:x", "ground.slide_weight", "ground.slide_weight=1:2:cubic"] {
            assert!(ParamSpec::parse(bad, &c).is_err(), "{bad}");
        }
        // a string key cannot be searched
        assert!(ParamSpec::parse("robot.name=1:2", &c).is_err());
    }
}
