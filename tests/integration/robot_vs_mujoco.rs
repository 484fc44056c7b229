//! The Rust URDF kinematics against MuJoCo running the MJCF: an independent second model.

use crate::common::*;
use mimic::robot::LimitsSource;

/// qpos in MuJoCo's layout: root xyz, root quaternion wxyz, joints in MJCF order.
fn qpos(root: &nalgebra::Isometry3<f64>, q: &[f64]) -> Vec<f64> {
    let t = root.translation.vector;
    let r = root.rotation.quaternion();
    let mut v = vec![t.x, t.y, t.z, r.w, r.i, r.j, r.k];
    v.extend_from_slice(q);
    v
}

#[test]
fn rust_fk_matches_mujoco_on_1000_random_configurations() {
    let model = g1_model();
    let mj = g1_mujoco();
    assert_eq!(mj.info.nq, 7 + model.dof(), "MJCF qpos = free joint + actuated joints");
    let mut rng = rng(7);
    let samples: Vec<_> = (0..1000).map(|_| (random_pose(&mut rng), random_q(&model, &mut rng))).collect();
    let rows: Vec<Vec<f64>> = samples.iter().map(|(root, q)| qpos(root, q)).collect();
    let mj_poses = mj.forward_batch(&rows).expect("mj_forward");

    let common: Vec<(usize, usize)> = mj
        .info
        .bodies
        .iter()
        .enumerate()
        .filter_map(|(b, name)| model.link_id(name).ok().map(|l| (b, l)))
        .collect();
    assert_eq!(common.len(), mj.info.bodies.len() - 1, "every MuJoCo body except world is a URDF link");

    let (mut worst_pos, mut worst_rot) = (0.0f64, 0.0f64);
    let mut worst_body = String::new();
    for ((root, q), mj_frame) in samples.iter().zip(&mj_poses) {
        let rust = model.forward_kinematics(root, q).unwrap();
        for &(b, l) in &common {
            let dp = (rust[l].translation.vector - mj_frame[b].translation.vector).norm();
            let dr = rust[l].rotation.angle_to(&mj_frame[b].rotation);
            if dp > worst_pos || dr > worst_rot {
                worst_body = mj.info.bodies[b].clone();
            }
            worst_pos = worst_pos.max(dp);
            worst_rot = worst_rot.max(dr);
        }
    }
    eprintln!("FK vs MuJoCo over 1000 configs x {} bodies: max {worst_pos:.2e} m, {worst_rot:.2e} rad (worst at {worst_body})", common.len());
    assert!(worst_pos < 1e-5, "position error {worst_pos} m at {worst_body}");
    assert!(worst_rot < 1e-5, "orientation error {worst_rot} rad at {worst_body}");
}

#[test]
fn urdf_and_mjcf_agree_on_every_joint_limit() {
    let config = g1_config();
    assert_eq!(config.limits.source, LimitsSource::Urdf);
    let model = g1_model();
    let mj = g1_mujoco();
    // Known differences, each with its reason. Everything else must agree to 1e-9.
    // The MJCF rounds the wrist ranges to 5 decimals (URDF: 1.972222054, 1.614429558).
    let rounded = ["left_wrist_roll_joint", "left_wrist_pitch_joint", "left_wrist_yaw_joint",
        "right_wrist_roll_joint", "right_wrist_pitch_joint", "right_wrist_yaw_joint"];
    for (i, joint) in model.joints.iter().enumerate() {
        let mjj = mj.info.joints.iter().find(|j| j.name == joint.name).expect("joint in MJCF");
        assert_eq!(mjj.qpos_adr, 7 + i, "{} is at qpos[{}] in the MJCF", joint.name, 7 + i);
        assert!(mjj.limited, "{} is limited in the MJCF", joint.name);
        let tol = if rounded.contains(&joint.name.as_str()) { 5e-6 } else { 1e-9 };
        assert!((mjj.range[0] - joint.limits.lower_rad).abs() < tol, "{} lower", joint.name);
        assert!((mjj.range[1] - joint.limits.upper_rad).abs() < tol, "{} upper", joint.name);
        assert!(mjj.actfrclimited, "{} has a torque limit in the MJCF", joint.name);
        assert!((mjj.actfrcrange[1] - joint.limits.effort_nm).abs() < 1e-9, "{} effort", joint.name);
        assert!((mjj.actfrcrange[0] + joint.limits.effort_nm).abs() < 1e-9, "{} effort (lower)", joint.name);
        assert!(joint.limits.velocity_rad_per_s > 0.0, "{} has a URDF velocity limit", joint.name);
    }
}

#[test]
fn total_mass_matches_mujoco_up_to_the_listed_link_differences() {
    let model = g1_model();
    let mj = g1_mujoco();
    let mj_total: f64 = mj.info.body_mass_kg.iter().sum();
    // Listed differences (URDF vs MJCF): the MJCF merges head_link (1.036 kg) into torso_link and
    // the rubber hands into the wrist-yaw links, and rounds a few masses (pelvis, knees, ankles).
    // Computed from the URDF text: 35.149 kg vs 35.525 kg in the MJCF.
    let expected_gap = (9.6 - 8.562 - 1.036) + 2.0 * (0.256576 - 0.08457647) + (3.814 - 3.813)
        + 2.0 * (1.942 - 1.932) + 2.0 * (0.613 - 0.608) - 0.001; // logo_link exists only in the URDF
    let gap = mj_total - model.total_mass_kg();
    assert!((gap - expected_gap).abs() < 1e-6, "MJCF - URDF mass = {gap}, expected {expected_gap}");
    assert!((model.total_mass_kg() - 35.149).abs() < 0.01);
}

#[test]
fn configured_sole_spheres_are_where_the_mjcf_puts_them() {
    let config = g1_config();
    let mj = g1_mujoco();
    let model = g1_model();
    let zero = vec![0.0; model.dof()];
    let poses = mj.forward_batch(&[qpos(&nalgebra::Isometry3::identity(), &zero)]).unwrap().remove(0);
    for foot in &config.feet {
        let fb = mj.body_index(&foot.body).expect("foot body in MJCF");
        for s in &foot.sole_spheres {
            let sb = mj.body_index(&s.body).expect("sole sphere body in MJCF");
            let rel = poses[fb].inverse() * poses[sb];
            let c = nalgebra::Vector3::from(s.center_in_foot);
            assert!((rel.translation.vector - c).norm() < 1e-9, "{} centre", s.body);
        }
    }
}
