//! `mimic tune` end to end: the search recovers the known optimum of a synthetic objective
//! (TPE and CMA-ES; better than random search on the same budget), a two-objective study finds
//! the known Pareto set, tuning a real scenario improves on its starting config and best.toml
//! loads back as a config, an interrupted study resumes, and bad arguments are clear errors.

use std::path::Path;
use std::process::{Command, Output};

use mimic::config::Config;

fn mimic(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mimic")).args(args).output().unwrap()
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn p(x: &Path) -> &str {
    x.to_str().unwrap()
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("tune.json")).unwrap()).unwrap()
}

fn complete(s: &serde_json::Value) -> Vec<&serde_json::Value> {
    s["trials"].as_array().unwrap().iter().filter(|t| t["state"] == "complete").collect()
}

fn best_value(s: &serde_json::Value) -> f64 {
    complete(s).iter().map(|t| t["values"][0].as_f64().unwrap()).fold(f64::INFINITY, f64::min)
}

/// Position of v in [lo, hi] on a log scale.
fn unit_log(v: f64, lo: f64, hi: f64) -> f64 {
    (v.ln() - lo.ln()) / (hi.ln() - lo.ln())
}

const PARAMS3: [&str; 6] = ["--param", "ground.slide_weight=1:10000:log", "--param", "ground.contact_sigma_m=0.01:0.2", "--param", "smooth.latent_weight=0.1:10:log"];
const OPTIMUM3: &str = "ground.slide_weight=300,ground.contact_sigma_m=0.03,smooth.latent_weight=3";

/// A 60-trial study on the synthetic objective (3 parameters) with `sampler`.
fn synthetic_study(tmp: &Path, sampler: &str) -> serde_json::Value {
    let out = tmp.join(sampler);
    let db = format!("sqlite:///{}", tmp.join(format!("{sampler}.db")).display());
    let mut args = vec!["tune", "--synthetic", OPTIMUM3, "--trials", "60", "--sampler", sampler, "--out", p(&out), "--storage", &db, "--study", "s"];
    args.extend(PARAMS3);
    let o = mimic(&args);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    summary(&out)
}

#[test]
fn tuning_recovers_the_known_optimum_of_a_synthetic_objective() {
    let tmp = tempfile::tempdir().unwrap();
    let random = best_value(&synthetic_study(tmp.path(), "random"));
    for sampler in ["tpe", "cmaes"] {
        let s = synthetic_study(tmp.path(), sampler);
        assert_eq!(complete(&s).len(), 60, "{sampler}");
        let best = best_value(&s);
        // within 0.1 of the optimum in the unit cube (objective = squared unit distance), and
        // closer than random search gets with the same 60 trials
        assert!(best < 0.01, "{sampler}: best squared unit distance {best}");
        assert!(best < random, "{sampler}: {best} is not better than random search's {random}");
        // best.toml holds the best trial's values, and loads as a config
        let best_toml = tmp.path().join(sampler).join("best.toml");
        let cfg = Config::load(Some(&best_toml), &[]).unwrap();
        let chosen = s["chosen"].as_u64().unwrap() as usize;
        let t = &s["trials"][chosen];
        assert_eq!(cfg.ground.slide_weight, t["params"]["ground.slide_weight"].as_f64().unwrap());
        assert_eq!(cfg.smooth.latent_weight, t["params"]["smooth.latent_weight"].as_f64().unwrap());
        assert!((unit_log(cfg.ground.slide_weight, 1.0, 1e4) - unit_log(300.0, 1.0, 1e4)).abs() < 0.1, "{sampler}: slide_weight {}", cfg.ground.slide_weight);
    }
}

#[test]
fn a_two_objective_study_finds_the_known_pareto_set() {
    // f0 = |u − a|², f1 = |u − b|² in unit coordinates: the Pareto set is the segment a–b
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = ((unit_log(10.0, 1.0, 1e4), (0.03 - 0.01) / 0.19), (unit_log(1000.0, 1.0, 1e4), (0.15 - 0.01) / 0.19));
    let to_segment = |u: (f64, f64)| {
        let (vx, vy) = (b.0 - a.0, b.1 - a.1);
        let t = (((u.0 - a.0) * vx + (u.1 - a.1) * vy) / (vx * vx + vy * vy)).clamp(0.0, 1.0);
        (u.0 - a.0 - t * vx).hypot(u.1 - a.1 - t * vy)
    };
    for sampler in ["tpe", "nsga2"] {
        let out = tmp.path().join(sampler);
        let db = format!("sqlite:///{}", tmp.path().join(format!("{sampler}.db")).display());
        let o = mimic(&[
            "tune", "--param", "ground.slide_weight=1:10000:log", "--param", "ground.contact_sigma_m=0.01:0.2",
            "--synthetic", "ground.slide_weight=10,ground.contact_sigma_m=0.03", "--synthetic", "ground.slide_weight=1000,ground.contact_sigma_m=0.15",
            "--sampler", sampler, "--trials", "80", "--out", p(&out), "--storage", &db,
        ]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        let s = summary(&out);
        let dist = |t: &serde_json::Value| to_segment((unit_log(t["params"]["ground.slide_weight"].as_f64().unwrap(), 1.0, 1e4), (t["params"]["ground.contact_sigma_m"].as_f64().unwrap() - 0.01) / 0.19));
        let front: Vec<f64> = s["front"].as_array().unwrap().iter().map(|n| dist(&s["trials"][n.as_u64().unwrap() as usize])).collect();
        let mut all: Vec<f64> = complete(&s).iter().map(|t| dist(t)).collect();
        all.sort_by(f64::total_cmp);
        let mean_front = front.iter().sum::<f64>() / front.len() as f64;
        assert!(front.len() >= 5, "{sampler}: front of {}", front.len());
        assert!(mean_front < all[all.len() / 2], "{sampler}: the front ({mean_front}) is no nearer the Pareto set than the median trial ({})", all[all.len() / 2]);
        if sampler == "tpe" {
            assert!(mean_front < 0.1, "tpe: front mean distance to the Pareto set {mean_front}");
        }
        let svg = std::fs::read_to_string(out.join("pareto.svg")).unwrap();
        assert!(svg.contains("<svg") && svg.contains("Pareto front") && svg.matches("<circle").count() >= 80, "pareto.svg draws every trial");
    }
}

#[test]
fn tuning_a_real_scenario_improves_on_its_start_and_resumes_when_interrupted() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("walk");
    let db = format!("sqlite:///{}", tmp.path().join("walk.db").display());
    // a poor start: a 5 mm swing clearance lets the robot's swing toe graze the floor (its
    // stance sliding p95 on this clip is then ~10× the gate); the study starts there
    let start = ["--set", "retarget.swing_clearance_m=0.005"];
    let run = |trials: &str| {
        let mut args = vec!["tune", "walk_normal_002", "--param", "retarget.swing_clearance_m=0.005:0.05", "--param", "ground.slide_weight=10:1000:log", "--trials", trials, "--out", p(&out), "--storage", &db, "--study", "walk"];
        args.extend(start);
        mimic(&args)
    };
    let o = run("6");
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let s = summary(&out);
    assert_eq!(complete(&s).len(), 6, "{}", text(&o));
    // trial 0 ran the config's own values; each trial's figures come from its own parameters
    let defaults = Config::default();
    let t0 = &s["trials"][0];
    assert_eq!(s["defaults_trial"], 0);
    assert_eq!(t0["params"]["ground.slide_weight"].as_f64().unwrap(), defaults.ground.slide_weight);
    assert_eq!(t0["params"]["retarget.swing_clearance_m"].as_f64().unwrap(), 0.005);
    let default_value = t0["values"][0].as_f64().unwrap();
    let best = best_value(&s);
    assert!(best < default_value, "no trial improved on the start ({default_value}): {}", text(&o));
    let figures: Vec<String> = complete(&s).iter().map(|t| t["attrs"]["figures"].to_string()).collect();
    assert!(figures.iter().skip(1).any(|f| f != &figures[0]), "every trial has the defaults' figures: the parameters were not applied");
    for term in ["recon.foot_sliding_mm", "recon.rte_percent", "robot.foot_sliding_p95_mm", "robot.assist_force_max"] {
        assert!(t0["attrs"]["figures"][term].as_f64().is_some(), "{term} missing: {}", t0["attrs"]);
    }
    // the same study again with a larger budget: 3 more trials, the earlier ones kept
    let o = run("9");
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let s2 = summary(&out);
    let numbers: Vec<u64> = s2["trials"].as_array().unwrap().iter().map(|t| t["number"].as_u64().unwrap()).collect();
    assert_eq!(numbers, (0..9).collect::<Vec<u64>>());
    assert_eq!(s2["trials"][0]["values"], s["trials"][0]["values"]);
    assert_eq!(s2["trials"].as_array().unwrap().iter().filter(|t| t["params"] == t0["params"]).count(), 1, "the defaults run once per study");
    assert!(std::fs::read_to_string(out.join("trials.md")).unwrap().contains("| 0 | complete | defaults"));
}

#[test]
fn bad_tuning_arguments_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let db = format!("sqlite:///{}", tmp.path().join("e.db").display());
    let o_dir = tmp.path().join("o");
    let base = ["--out", p(&o_dir), "--storage", &db];
    let cases: [(Vec<&str>, &[&str]); 5] = [
        (vec!["tune", "walk_normal_002", "--param", "ground.slide_wieght=1:10"], &["slide_wieght", "slide_weight"]),
        (vec!["tune", "walk_normal_002", "--param", "ground.slide_weight=10:1"], &["LOW must be below HIGH"]),
        (vec!["tune", "walk_normal_002", "--param", "ground.slide_weight=1:10", "--objective", "recon.slidin"], &["recon.slidin", "recon.foot_sliding_mm"]),
        (vec!["tune", "videomimic_multihuman_example", "--param", "ground.slide_weight=1:10", "--objective", "recon.rte_percent"], &["no ground truth", "robot.*"]),
        (vec!["tune", "no_such_scenario", "--param", "ground.slide_weight=1:10"], &["no_such_scenario", "walk_normal_002"]),
    ];
    for (mut args, expected) in cases {
        args.extend(base);
        let o = mimic(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", text(&o));
        for e in expected {
            assert!(text(&o).contains(e), "{args:?}: `{e}` not in {}", text(&o));
        }
    }
    // CMA-ES optimises one objective
    let o = mimic(&["tune", "--param", "ground.slide_weight=1:10", "--synthetic", "ground.slide_weight=2", "--synthetic", "ground.slide_weight=5", "--sampler", "cmaes", "--out", p(&o_dir), "--storage", &db]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("cmaes") && text(&o).contains("one objective"), "{}", text(&o));
    assert!(!o_dir.join("best.toml").exists());
}
