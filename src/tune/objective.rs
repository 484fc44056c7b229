//! The tuning objective: weighted terms over a trial's figures, each divided by a documented
//! scale (the target or the validator's gate, so 1.0 means "at the target"), summed,
//! then averaged over the scenarios. Several `--objective`s make a multi-objective study.
//!
//! value = mean over scenarios of Σ_terms weight · figure / scale

use std::collections::BTreeMap;

use super::TuneError;
use crate::config::ValidateSection;

/// Where a term's figure comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TermSource {
    /// The reconstruction benchmark against the mocap ground truth (mocap scenarios only).
    Recon,
    /// The retarget + MuJoCo validation of the reconstructed motion.
    Robot,
}

/// One objective term: its name, source and scale.
pub struct TermSpec {
    pub name: &'static str,
    pub source: TermSource,
    /// What 1.0 of the term is (docs/tuning.md gives each term's figure and why its scale).
    pub scale: fn(&ValidateSection) -> f64,
}

/// Every term an objective may name.
pub const TERMS: [TermSpec; 10] = [
    TermSpec { name: "recon.foot_sliding_mm", source: TermSource::Recon, scale: |_| 2.0 },
    TermSpec { name: "recon.rte_percent", source: TermSource::Recon, scale: |_| 2.0 },
    TermSpec { name: "recon.jitter_ratio", source: TermSource::Recon, scale: |_| 2.0 },
    TermSpec { name: "recon.penetration_mm", source: TermSource::Recon, scale: |_| 5.0 },
    TermSpec { name: "recon.w_mpjpe_mm", source: TermSource::Recon, scale: |_| 100.0 },
    TermSpec { name: "robot.foot_sliding_p95_mm", source: TermSource::Robot, scale: |v| v.max_sliding_p95_mm },
    TermSpec { name: "robot.assist_force_max", source: TermSource::Robot, scale: |v| v.max_assist_peak_fraction },
    TermSpec { name: "robot.pelvis_acceleration_max_g", source: TermSource::Robot, scale: |v| v.max_pelvis_acceleration_g },
    TermSpec { name: "robot.tracking_error_mean_mm", source: TermSource::Robot, scale: |_| 100.0 },
    TermSpec { name: "robot.failed_checks", source: TermSource::Robot, scale: |_| 1.0 },
];

/// The objective when none is given: the world-motion targets and the robot's gates, weight 1.
pub const DEFAULT_TERMS: [&str; 7] = ["recon.foot_sliding_mm", "recon.rte_percent", "recon.jitter_ratio", "recon.penetration_mm", "robot.foot_sliding_p95_mm", "robot.assist_force_max", "robot.pelvis_acceleration_max_g"];

/// One or more weighted sums of terms (one per objective of the study).
#[derive(Debug, Clone, PartialEq)]
pub struct Objective {
    /// Per objective: (term index in `TERMS`, weight).
    pub sums: Vec<Vec<(usize, f64)>>,
}

fn term_index(name: &str) -> Option<usize> {
    TERMS.iter().position(|t| t.name == name)
}

impl Objective {
    /// Each `given` is `TERM[=WEIGHT],...`; none gives `DEFAULT_TERMS` at weight 1 (only the
    /// robot terms when `have_truth` is false).
    pub fn parse(given: &[String], have_truth: bool) -> Result<Self, TuneError> {
        if given.is_empty() {
            let terms = DEFAULT_TERMS.iter().filter_map(|n| term_index(n)).filter(|&i| have_truth || TERMS[i].source == TermSource::Robot);
            return Ok(Self { sums: vec![terms.map(|i| (i, 1.0)).collect()] });
        }
        let mut sums = Vec::new();
        for g in given {
            let mut sum = Vec::new();
            for item in g.split(',').map(str::trim).filter(|s| !s.is_empty()) {
                let (name, weight) = match item.split_once('=') {
                    Some((n, w)) => (n.trim(), w.trim().parse::<f64>().ok().filter(|w| w.is_finite()).ok_or_else(|| TuneError::ObjectiveSyntax { given: g.clone(), reason: format!("weight `{w}`") })?),
                    None => (item, 1.0),
                };
                let i = term_index(name).ok_or_else(|| TuneError::UnknownTerm { given: g.clone(), term: name.to_string(), valid: TERMS.iter().map(|t| t.name).collect::<Vec<_>>().join(", ") })?;
                sum.push((i, weight));
            }
            if sum.is_empty() {
                return Err(TuneError::ObjectiveSyntax { given: g.clone(), reason: "no term".into() });
            }
            sums.push(sum);
        }
        Ok(Self { sums })
    }

    /// Whether any term needs the sources named.
    pub fn needs(&self, source: TermSource) -> bool {
        self.sums.iter().flatten().any(|&(i, _)| TERMS[i].source == source)
    }

    /// The term names used, in `TERMS` order.
    pub fn term_names(&self) -> Vec<&'static str> {
        TERMS.iter().enumerate().filter(|(i, _)| self.sums.iter().flatten().any(|(j, _)| j == i)).map(|(_, t)| t.name).collect()
    }

    /// The objective values from each scenario's figures (term name → figure).
    pub fn values(&self, per_scenario: &[BTreeMap<String, f64>], validate: &ValidateSection) -> Vec<f64> {
        let n = per_scenario.len().max(1) as f64;
        self.sums
            .iter()
            .map(|sum| {
                per_scenario
                    .iter()
                    .map(|figs| sum.iter().map(|&(i, w)| w * figs.get(TERMS[i].name).copied().unwrap_or(f64::NAN) / (TERMS[i].scale)(validate)).sum::<f64>())
                    .sum::<f64>()
                    / n
            })
            .collect()
    }

    /// A readable form, e.g. `recon.rte_percent/2 + 0.5·robot.assist_force_max/1.5`.
    pub fn describe(&self, validate: &ValidateSection) -> Vec<String> {
        self.sums
            .iter()
            .map(|sum| {
                sum.iter()
                    .map(|&(i, w)| {
                        let lead = if w == 1.0 { String::new() } else { format!("{w}·") };
                        format!("{lead}{}/{}", TERMS[i].name, (TERMS[i].scale)(validate))
                    })
                    .collect::<Vec<_>>()
                    .join(" + ")
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_value_is_the_weighted_scaled_sum_averaged_over_scenarios() {
        let o = Objective::parse(&["recon.rte_percent=2,recon.penetration_mm".to_string()], true).unwrap();
        let v = ValidateSection::default();
        let a = BTreeMap::from([("recon.rte_percent".to_string(), 1.0), ("recon.penetration_mm".to_string(), 10.0)]);
        let b = BTreeMap::from([("recon.rte_percent".to_string(), 3.0), ("recon.penetration_mm".to_string(), 0.0)]);
        // a: 2·1/2 + 10/5 = 3; b: 2·3/2 + 0 = 3
        assert_eq!(o.values(&[a, b], &v), vec![3.0]);
    }

    #[test]
    fn several_objectives_and_the_defaults() {
        let o = Objective::parse(&["recon.rte_percent".into(), "robot.assist_force_max=0.5".into()], true).unwrap();
        assert_eq!(o.sums.len(), 2);
        assert!(o.needs(TermSource::Robot) && o.needs(TermSource::Recon));
        let d = Objective::parse(&[], false).unwrap();
        assert!(!d.needs(TermSource::Recon) && d.needs(TermSource::Robot));
        assert_eq!(Objective::parse(&[], true).unwrap().sums[0].len(), DEFAULT_TERMS.len());
    }

    #[test]
    fn unknown_terms_list_the_valid_ones() {
        let e = Objective::parse(&["recon.slidin".into()], true).unwrap_err().to_string();
        assert!(e.contains("recon.slidin") && e.contains("recon.foot_sliding_mm"), "{e}");
        assert!(Objective::parse(&["recon.rte_percent=x".into()], true).is_err());
    }
}
