//! Retargeting real mocap and judging it with the validator: both engines, the quality bar.

use std::path::PathBuf;

use mimic::config::Config;
use mimic::io::{MotionInput, read_input};
use mimic::validate::Validator;

fn bandai(name: &str) -> PathBuf {
    crate::human_in::shared().join("mocap/bandai_namco").join(name)
}

fn retarget(path: &PathBuf) -> mimic::retarget::RetargetOutput {
    let config = Config::default();
    let MotionInput::Mocap(human) = read_input(&[path.clone()], &config.input).unwrap() else { panic!("mocap") };
    let robot = crate::common::g1_config();
    let model = crate::common::g1_model();
    mimic::retarget::run(&human, &robot, &model, &config.retarget).unwrap()
}

#[test]
fn mujoco_and_rapier_agree_on_99_percent_of_frames_on_a_retargeted_mocap_walk() {
    let out = retarget(&bandai("dataset-1_walk_normal_001.bvh"));
    let config = Config::default();
    let v = Validator::open(&crate::common::paths(), &config).unwrap();
    let r = v.run(&out.motion, &config.validate, 0).unwrap();
    let m = &r.metrics;
    println!("agreement {} over {} frames, depth diff {} mm, contact foot-frames {}", m.rapier_contact_agreement, r.frames, m.rapier_depth_diff_mm.max, m.foot_contact_frames);
    // a walk has both stance and swing: the agreement is measured on both states
    assert!(m.foot_contact_frames > r.frames / 2 && m.foot_contact_frames < 2 * r.frames);
    assert!(m.rapier_contact_agreement >= 0.99, "{:?}", m.rapier_disagreements);
    assert!(m.rapier_depth_diff_mm.max < 0.1);
}
