//! Bad robot input gives the documented error, never a panic.

use crate::common::*;
use mimic::project::ProjectPaths;
use mimic::robot::{RobotConfig, RobotError, RobotModel};
use mimic::sim::{MujocoBridge, SimError};

fn copy_config_into(dir: &std::path::Path) -> RobotConfig {
    let robot_dir = dir.join("robots/unitree_g1");
    std::fs::create_dir_all(&robot_dir).unwrap();
    std::fs::copy(g1_config().config_dir.join("robot.toml"), robot_dir.join("robot.toml")).unwrap();
    RobotConfig::load_named(&dir.join("robots"), "unitree_g1").unwrap()
}

#[test]
fn missing_model_folder_names_the_folder_and_the_setup_command() {
    let tmp = tempfile::tempdir().unwrap();
    let config = copy_config_into(tmp.path());
    let err = RobotModel::load(&config).unwrap_err();
    assert!(matches!(err, RobotError::ModelFolderMissing { ref path } if path.ends_with("robots/unitree_g1/model")), "{err}");
    assert!(err.to_string().contains("scripts/setup"), "{err}");
}

#[test]
fn corrupt_urdf_is_a_parse_error() {
    let config = g1_config();
    let text = std::fs::read_to_string(config.urdf_path()).unwrap();
    let truncated = &text[..text.len() / 2];
    let err = RobotModel::from_urdf_str(truncated, &config.urdf_path(), &config.joints).unwrap_err();
    assert!(matches!(err, RobotError::UrdfParse { .. }), "{err}");
    let err = RobotModel::from_urdf_str("not xml at all <<<", &config.urdf_path(), &config.joints).unwrap_err();
    assert!(matches!(err, RobotError::UrdfParse { .. }), "{err}");
}

#[test]
fn urdf_with_two_roots_or_an_unknown_link_is_a_structure_error() {
    let config = g1_config();
    let two_roots = r#"<robot name="r"><link name="a"/><link name="b"/></robot>"#;
    let err = RobotModel::from_urdf_str(two_roots, &config.urdf_path(), &[]).unwrap_err();
    assert!(matches!(err, RobotError::UrdfStructure { .. }), "{err}");
    let dangling = r#"<robot name="r"><link name="a"/>
        <joint name="j" type="revolute"><parent link="a"/><child link="ghost"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#;
    let err = RobotModel::from_urdf_str(dangling, &config.urdf_path(), &["j".into()]).unwrap_err();
    assert!(matches!(err, RobotError::UrdfStructure { .. }), "{err}");
}

#[test]
fn joint_order_naming_an_unknown_joint_lists_the_valid_ones() {
    let config = g1_config();
    let mut order = config.joints.clone();
    order[0] = "left_hip_pich_joint".into();
    let err = RobotModel::from_urdf_file(&config.urdf_path(), &order).unwrap_err();
    match err {
        RobotError::UnknownJoint { name, valid } => {
            assert_eq!(name, "left_hip_pich_joint");
            assert!(valid.contains("left_hip_pitch_joint"));
        }
        other => panic!("unexpected {other}"),
    }
}

#[test]
fn unknown_robot_lists_the_robots_there() {
    let err = RobotConfig::load_named(&paths().robots_dir(), "unitree_h1").unwrap_err();
    assert!(matches!(err, RobotError::UnknownRobot { ref valid, .. } if valid.contains("unitree_g1")), "{err}");
}

#[test]
fn bridge_without_venv_names_the_setup_command() {
    let tmp = tempfile::tempdir().unwrap();
    let fake = ProjectPaths::at(tmp.path());
    let err = MujocoBridge::open(&fake, &g1_config().mjcf_path()).err().expect("no venv");
    assert!(matches!(err, SimError::VenvMissing { .. }), "{err}");
    assert!(err.to_string().contains("scripts/setup"));
}

#[test]
fn bridge_with_missing_mjcf_names_the_file() {
    let missing = std::path::Path::new("/nonexistent/g1.xml");
    let err = MujocoBridge::open(&paths(), missing).err().expect("no model");
    assert!(matches!(err, SimError::ModelMissing { ref path } if path == missing), "{err}");
}

#[test]
fn bridge_with_corrupt_mjcf_is_a_load_error() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("bad.xml");
    std::fs::write(&bad, "<mujoco><worldbody><body name='x'><geom type='sphere'").unwrap();
    let err = MujocoBridge::open(&paths(), &bad).err().expect("corrupt model");
    assert!(matches!(err, SimError::ModelLoad { .. }), "{err}");
}
