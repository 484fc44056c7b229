//! `mimic check` end to end, the two CSV layouts, and the report.json schema (golden key list).

use std::path::{Path, PathBuf};
use std::process::Command;

use mimic::config::Config;
use mimic::io::g1_csv::{CsvLayout, read_robot_csv, write_robot_csv};
use mimic::robot::RobotMotion;
use mimic::validate::{Validator, standing_motion};
use nalgebra::{UnitQuaternion, Vector3};

fn mimic_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_mimic"))
}

fn joints() -> Vec<String> {
    crate::common::g1_config().joints
}

/// A moving, turning motion with every joint changing: round trips must keep all of it.
fn wavy_motion() -> RobotMotion {
    let n = 20;
    let mut m = RobotMotion::constant(30.0, n, nalgebra::Isometry3::identity(), &vec![0.0; 29]);
    for f in 0..n {
        let t = f as f64 / 30.0;
        m.root_in_world[f] = Vector3::new(0.3 * t, -0.1 * t, 0.78 + 0.01 * (5.0 * t).sin());
        m.world_from_root_rotation[f] = UnitQuaternion::from_euler_angles(0.1 * t, -0.2 * t, 1.5 * t + 3.0);
        for j in 0..29 {
            m.q[f][j] = 0.3 * ((j as f64) * 0.7 + 4.0 * t).sin();
        }
    }
    m
}

fn assert_same(a: &RobotMotion, b: &RobotMotion) {
    assert_eq!(a.n_frames(), b.n_frames());
    assert!((a.fps - b.fps).abs() < 1e-9, "{} vs {}", a.fps, b.fps);
    for f in 0..a.n_frames() {
        assert!((a.root_in_world[f] - b.root_in_world[f]).norm() < 1e-8);
        assert!(a.world_from_root_rotation[f].angle_to(&b.world_from_root_rotation[f]) < 1e-8);
        for j in 0..29 {
            assert!((a.q[f][j] - b.q[f][j]).abs() < 1e-8);
        }
    }
}

#[test]
fn trajectories_round_trip_through_both_csv_layouts() {
    let dir = tempfile::tempdir().unwrap();
    let m = wavy_motion();
    for (layout, name) in [(CsvLayout::Mimic, "m.csv"), (CsvLayout::Unitree, "u.csv")] {
        let p = dir.path().join(name);
        write_robot_csv(&p, &m, &joints(), layout).unwrap();
        let (back, seen) = read_robot_csv(&p, &joints(), 30.0).unwrap();
        assert_eq!(seen, layout);
        assert_same(&m, &back);
    }
    // the unitree layout is x y z, qx qy qz qw: check the columns against the quaternion itself
    let text = std::fs::read_to_string(dir.path().join("u.csv")).unwrap();
    let row: Vec<f64> = text.lines().next().unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    let q = m.world_from_root_rotation[0];
    assert_eq!(row.len(), 36);
    for (got, want) in row[3..7].iter().zip([q.i, q.j, q.k, q.w]) {
        assert!((got - want).abs() < 1e-8);
    }
    // the mimic layout names its columns, quaternion wxyz
    let header = std::fs::read_to_string(dir.path().join("m.csv")).unwrap().lines().next().unwrap().to_string();
    assert!(header.starts_with("frame,time_s,root_x,root_y,root_z,root_qw,root_qx,root_qy,root_qz,left_hip_pitch_joint"));
}

#[test]
fn a_csv_with_a_bad_row_names_file_line_and_frame() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("u.csv");
    write_robot_csv(&p, &wavy_motion(), &joints(), CsvLayout::Unitree).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[4] = lines[4].replacen(',', ",nan,", 1).split(',').take(36).collect::<Vec<_>>().join(",");
    std::fs::write(&p, lines.join("\n")).unwrap();
    let err = read_robot_csv(&p, &joints(), 30.0).unwrap_err().to_string();
    assert!(err.contains("u.csv") && err.contains("frame 4") && err.contains("line 5"), "{err}");
    // a truncated last row
    lines[4] = lines[3].split(',').take(20).collect::<Vec<_>>().join(",");
    std::fs::write(&p, lines.join("\n")).unwrap();
    let err = read_robot_csv(&p, &joints(), 30.0).unwrap_err().to_string();
    assert!(err.contains("20 fields, expected 36"), "{err}");
}

fn standing_csv(dir: &Path, lift_m: f64) -> PathBuf {
    let v = Validator::open(&crate::common::paths(), &Config::default()).unwrap();
    let mut m = standing_motion(&v, 30.0, 60).unwrap();
    for p in m.root_in_world.iter_mut() {
        p.z += lift_m;
    }
    let p = dir.join(format!("stand_{lift_m}.csv"));
    write_robot_csv(&p, &m, &joints(), CsvLayout::Unitree).unwrap();
    p
}

#[test]
fn check_passes_a_standing_robot_and_writes_the_v1_report() {
    let dir = tempfile::tempdir().unwrap();
    let csv = standing_csv(dir.path(), 0.0);
    let out = dir.path().join("out");
    let o = Command::new(mimic_bin()).arg("check").arg(&csv).arg("--out").arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["schema"], "mimic.report.v1");
    assert_eq!(report["input"]["frames"], 60);
    assert_eq!(report["input"]["kind"], "g1_csv_unitree");
    assert_eq!(report["verdict"], "pass");
    let mut keys = Vec::new();
    crate::common::key_paths(&report, "", &["joint_rmse_rad", "by_joint"], &mut keys);
    keys.retain(|k| !k.starts_with("engines.") && !k.starts_with("timing_s."));
    keys.sort();
    let golden_path = crate::common::paths().root.join("tests/golden/report_v1_keys.txt");
    let golden = std::fs::read_to_string(&golden_path).unwrap();
    let golden: Vec<String> = golden.lines().filter(|l| !l.is_empty()).map(String::from).collect();
    if keys != golden {
        let actual = crate::common::paths().root.join("target/report_v1_keys.actual.txt");
        std::fs::write(&actual, keys.join("\n") + "\n").unwrap();
    }
    assert_eq!(keys, golden, "report.json keys changed (actual list in target/report_v1_keys.actual.txt); if intended, bump the schema and update {}", golden_path.display());
}

#[test]
fn check_fails_a_floating_robot_with_exit_1() {
    let dir = tempfile::tempdir().unwrap();
    let csv = standing_csv(dir.path(), 0.05);
    let out = dir.path().join("out");
    let o = Command::new(mimic_bin()).arg("check").arg(&csv).arg("--out").arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("failed: |stance_ground_gap_mm.median|"), "{stdout}");
    assert!(out.join("report.json").is_file());
}

#[test]
fn check_of_a_corrupt_csv_exits_2_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.csv");
    std::fs::write(&p, "0,0,0.78,0,0,0,1,0.1\n").unwrap();
    let out = dir.path().join("out");
    let o = Command::new(mimic_bin()).arg("check").arg(&p).arg("--out").arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.csv") && err.contains("frame 0"), "{err}");
    assert!(!out.exists());
}
