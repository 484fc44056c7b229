//! What `mimic tune` writes: every trial as a table (markdown, CSV), tune.json, the Pareto
//! front (or best-so-far) plot as SVG inside pareto.html, and best.toml, the overlay to pass
//! back with `--config`.

use std::collections::BTreeMap;
use std::fmt::Write;

use serde::Serialize;

use super::{ParamSpec, StudyTrial, TrialState};
use crate::report::{esc, scatter_chart};

/// A finished run's view of the study.
#[derive(Debug, Clone, Serialize)]
pub struct TuneSummary {
    pub schema: &'static str,
    pub study: String,
    pub storage: String,
    pub sampler: String,
    pub seed: u64,
    pub scenarios: Vec<String>,
    pub params: Vec<ParamSpec>,
    /// One readable sum per objective.
    pub objectives: Vec<String>,
    /// The figures each trial keeps (columns of the table).
    pub terms: Vec<String>,
    pub trials: Vec<StudyTrial>,
    /// Pareto front (or the single best trial), by trial number.
    pub front: Vec<usize>,
    /// The trial best.toml holds: the front's member with the smallest sum of objectives.
    pub chosen: Option<usize>,
    /// The trial that ran the config's own values, when it was queued.
    pub defaults_trial: Option<usize>,
    pub optuna_version: String,
}

impl TuneSummary {
    /// Picks the front member with the smallest objective sum.
    pub fn choose(trials: &[StudyTrial], front: &[usize]) -> Option<usize> {
        let sum = |t: &StudyTrial| t.values.as_ref().map(|v| v.iter().sum::<f64>()).unwrap_or(f64::INFINITY);
        trials.iter().filter(|t| front.contains(&t.number)).min_by(|a, b| sum(a).total_cmp(&sum(b))).map(|t| t.number)
    }

    fn trial(&self, number: usize) -> Option<&StudyTrial> {
        self.trials.iter().find(|t| t.number == number)
    }
}

fn fmt(v: f64) -> String {
    if !v.is_finite() {
        "–".into()
    } else if v != 0.0 && (v.abs() >= 1e4 || v.abs() < 1e-3) {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

fn state_name(s: TrialState) -> &'static str {
    match s {
        TrialState::Running => "running",
        TrialState::Waiting => "waiting",
        TrialState::Complete => "complete",
        TrialState::Pruned => "pruned",
        TrialState::Fail => "fail",
    }
}

/// A trial's figure for `term`: the mean over its scenarios (kept in attrs by the worker).
fn figure(t: &StudyTrial, term: &str) -> f64 {
    t.attrs.get("figures").and_then(|f| f.get(term)).and_then(|v| v.as_f64()).unwrap_or(f64::NAN)
}

/// Rows of the trial table: number, state, mark, objective values, params, figures.
fn table(s: &TuneSummary) -> (Vec<String>, Vec<Vec<String>>) {
    let mut head = vec!["trial".to_string(), "state".into(), "mark".into()];
    head.extend((0..s.objectives.len()).map(|k| format!("objective {k}")));
    head.extend(s.params.iter().map(|p| p.key.clone()));
    head.extend(s.terms.iter().cloned());
    head.push("worker".into());
    let rows = s
        .trials
        .iter()
        .map(|t| {
            let mut mark = Vec::new();
            if Some(t.number) == s.defaults_trial {
                mark.push("defaults");
            }
            if s.front.contains(&t.number) {
                mark.push(if s.objectives.len() > 1 { "front" } else { "best" });
            }
            if Some(t.number) == s.chosen && s.objectives.len() > 1 {
                mark.push("chosen");
            }
            let mut row = vec![t.number.to_string(), state_name(t.state).into(), mark.join(" ")];
            for k in 0..s.objectives.len() {
                row.push(t.values.as_ref().and_then(|v| v.get(k)).map(|v| fmt(*v)).unwrap_or_else(|| "–".into()));
            }
            row.extend(s.params.iter().map(|p| t.params.get(&p.key).map(|v| fmt(*v)).unwrap_or_else(|| "–".into())));
            row.extend(s.terms.iter().map(|term| fmt(figure(t, term))));
            row.push(t.attrs.get("worker").and_then(|w| w.as_str()).unwrap_or("").to_string());
            row
        })
        .collect();
    (head, rows)
}

/// The trial table as markdown, with the objectives and the chosen trial above it.
pub fn trials_markdown(s: &TuneSummary) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# mimic tune: study `{}`\n", s.study);
    let _ = writeln!(out, "- storage: `{}`; sampler {} (seed {}); Optuna {}", s.storage, s.sampler, s.seed, s.optuna_version);
    let _ = writeln!(out, "- scenarios: {}", s.scenarios.join(", "));
    for (k, o) in s.objectives.iter().enumerate() {
        let _ = writeln!(out, "- objective {k} (minimised, mean over scenarios): {o}");
    }
    let done = s.trials.iter().filter(|t| t.state == TrialState::Complete).count();
    let _ = writeln!(out, "- trials: {} ({} complete)", s.trials.len(), done);
    if let (Some(c), Some(d)) = (s.chosen.and_then(|n| s.trial(n)), s.defaults_trial.and_then(|n| s.trial(n))) {
        let v = |t: &StudyTrial| t.values.as_ref().map(|v| v.iter().map(|x| fmt(*x)).collect::<Vec<_>>().join(", ")).unwrap_or_else(|| "–".into());
        let _ = writeln!(out, "- best.toml is trial {} ({}); the defaults (trial {}) scored {}", c.number, v(c), d.number, v(d));
    }
    let (head, rows) = table(s);
    let _ = writeln!(out, "\n| {} |", head.join(" | "));
    let _ = writeln!(out, "|{}", "---|".repeat(head.len()));
    for r in rows {
        let _ = writeln!(out, "| {} |", r.join(" | "));
    }
    out
}

/// The trial table as CSV.
pub fn trials_csv(s: &TuneSummary) -> String {
    let (head, rows) = table(s);
    let mut out = head.join(",") + "\n";
    for r in rows {
        out += &(r.iter().map(|c| if c.contains(',') { format!("\"{c}\"") } else { c.clone() }).collect::<Vec<_>>().join(",") + "\n");
    }
    out
}

/// The Pareto front of objectives 0 and 1 over every complete trial, or for one objective the
/// value per trial with its best-so-far line.
pub fn pareto_svg(s: &TuneSummary) -> String {
    let done: Vec<&StudyTrial> = s.trials.iter().filter(|t| t.state == TrialState::Complete && t.values.is_some()).collect();
    let vals = |t: &StudyTrial| t.values.clone().unwrap_or_default();
    if s.objectives.len() > 1 {
        let pts: Vec<(f64, f64)> = done.iter().map(|t| (vals(t)[0], vals(t)[1])).collect();
        let mut front: Vec<(f64, f64)> = done.iter().filter(|t| s.front.contains(&t.number)).map(|t| (vals(t)[0], vals(t)[1])).collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        scatter_chart(&format!("Pareto front of study {} ({} trials)", s.study, done.len()), "objective 0", "objective 1", &pts, &front, "Pareto front", true)
    } else {
        let pts: Vec<(f64, f64)> = done.iter().map(|t| (t.number as f64, vals(t)[0])).collect();
        let mut best = Vec::new();
        let mut so_far = f64::INFINITY;
        for &(x, y) in &pts {
            if y < so_far {
                so_far = y;
                best.push((x, y));
            }
        }
        scatter_chart(&format!("Objective per trial, study {} ({} trials)", s.study, done.len()), "trial", "objective (lower is better)", &pts, &best, "best so far", true)
    }
}

/// pareto.html: the plot and the trial table, self-contained.
pub fn pareto_html(s: &TuneSummary) -> String {
    let (head, rows) = table(s);
    let mut out = String::from("<!doctype html><html><head><meta charset=\"utf-8\"><title>mimic tune</title><style>body{font-family:sans-serif;margin:1.5em}table{border-collapse:collapse;font-size:12px}td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}tr.front{background:#e8f0ff}</style></head><body>");
    let _ = write!(out, "<h1>mimic tune: study {}</h1><p>", esc(&s.study));
    for (k, o) in s.objectives.iter().enumerate() {
        let _ = write!(out, "objective {k} (minimised): <code>{}</code><br>", esc(o));
    }
    let _ = write!(out, "scenarios: {}; sampler {} (seed {})</p><figure data-plot=\"pareto\">{}</figure><table><tr>", esc(&s.scenarios.join(", ")), esc(&s.sampler), s.seed, pareto_svg(s));
    for h in &head {
        let _ = write!(out, "<th>{}</th>", esc(h));
    }
    out += "</tr>";
    for (t, r) in s.trials.iter().zip(rows) {
        let class = if s.front.contains(&t.number) { " class=\"front\"" } else { "" };
        let _ = write!(out, "<tr{class}>");
        for c in r {
            let _ = write!(out, "<td>{}</td>", esc(&c));
        }
        out += "</tr>";
    }
    out + "</table></body></html>\n"
}

/// best.toml: the chosen trial's values as a config overlay (`--config best.toml`).
pub fn best_overlay(s: &TuneSummary) -> Option<String> {
    let t = s.trial(s.chosen?)?;
    let mut sections: BTreeMap<String, Vec<(String, String)>> = BTreeMap::new();
    for p in &s.params {
        let v = *t.params.get(&p.key)?;
        let (section, key) = p.key.rsplit_once('.').unwrap_or(("", &p.key));
        let value = if p.int { format!("{}", v.round() as i64) } else { format!("{v:?}") };
        sections.entry(section.to_string()).or_default().push((key.to_string(), value));
    }
    let mut out = format!("# mimic tune: study {}, trial {} of {}\n", s.study, t.number, s.trials.len());
    for (k, o) in s.objectives.iter().enumerate() {
        let _ = writeln!(out, "# objective {k} = {} ({})", t.values.as_ref().and_then(|v| v.get(k)).map(|v| fmt(*v)).unwrap_or_default(), o);
    }
    let _ = writeln!(out, "# scenarios: {}\n# use: mimic validate INPUT --config best.toml", s.scenarios.join(", "));
    for (section, keys) in sections {
        if !section.is_empty() {
            let _ = writeln!(out, "\n[{section}]");
        }
        for (k, v) in keys {
            let _ = writeln!(out, "{k} = {v}");
        }
    }
    Some(out)
}
