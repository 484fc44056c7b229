//! One trial's figures: each scenario run through the pipeline with the trial's config.
//! A mocap scenario is the reconstruction benchmark (seen by the virtual camera, degraded,
//! placed in the world, measured against the mocap) and then the robot (retargeted and
//! validated in MuJoCo + rapier); a video or observation scenario has only the robot figures.
//! Inputs are read (videos perceived) once per evaluator, not once per trial.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::{Objective, ParamSpec, TermSource, TuneError};
use crate::body::HumanMotion;
use crate::config::Config;
use crate::perceive::Observations;
use crate::pipeline::{InputKind, NoProgress, Source, TrackRun, place_people, read_source, retarget_people, validate_people};
use crate::project::ProjectPaths;
use crate::recon::{VirtualCamera, measure, observe};
use crate::regress::{METRICS, Scenario};
use crate::validate::Validator;

/// A scenario's figures for one trial (term name → figure, in the term's unit).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct TrialFigures {
    pub scenario: String,
    pub figures: BTreeMap<String, f64>,
}

/// A scenario read once: the mocap truth, or the tracked observations.
struct Prepared {
    name: String,
    input: PathBuf,
    set: Vec<String>,
    data: PreparedData,
}

/// One per scenario, so the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
enum PreparedData {
    Truth(Box<HumanMotion>),
    Observed(Source),
}

/// Evaluates trials on a fixed list of scenarios.
pub struct TrialEvaluator {
    scenarios: Vec<Prepared>,
    /// Open only when a robot term is asked for.
    validator: Option<Validator>,
    need_robot: bool,
    recon_seeds: Vec<u64>,
}

/// The robot terms and the regress metric each reads from a track's report.
const ROBOT_FIGURES: [(&str, &str); 4] = [
    ("robot.foot_sliding_p95_mm", "foot_sliding_p95_mm"),
    ("robot.assist_force_max", "assist_force_max"),
    ("robot.pelvis_acceleration_max_g", "pelvis_acceleration_max_g"),
    ("robot.tracking_error_mean_mm", "tracking_error_mean_mm"),
];

impl TrialEvaluator {
    /// Reads every scenario's input (`inputs[i]` is scenario i's resolved path) and opens the
    /// engines the objective needs. `recon_seeds` degradations are averaged per mocap trial.
    pub fn prepare(scenarios: &[Scenario], inputs: &[PathBuf], base: &Config, paths: &ProjectPaths, objective: &Objective, recon_seeds: usize) -> Result<Self, TuneError> {
        let mut prepared = Vec::new();
        for (s, input) in scenarios.iter().zip(inputs) {
            let cfg = configured(base, &s.set_args(), &[], &s.name)?;
            let source = read_source(input, &cfg, paths, &mut NoProgress, &mut Vec::new()).map_err(|e| trial_err(0, &s.name)(e.to_string()))?;
            let data = match source {
                Source::Mocap(h) => PreparedData::Truth(h),
                observed => {
                    if let Some(term) = objective.term_names().into_iter().find(|n| n.starts_with("recon.")) {
                        return Err(TuneError::NoGroundTruth { scenario: s.name.clone(), input: input.display().to_string(), term: term.into() });
                    }
                    PreparedData::Observed(observed)
                }
            };
            prepared.push(Prepared { name: s.name.clone(), input: input.clone(), set: s.set_args(), data });
        }
        let need_robot = objective.needs(TermSource::Robot);
        let validator = if need_robot { Some(Validator::open(paths, base).map_err(|e| trial_err(0, "engines")(e.to_string()))?) } else { None };
        Ok(Self { scenarios: prepared, validator, need_robot, recon_seeds: (1..=recon_seeds.max(1) as u64).collect() })
    }

    /// The figures of every scenario with the trial's `params` (`key=value` overrides) on `base`.
    pub fn evaluate(&self, number: usize, base: &Config, params: &[String]) -> Result<Vec<TrialFigures>, TuneError> {
        self.scenarios.iter().map(|s| self.evaluate_one(number, s, base, params)).collect()
    }

    fn evaluate_one(&self, number: usize, s: &Prepared, base: &Config, params: &[String]) -> Result<TrialFigures, TuneError> {
        let cfg = configured(base, &s.set, params, &s.name)?;
        let err = trial_err(number, &s.name);
        let mut runs = Vec::new();
        match &s.data {
            PreparedData::Truth(truth) => {
                for &seed in &self.recon_seeds {
                    let camera = VirtualCamera::beside(truth, &cfg.recon);
                    let obs: Observations = observe(truth, &camera, &cfg.recon, seed);
                    let source = Source::Observed { obs, video: None, kind: InputKind::Observations };
                    let (people, _, _) = place_people(&s.input, &source, &cfg, &mut NoProgress, &mut Vec::new()).map_err(|e| err(e.to_string()))?;
                    let person = people.iter().max_by_key(|p| p.human.n_frames).ok_or_else(|| err("no person placed".into()))?;
                    let mut figs = recon_figures(truth, &person.human);
                    if self.need_robot {
                        let tracks = self.robot_run(&s.input, people, &cfg).map_err(&err)?;
                        figs.extend(robot_figures(&tracks));
                    }
                    runs.push(figs);
                }
            }
            PreparedData::Observed(source) => {
                let (people, _, _) = place_people(&s.input, source, &cfg, &mut NoProgress, &mut Vec::new()).map_err(|e| err(e.to_string()))?;
                let tracks = self.robot_run(&s.input, people, &cfg).map_err(&err)?;
                runs.push(robot_figures(&tracks));
            }
        }
        Ok(TrialFigures { scenario: s.name.clone(), figures: mean_figures(&runs) })
    }

    fn robot_run(&self, input: &Path, people: Vec<crate::pipeline::Person>, cfg: &Config) -> Result<Vec<TrackRun>, String> {
        let v = self.validator.as_ref().expect("engines open when robot terms are asked for");
        let retargeted = retarget_people(input, people, v, cfg, &mut NoProgress, &mut Vec::new()).map_err(|e| e.to_string())?;
        validate_people(input, retargeted, v, cfg, &mut NoProgress, &mut Vec::new()).map_err(|e| e.to_string())
    }
}

fn trial_err(number: usize, scenario: &str) -> impl Fn(String) -> TuneError + '_ {
    move |reason| TuneError::Trial { number, scenario: scenario.to_string(), reason }
}

/// `base` with the scenario's overrides, then the trial's.
fn configured(base: &Config, set: &[String], params: &[String], scenario: &str) -> Result<Config, TuneError> {
    let mut cfg = base.clone();
    for a in set.iter().chain(params) {
        cfg.apply_override(a).map_err(|e| TuneError::Trial { number: 0, scenario: scenario.to_string(), reason: e.to_string() })?;
    }
    Ok(cfg)
}

/// The reconstruction terms of the estimate against the truth.
fn recon_figures(truth: &HumanMotion, estimate: &HumanMotion) -> BTreeMap<String, f64> {
    let m = measure(truth, estimate);
    BTreeMap::from([
        ("recon.foot_sliding_mm".to_string(), m.foot_sliding_mm_per_frame),
        ("recon.rte_percent".to_string(), m.rte_percent),
        ("recon.jitter_ratio".to_string(), m.jitter_10m_s3 / m.truth_jitter_10m_s3.max(1e-9)),
        ("recon.penetration_mm".to_string(), m.penetration_mean_mm),
        ("recon.w_mpjpe_mm".to_string(), m.w_mpjpe100_mm),
    ])
}

/// The robot terms, averaged over the tracks (read as `mimic regress` reads report.json).
fn robot_figures(tracks: &[TrackRun]) -> BTreeMap<String, f64> {
    let per_track: Vec<BTreeMap<String, f64>> = tracks
        .iter()
        .map(|t| {
            let json = serde_json::to_value(&t.report).unwrap_or_default();
            let mut figs = BTreeMap::new();
            for (term, metric) in ROBOT_FIGURES {
                let spec = METRICS.iter().find(|m| m.name == metric).expect("regress metric");
                let v = spec.path.iter().fold(&json, |node, key| &node[*key]);
                figs.insert(term.to_string(), v.as_f64().unwrap_or(f64::NAN));
            }
            figs.insert("robot.failed_checks".to_string(), t.report.verdict.failed.len() as f64);
            figs
        })
        .collect();
    mean_figures(&per_track)
}

/// The per-key mean of several runs' figures.
fn mean_figures(runs: &[BTreeMap<String, f64>]) -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    for key in runs.iter().flat_map(|r| r.keys()).collect::<std::collections::BTreeSet<_>>() {
        let vals: Vec<f64> = runs.iter().filter_map(|r| r.get(key).copied()).collect();
        out.insert(key.clone(), vals.iter().sum::<f64>() / vals.len().max(1) as f64);
    }
    out
}

/// The synthetic objective `mimic tune --synthetic` evaluates: the squared distance, in the
/// search space's unit coordinates (log where log), from `values` to `optimum`. Its minimum, 0,
/// is known, so a test can check that the search finds it.
pub fn synthetic_objective(params: &[ParamSpec], values: &BTreeMap<String, f64>, optimum: &BTreeMap<String, f64>) -> f64 {
    params.iter().map(|p| {
        let (x, o) = (values.get(&p.key).copied().unwrap_or(f64::NAN), optimum.get(&p.key).copied().unwrap_or(f64::NAN));
        (p.unit(x) - p.unit(o)).powi(2)
    }).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_synthetic_objective_is_zero_at_its_optimum_and_grows_in_unit_space() {
        let c = Config::default();
        let p = vec![ParamSpec::parse("ground.slide_weight=1:10000:log", &c).unwrap(), ParamSpec::parse("ground.contact_sigma_m=0.01:0.2", &c).unwrap()];
        let opt = BTreeMap::from([("ground.slide_weight".to_string(), 100.0), ("ground.contact_sigma_m".to_string(), 0.1)]);
        assert_eq!(synthetic_objective(&p, &opt, &opt), 0.0);
        // a decade off in a 4-decade log range is 0.25 of the unit interval
        let off = BTreeMap::from([("ground.slide_weight".to_string(), 1000.0), ("ground.contact_sigma_m".to_string(), 0.1)]);
        assert!((synthetic_objective(&p, &off, &opt) - 0.0625).abs() < 1e-12);
    }
}
