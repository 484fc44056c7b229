//! The regression comparison: each scenario's per-track metrics (read from its report.json)
//! against the baseline within each metric's tolerance, and the three outputs CI systems and
//! people read: regress.json (`mimic.regress.v1`), regress.md and junit.xml.

use std::collections::BTreeMap;
use std::fmt::Write;

use serde::{Deserialize, Serialize};

/// Which way a metric gets better.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Better {
    Lower,
    Higher,
}

/// A compared metric: its name, direction, default tolerance (absolute, in its unit), and where
/// report.json's track holds it.
pub struct MetricSpec {
    pub name: &'static str,
    pub better: Better,
    pub tolerance: f64,
    pub path: &'static [&'static str],
}

/// The metrics compared, with their default tolerances (docs/regress.md gives the reasons).
pub const METRICS: [MetricSpec; 12] = [
    MetricSpec { name: "verdict_pass", better: Better::Higher, tolerance: 0.0, path: &["verdict", "pass"] },
    MetricSpec { name: "foot_sliding_p95_mm", better: Better::Lower, tolerance: 1.0, path: &["metrics", "foot_sliding_mm_per_frame", "p95"] },
    MetricSpec { name: "penetration_max_mm", better: Better::Lower, tolerance: 1.0, path: &["metrics", "penetration_mm", "max"] },
    MetricSpec { name: "pelvis_acceleration_max_g", better: Better::Lower, tolerance: 0.5, path: &["metrics", "pelvis_acceleration_g", "max"] },
    MetricSpec { name: "link_acceleration_max_g", better: Better::Lower, tolerance: 3.0, path: &["metrics", "link_acceleration_g", "max"] },
    MetricSpec { name: "assist_force_max", better: Better::Lower, tolerance: 0.3, path: &["metrics", "assist_force_fraction_of_weight", "max"] },
    MetricSpec { name: "assist_force_mean", better: Better::Lower, tolerance: 0.1, path: &["metrics", "assist_force_fraction_of_weight", "mean"] },
    MetricSpec { name: "tracking_error_mean_mm", better: Better::Lower, tolerance: 5.0, path: &["metrics", "tracking_error_mm", "mean"] },
    MetricSpec { name: "joint_limit_violations", better: Better::Lower, tolerance: 0.0, path: &["metrics", "joint_limit_violations", "count"] },
    MetricSpec { name: "self_collision_frames", better: Better::Lower, tolerance: 0.0, path: &["metrics", "self_collision_frames"] },
    MetricSpec { name: "rapier_contact_agreement", better: Better::Higher, tolerance: 0.01, path: &["metrics", "rapier_contact_agreement"] },
    MetricSpec { name: "root_jumps", better: Better::Lower, tolerance: 0.0, path: &["fidelity", "root_jumps", "frames"] },
];

/// Per track id (as a string, JSON keys), per metric name.
pub type TrackMetrics = BTreeMap<String, BTreeMap<String, f64>>;

/// Reads the compared metrics of every track of a report.json.
pub fn metrics_of(report: &serde_json::Value) -> TrackMetrics {
    let mut out = TrackMetrics::new();
    for t in report["tracks"].as_array().into_iter().flatten() {
        let id = t["id"].to_string();
        let mut m = BTreeMap::new();
        for spec in &METRICS {
            let mut v = t;
            for key in spec.path {
                v = &v[*key];
            }
            let x = match v {
                serde_json::Value::Bool(b) => Some(if *b { 1.0 } else { 0.0 }),
                serde_json::Value::Array(a) => Some(a.len() as f64),
                other => other.as_f64(),
            };
            if let Some(x) = x {
                m.insert(spec.name.to_string(), x);
            }
        }
        out.insert(id, m);
    }
    out
}

/// One scenario's run.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ScenarioResult {
    pub name: String,
    pub tags: Vec<String>,
    /// `None` when it ran; else why it could not.
    pub error: Option<String>,
    pub tracks: TrackMetrics,
    pub wall_s: f64,
    /// Per-metric tolerance overrides of the scenario.
    pub tolerance: BTreeMap<String, f64>,
}

/// The baseline file (`reports/baselines/NAME.json`).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Baseline {
    pub schema: String,
    pub scenarios: BTreeMap<String, TrackMetrics>,
}

pub const BASELINE_SCHEMA: &str = "mimic.baseline.v1";

impl Baseline {
    /// The baseline these results would make (scenarios that could not run are left out).
    pub fn from_results(results: &[ScenarioResult], previous: Option<&Baseline>) -> Self {
        let mut scenarios = previous.map(|p| p.scenarios.clone()).unwrap_or_default();
        for r in results.iter().filter(|r| r.error.is_none()) {
            scenarios.insert(r.name.clone(), r.tracks.clone());
        }
        Self { schema: BASELINE_SCHEMA.into(), scenarios }
    }
}

/// One compared figure.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Row {
    pub scenario: String,
    pub track: String,
    pub metric: String,
    pub old: Option<f64>,
    pub new: Option<f64>,
    pub tolerance: f64,
    /// "ok", "improved", "regressed", "new", "missing" or "error".
    pub status: String,
}

/// Compares every result with the baseline.
pub fn compare(results: &[ScenarioResult], baseline: Option<&Baseline>) -> Vec<Row> {
    let mut rows = Vec::new();
    for r in results {
        if let Some(e) = &r.error {
            rows.push(Row { scenario: r.name.clone(), track: String::new(), metric: e.clone(), old: None, new: None, tolerance: 0.0, status: "error".into() });
            continue;
        }
        let old = baseline.and_then(|b| b.scenarios.get(&r.name));
        let mut tracks: Vec<&String> = r.tracks.keys().collect();
        if let Some(o) = old {
            tracks.extend(o.keys().filter(|k| !r.tracks.contains_key(*k)));
        }
        for track in tracks {
            for spec in &METRICS {
                let tol = r.tolerance.get(spec.name).copied().unwrap_or(spec.tolerance);
                let new = r.tracks.get(track).and_then(|m| m.get(spec.name)).copied();
                let before = old.and_then(|o| o.get(track)).and_then(|m| m.get(spec.name)).copied();
                let status = match (before, new) {
                    (None, _) => "new",
                    (Some(_), None) => "missing",
                    (Some(a), Some(b)) => {
                        let worse = match spec.better {
                            Better::Lower => b - a,
                            Better::Higher => a - b,
                        };
                        if worse > tol + 1e-12 {
                            "regressed"
                        } else if worse < -tol - 1e-12 {
                            "improved"
                        } else {
                            "ok"
                        }
                    }
                };
                rows.push(Row { scenario: r.name.clone(), track: track.clone(), metric: spec.name.into(), old: before, new, tolerance: tol, status: status.into() });
            }
        }
    }
    rows
}

/// Rows that fail the run: regressions, missing tracks, scenarios that could not run.
pub fn failures(rows: &[Row]) -> Vec<&Row> {
    rows.iter().filter(|r| matches!(r.status.as_str(), "regressed" | "missing" | "error")).collect()
}

fn num(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.3}")).unwrap_or_else(|| "–".into())
}

/// regress.md: the failures first, then per scenario its status and wall time.
pub fn markdown(results: &[ScenarioResult], rows: &[Row]) -> String {
    let mut s = String::from("# mimic regress\n\n");
    let fails = failures(rows);
    let _ = writeln!(s, "{} scenarios, {} compared figures, **{} failing**.\n", results.len(), rows.len(), fails.len());
    if !fails.is_empty() {
        s.push_str("| scenario | track | metric | old | new | tolerance | status |\n|---|---|---|---|---|---|---|\n");
        for r in &fails {
            let _ = writeln!(s, "| {} | {} | {} | {} | {} | {} | {} |", r.scenario, r.track, r.metric, num(r.old), num(r.new), r.tolerance, r.status);
        }
        s.push('\n');
    }
    s.push_str("| scenario | tags | tracks | improved | regressed | wall (s) |\n|---|---|---|---|---|---|\n");
    for res in results {
        let count = |st: &str| rows.iter().filter(|r| r.scenario == res.name && r.status == st).count();
        let _ = writeln!(s, "| {} | {} | {} | {} | {} | {:.1} |", res.name, res.tags.join(" "), res.tracks.len(), count("improved"), count("regressed") + count("missing") + count("error"), res.wall_s);
    }
    s
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// junit.xml: one testcase per scenario, a failure element per failing figure.
pub fn junit(results: &[ScenarioResult], rows: &[Row]) -> String {
    let failing: Vec<&ScenarioResult> = results.iter().filter(|r| rows.iter().any(|x| x.scenario == r.name && matches!(x.status.as_str(), "regressed" | "missing" | "error"))).collect();
    let total: f64 = results.iter().map(|r| r.wall_s).sum();
    let mut s = format!("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites name=\"mimic regress\" tests=\"{}\" failures=\"{}\" time=\"{total:.3}\">\n<testsuite name=\"scenarios\" tests=\"{}\" failures=\"{}\" time=\"{total:.3}\">\n", results.len(), failing.len(), results.len(), failing.len());
    for r in results {
        let _ = write!(s, "  <testcase classname=\"mimic.regress\" name=\"{}\" time=\"{:.3}\">", xml(&r.name), r.wall_s);
        for row in rows.iter().filter(|x| x.scenario == r.name && matches!(x.status.as_str(), "regressed" | "missing" | "error")) {
            let msg = format!("track {} {}: {} → {} (tolerance {})", row.track, row.metric, num(row.old), num(row.new), row.tolerance);
            let _ = write!(s, "\n    <failure type=\"{}\" message=\"{}\"/>", row.status, xml(&msg));
        }
        s.push_str("</testcase>\n");
    }
    s.push_str("</testsuite>\n</testsuites>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(name: &str, slide: f64, pass: bool) -> ScenarioResult {
        let mut m = BTreeMap::new();
        m.insert("foot_sliding_p95_mm".to_string(), slide);
        m.insert("verdict_pass".to_string(), if pass { 1.0 } else { 0.0 });
        ScenarioResult { name: name.into(), tags: vec![], error: None, tracks: [("0".to_string(), m)].into_iter().collect(), wall_s: 1.0, tolerance: BTreeMap::new() }
    }

    #[test]
    fn a_worse_metric_beyond_its_tolerance_is_a_regression_and_within_it_is_not() {
        let base = Baseline::from_results(&[result("walk", 2.0, true), result("run", 2.0, true)], None);
        let rows = compare(&[result("walk", 3.5, true), result("run", 2.9, false)], Some(&base));
        let status = |s: &str, m: &str| rows.iter().find(|r| r.scenario == s && r.metric == m).unwrap().status.clone();
        assert_eq!(status("walk", "foot_sliding_p95_mm"), "regressed");
        assert_eq!(status("run", "foot_sliding_p95_mm"), "ok");
        assert_eq!(status("run", "verdict_pass"), "regressed");
        let names: Vec<String> = failures(&rows).iter().map(|r| format!("{} {}", r.scenario, r.metric)).collect();
        assert_eq!(names, ["walk foot_sliding_p95_mm", "run verdict_pass"]);
        assert!(junit(&[result("walk", 3.5, true)], &rows).contains("failures=\"1\""));
    }

    #[test]
    fn a_scenario_not_in_the_baseline_is_new_not_failing() {
        let rows = compare(&[result("walk", 3.0, true)], Some(&Baseline::default()));
        assert!(rows.iter().all(|r| r.status == "new"));
        assert!(failures(&rows).is_empty());
    }
}
