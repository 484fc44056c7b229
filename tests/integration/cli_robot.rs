//! `mimic robot info` end to end: output, exit codes, error messages.

use std::process::Command;

use crate::common::*;

fn mimic() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mimic"))
}

#[test]
fn robot_info_lists_29_joints_in_mjcf_order_with_feet_and_mass() {
    let out = mimic().args(["robot", "info", "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let joints = v["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 29);
    let config = g1_config();
    for (j, name) in joints.iter().zip(&config.joints) {
        assert_eq!(j["name"].as_str().unwrap(), name);
    }
    assert_eq!(joints[3]["limits"]["upper_rad"].as_f64().unwrap(), 2.8798, "left knee upper limit (URDF text)");
    assert_eq!(v["feet"][0]["body"], "left_ankle_roll_link");
    assert!((v["total_mass_kg"].as_f64().unwrap() - 35.149).abs() < 1e-3);
}

#[test]
fn robot_info_without_the_model_exits_2_and_names_setup() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    std::fs::create_dir_all(root.join("robots/unitree_g1")).unwrap();
    std::fs::create_dir_all(root.join("sim/mimic_sim")).unwrap();
    std::fs::copy(g1_config().config_dir.join("robot.toml"), root.join("robots/unitree_g1/robot.toml")).unwrap();
    let out = mimic().args(["robot", "info"]).env("MIMIC_ROOT", root).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("scripts/setup") && err.contains("model"), "{err}");
}

#[test]
fn unknown_config_key_or_robot_exits_2_listing_valid_names() {
    let out = mimic().args(["robot", "info", "--set", "robot.nmae=x"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("robot.name"));
    let out = mimic().args(["robot", "info", "--set", "robot.name=unitree_h1"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unitree_g1"));
}
