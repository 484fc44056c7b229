//! `mimic regress` end to end on small suites in a temporary folder: a planted regression
//! (deliberately worse contact detection) is caught and named, the baseline changes only with
//! --update-baseline, shards partition the shipped suite, shard runs merge, and a missing or
//! changed input is a clear error before anything runs.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn mimic(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mimic")).args(args).output().unwrap()
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn shared() -> PathBuf {
    crate::common::paths().shared_data().expect("shared data")
}

/// A scenario file for a shared clip, with extra TOML appended.
fn scenario(dir: &Path, name: &str, input: &str, extra: &str) {
    let sha = mimic::report::sha256_of(&shared().join(input)).unwrap();
    std::fs::write(dir.join(format!("{name}.toml")), format!("input = \"{input}\"\nsha256 = \"{sha}\"\ntags = [\"t\"]\n{extra}")).unwrap();
}

fn p(x: &Path) -> &str {
    x.to_str().unwrap()
}

#[test]
fn a_planted_regression_is_caught_named_and_the_baseline_is_kept() {
    let tmp = tempfile::tempdir().unwrap();
    let (suite, baseline) = (tmp.path().join("suite"), tmp.path().join("base.json"));
    std::fs::create_dir_all(&suite).unwrap();
    let data = shared();
    let root = p(&data);
    scenario(&suite, "walk", "mocap/bandai_namco/dataset-1_walk_normal_002.bvh", "");
    let o = mimic(&["regress", p(&suite), "--baseline", p(&baseline), "--update-baseline", "--data-root", root, "--out", p(&tmp.path().join("o1"))]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let written = std::fs::read(&baseline).unwrap();
    // the same run again: nothing regresses, the baseline is untouched
    let o = mimic(&["regress", p(&suite), "--baseline", p(&baseline), "--data-root", root, "--out", p(&tmp.path().join("o2"))]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(std::fs::read(&baseline).unwrap(), written);
    // worse contact detection (no human foot counts as planted): caught, named, exit 1
    scenario(&suite, "walk", "mocap/bandai_namco/dataset-1_walk_normal_002.bvh", "[set]\n\"retarget.contact_height_m\" = 0.0\n");
    let out3 = tmp.path().join("o3");
    let o = mimic(&["regress", p(&suite), "--baseline", p(&baseline), "--data-root", root, "--out", p(&out3)]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("REGRESSION walk track 0 verdict_pass: 1.000 → 0.000"), "{stdout}");
    assert!(stdout.contains("REGRESSION walk track 0 tracking_error_mean_mm"), "{stdout}");
    let junit = std::fs::read_to_string(out3.join("junit.xml")).unwrap();
    assert!(junit.contains("<testcase classname=\"mimic.regress\" name=\"walk\"") && junit.contains("<failure type=\"regressed\""), "{junit}");
    assert!(std::fs::read_to_string(out3.join("regress.md")).unwrap().contains("| walk | 0 | verdict_pass | 1.000 | 0.000 |"));
    assert_eq!(std::fs::read(&baseline).unwrap(), written, "a failing run must not touch the baseline");
    // the same planted change from the command line reaches the runs too
    scenario(&suite, "walk", "mocap/bandai_namco/dataset-1_walk_normal_002.bvh", "");
    let o = mimic(&["regress", p(&suite), "--baseline", p(&baseline), "--data-root", root, "--out", p(&tmp.path().join("o4")), "--set", "retarget.contact_height_m=0.0"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("REGRESSION walk track 0 verdict_pass: 1.000 → 0.000"), "{}", text(&o));
}

#[test]
fn shards_partition_the_shipped_suite_and_their_runs_merge() {
    let listed = |args: &[&str]| -> Vec<String> {
        let o = mimic(&[&["regress", "--list"], args].concat());
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        String::from_utf8_lossy(&o.stdout).lines().map(|l| l.split('\t').next().unwrap().to_string()).collect()
    };
    let all = listed(&[]);
    assert!(all.len() >= 20, "{all:?}");
    let mut joined: Vec<String> = (1..=3).flat_map(|i| listed(&["--shard", &format!("{i}/3")])).collect();
    joined.sort();
    let mut sorted = all.clone();
    sorted.sort();
    assert_eq!(joined, sorted, "each scenario in exactly one of 3 shards");
    assert!(!listed(&["--tag", "ci"]).is_empty());
    // two tiny shards run and merge into one report with both scenarios
    let tmp = tempfile::tempdir().unwrap();
    let suite = tmp.path().join("suite");
    std::fs::create_dir_all(&suite).unwrap();
    scenario(&suite, "walk", "mocap/bandai_namco/dataset-1_walk_normal_002.bvh", "");
    scenario(&suite, "run", "mocap/bandai_namco/dataset-1_run_normal_001.bvh", "");
    let data = shared();
    let (a, b, m) = (tmp.path().join("s1"), tmp.path().join("s2"), tmp.path().join("merged"));
    let base = tmp.path().join("none.json");
    for (shard, out) in [("1/2", &a), ("2/2", &b)] {
        let o = mimic(&["regress", p(&suite), "--shard", shard, "--data-root", p(&data), "--baseline", p(&base), "--out", p(out)]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    }
    let o = mimic(&["regress", "--merge", p(&a), p(&b), "--baseline", p(&base), "--out", p(&m)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let merged: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(m.join("regress.json")).unwrap()).unwrap();
    let names: Vec<&str> = merged["results"].as_array().unwrap().iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["run", "walk"]);
    assert!(!base.exists(), "no baseline is written without --update-baseline");
}

#[test]
fn a_missing_data_root_or_a_changed_input_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let o = mimic(&["regress", "--tag", "ci", "--data-root", "/nonexistent/data"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("data root /nonexistent/data does not exist"), "{}", text(&o));
    let suite = tmp.path().join("suite");
    std::fs::create_dir_all(&suite).unwrap();
    std::fs::write(suite.join("walk.toml"), "input = \"mocap/bandai_namco/dataset-1_walk_normal_002.bvh\"\nsha256 = \"0000\"\n").unwrap();
    let o = mimic(&["regress", p(&suite), "--data-root", p(&shared())]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("walk: mocap/bandai_namco/dataset-1_walk_normal_002.bvh has sha256") && text(&o).contains("expects 0000"), "{}", text(&o));
    let o = mimic(&["regress", p(&suite), "--tag", "nightly"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("no scenario") && text(&o).contains("nightly"), "{}", text(&o));
}
