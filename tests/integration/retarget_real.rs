//! Retargeting real mocap and judging it with the validator: both engines, the quality bar.

use std::path::PathBuf;

use mimic::config::Config;
use mimic::io::{MotionInput, read_input};
use mimic::validate::Validator;

fn bandai(name: &str) -> PathBuf {
    crate::human_in::shared().join("mocap/bandai_namco").join(name)
}

fn retarget(path: &PathBuf) -> mimic::retarget::RetargetOutput {
    retarget_with(path, &Config::default())
}

fn retarget_with(path: &PathBuf, config: &Config) -> mimic::retarget::RetargetOutput {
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

/// The human motion mirrored through the sagittal plane (y → −y), left and right swapped.
fn mirrored(m: &mimic::body::HumanMotion) -> mimic::body::HumanMotion {
    use mimic::body::BodyJoint;
    let mut out = m.clone();
    out.rotations = None;
    for p in out.positions.iter_mut() {
        p.y = -p.y;
    }
    let mut sources = m.canonical.sources;
    for j in BodyJoint::ALL {
        let name = j.name();
        let other = if let Some(rest) = name.strip_prefix("left_") { format!("right_{rest}") } else if let Some(rest) = name.strip_prefix("right_") { format!("left_{rest}") } else { continue };
        let o = BodyJoint::ALL.iter().find(|k| k.name() == other).unwrap();
        sources[j.index()] = m.canonical.sources[o.index()];
    }
    out.canonical.sources = sources;
    out
}

/// Worst joint (rad), root position (m) and root rotation (rad) differences between the robot
/// motion of a walk and the mirror image of the robot motion of the mirrored walk.
/// Also the active collision constraints of both runs (pair names).
fn mirror_differences(config: &Config) -> (f64, f64, f64, Vec<String>, Vec<String>) {
    let MotionInput::Mocap(human) = read_input(&[bandai("dataset-1_walk-left_normal_001.bvh")], &config.input).unwrap() else { panic!() };
    let mut plain = human.clone();
    plain.rotations = None;
    let robot = crate::common::g1_config();
    let model = crate::common::g1_model();
    let ra = mimic::retarget::run(&plain, &robot, &model, &config.retarget).unwrap();
    let rb = mimic::retarget::run(&mirrored(&human), &robot, &model, &config.retarget).unwrap();
    let active = |r: &mimic::retarget::RetargetOutput| r.stats.active_collision_constraints.keys().cloned().collect::<Vec<String>>();
    let (active_a, active_b) = (active(&ra), active(&rb));
    let (a, b) = (ra.motion, rb.motion);
    // joint mirror: swap left/right; roll and yaw joints change sign, pitch joints (and knees, elbows) keep it
    let names = &robot.joints;
    let map: Vec<(usize, f64)> = names
        .iter()
        .map(|n| {
            let other = if let Some(r) = n.strip_prefix("left_") { format!("right_{r}") } else if let Some(r) = n.strip_prefix("right_") { format!("left_{r}") } else { n.clone() };
            let sign = if n.contains("roll") || n.contains("yaw") { -1.0 } else { 1.0 };
            (names.iter().position(|x| *x == other).unwrap(), sign)
        })
        .collect();
    let (mut worst_q, mut worst_p, mut worst_r) = (0.0f64, 0.0f64, 0.0f64);
    for f in 0..a.n_frames() {
        let mut frame_worst = 0.0f64;
        for (j, (k, sign)) in map.iter().enumerate() {
            frame_worst = frame_worst.max((b.q[f][*k] - sign * a.q[f][j]).abs());
        }
        worst_q = worst_q.max(frame_worst);
        let (pa, pb) = (a.root_in_world[f], b.root_in_world[f]);
        worst_p = worst_p.max((pb - nalgebra::Vector3::new(pa.x, -pa.y, pa.z)).norm());
        let qa = a.world_from_root_rotation[f];
        let mirrored = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(qa.w, -qa.i, qa.j, -qa.k));
        worst_r = worst_r.max(mirrored.angle_to(&b.world_from_root_rotation[f]));
    }
    (worst_q, worst_p, worst_r, active_a, active_b)
}

#[test]
fn a_mirrored_human_motion_gives_the_mirrored_robot_motion() {
    // without self-collision pairs every step is mirror-exact up to rounding
    let mut config = Config::default();
    config.retarget.avoid_self_collision = false;
    let (q, p, r, _, _) = mirror_differences(&config);
    println!("mirror (floor constraints only): worst joint {q:.2e} rad, root {p:.2e} m, root rotation {r:.2e} rad");
    assert!(q < 1e-3 && p < 1e-3 && r < 1e-3);
    // with them, the mirror-image constraints bind on the mirrored side and the motion is the
    // mirror image to the same tolerance (mirrored hulls, f64 distances)
    let (q, p, r, active_a, active_b) = mirror_differences(&Config::default());
    println!("mirror (self-collision on): worst joint {q:.2e} rad, root {p:.2e} m, root rotation {r:.2e} rad; active {active_a:?} / {active_b:?}");
    assert!(q < 1e-3 && p < 1e-3 && r < 1e-3);
    let swap = |n: &String| n.replace("left_", "TMP_").replace("right_", "left_").replace("TMP_", "right_");
    let mut mirrored_a: Vec<String> = active_a.iter().map(swap).collect();
    mirrored_a.sort();
    assert!(!active_a.is_empty(), "the walk's hands pass the hips: some constraint binds");
    assert_eq!(mirrored_a, active_b, "the mirrored run binds the mirror-image constraints");
}

#[test]
fn a_retargeted_walk_keeps_planted_feet_on_the_floor_within_the_limits() {
    let path = bandai("dataset-1_walk_normal_001.bvh");
    let out = retarget(&path);
    let config = Config::default();
    let v = Validator::open(&crate::common::paths(), &config).unwrap();
    let m = v.run(&out.motion, &config.validate, 0).unwrap().metrics;
    let s = &out.stats;
    println!(
        "walk: gap {:?} mm, penetration {:?} mm, sliding {:?} (human {:?}), limits {}, self {} frames, speed over cap {} frames",
        m.stance_ground_gap_mm.median, m.penetration_mm.max, m.foot_sliding_mm_per_frame, s.human_foot_sliding_mm_per_frame, m.joint_limit_violations.count, m.self_collision_frames, m.joint_speed_over_cap_frames
    );
    assert_eq!(m.joint_limit_violations.count, 0);
    assert!(m.stance_ground_gap_mm.median.unwrap().abs() <= 5.0);
    assert!(m.penetration_mm.max <= 3.0);
    assert!(m.foot_sliding_mm_per_frame.p95 <= 10.0);
    assert!(m.foot_sliding_mm_per_frame.p95 <= s.human_foot_sliding_mm_per_frame.p95 + 2.0);
    assert_eq!(m.self_collision_frames, 0, "{:?}", m.self_collision_pairs);
    // both feet were planted in turn
    assert!(s.contact_frames[0] > 40 && s.contact_frames[1] > 40, "{:?}", s.contact_frames);
}

/// A kick whose human leg turns faster than the G1's hips can (the unbounded solve reached
/// 70 rad/s there) is retargeted within every URDF velocity limit, as the validator measures.
#[test]
fn a_retargeted_kick_stays_within_the_urdf_velocity_limits() {
    let out = retarget(&bandai("dataset-1_kick_normal_001.bvh"));
    let model = crate::common::g1_model();
    let dt = 1.0 / out.motion.fps;
    let mut worst = 0.0f64;
    for f in 1..out.motion.n_frames() {
        for (j, joint) in model.joints.iter().enumerate() {
            worst = worst.max((out.motion.q[f][j] - out.motion.q[f - 1][j]).abs() / dt / joint.limits.velocity_rad_per_s);
        }
    }
    let config = Config::default();
    let v = Validator::open(&crate::common::paths(), &config).unwrap();
    let m = v.run(&out.motion, &config.validate, 0).unwrap().metrics;
    println!("kick: fastest joint at {:.3} of its limit; validator velocity violations {}", worst, m.joint_velocity_violations.count);
    assert!(worst <= 1.0 + 1e-9, "a joint moved at {worst} of its limit");
    assert_eq!(m.joint_velocity_violations.count, 0);
    assert!(out.stats.velocity_limit_frames.is_empty(), "{:?}", out.stats.velocity_limit_frames);
}

/// The frames (≥ 1) where some joint of a motion moves faster than `cap` (rad/s).
fn frames_over(motion: &mimic::robot::RobotMotion, cap: f64) -> Vec<usize> {
    (1..motion.n_frames()).filter(|&f| motion.q[f].iter().zip(&motion.q[f - 1]).any(|(a, b)| (a - b).abs() * motion.fps > cap)).collect()
}

/// A kick and a run turn joints faster than 3π rad/s only where the human's limbs do: without
/// the speed cap in the velocity box some frames the human does not demand go over it (a
/// running arm swinging past the hip, a kick's recovery); with it, none does, and the validator
/// counts exactly the frames the retargeter reports.
#[test]
fn a_retargeted_kick_and_run_go_over_the_speed_cap_only_where_the_human_does() {
    let mut loose = Config::default();
    loose.retarget.cap_joint_speed = false;
    let config = Config::default();
    let cap = config.retarget.joint_speed_cap_rad_s;
    let v = Validator::open(&crate::common::paths(), &config).unwrap();
    let mut undemanded_without_cap = 0;
    for clip in [bandai("dataset-1_kick_normal_001.bvh"), crate::human_in::shared().join("mocap/cmu/02_03.amc")] {
        let free = retarget_with(&clip, &loose);
        let out = retarget_with(&clip, &config);
        let (over_free, over) = (frames_over(&free.motion, cap), frames_over(&out.motion, cap));
        println!("{}: over 3π {} frames ({} not demanded) without the cap, {} ({} not demanded) with it", clip.display(), over_free.len(), free.stats.speed_cap_frames_not_demanded.len(), over.len(), out.stats.speed_cap_frames_not_demanded.len());
        undemanded_without_cap += free.stats.speed_cap_frames_not_demanded.len();
        assert_eq!(over, out.stats.speed_cap_frames);
        assert!(out.stats.speed_cap_frames_not_demanded.is_empty(), "{:?}", out.stats.speed_cap_frames_not_demanded);
        let m = v.run(&out.motion, &config.validate, 0).unwrap().metrics;
        assert_eq!(m.joint_speed_over_cap_frames, over.len());
    }
    assert!(undemanded_without_cap > 0, "without the cap some frames should go over it where the human does not");
}

#[test]
fn retarget_writes_both_csv_layouts_and_refuses_bad_input_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let bin = env!("CARGO_BIN_EXE_mimic");
    let clip = crate::human_in::shared().join("mocap/cmu/02_01.amc");
    for (format, header) in [("mimic", true), ("unitree", false)] {
        let out = dir.path().join(format);
        let o = std::process::Command::new(bin).args(["retarget"]).arg(&clip).arg("--out").arg(&out).args(["--format", format]).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
        let text = std::fs::read_to_string(out.join("g1_motion.csv")).unwrap();
        assert_eq!(text.starts_with("frame,time_s"), header);
        // retarget.json's schema: its key paths against the golden list (the names of active
        // collision pairs and of the correspondences' links are data, not schema)
        let stats: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("retarget.json")).unwrap()).unwrap();
        let mut keys = Vec::new();
        crate::common::key_paths(&stats, "", &["joint_rmse_rad", "by_joint"], &mut keys);
        keys.retain(|k| !["active_collision_constraints.", "fidelity.position_error_mm.", "fidelity.jerk_ratio_by_link."].iter().any(|p| k.starts_with(p)));
        keys.sort();
        let golden_path = crate::common::paths().root.join("tests/golden/retarget_json_keys.txt");
        let golden: Vec<String> = std::fs::read_to_string(&golden_path).unwrap().lines().filter(|l| !l.is_empty()).map(String::from).collect();
        if keys != golden {
            std::fs::write(crate::common::paths().root.join("target/retarget_json_keys.actual.txt"), keys.join("\n") + "\n").unwrap();
        }
        assert_eq!(keys, golden, "retarget.json keys changed (actual list in target/retarget_json_keys.actual.txt); if intended, update {}", golden_path.display());
    }
    // a truncated BVH: exit 2, the file named, nothing written
    let bad = dir.path().join("cut.bvh");
    let text = std::fs::read_to_string(bandai("dataset-1_walk_normal_001.bvh")).unwrap();
    std::fs::write(&bad, &text[..text.len() * 2 / 3]).unwrap();
    let out = dir.path().join("bad_out");
    let o = std::process::Command::new(bin).arg("retarget").arg(&bad).arg("--out").arg(&out).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("cut.bvh"));
    assert!(!out.exists());
}

#[test]
fn a_bow_with_hands_near_the_hips_has_no_self_collision_in_mujoco() {
    // the bow brings both hands in front of the hips and the arms against the torso: MuJoCo,
    // colliding its own convex hulls of the MJCF, is the independent judge of the IK's constraints
    let out = retarget(&bandai("dataset-1_bow_normal_001.bvh"));
    let config = Config::default();
    let v = Validator::open(&crate::common::paths(), &config).unwrap();
    let m = v.run(&out.motion, &config.validate, 0).unwrap().metrics;
    println!(
        "bow: self {} frames {:?}, active constraints {:?}, proxy overlaps {} frames",
        m.self_collision_frames, m.self_collision_pairs, out.stats.active_collision_constraints, out.stats.proxy_collision_frames.len()
    );
    assert!(!out.stats.active_collision_constraints.is_empty(), "the bow should bring some pair to its clearance");
    assert_eq!(m.self_collision_frames, 0, "{:?}", m.self_collision_pairs);
    assert_eq!(m.joint_limit_violations.count, 0);
}

/// A human walk turned about the vertical so that it heads along −x (heading ±π, where the
/// feet's headings cross the ±π seam frame after frame) gives the same joint motion as the walk
/// as recorded, and the root turned with it: retargeting does not depend on where the person
/// faces. A planted foot's heading blended toward its plant the long way round (a full turn
/// across the seam) breaks this.
#[test]
fn a_walk_turned_about_the_vertical_gives_the_same_joint_motion() {
    use mimic::body::BodyJoint;
    let config = Config::default();
    let MotionInput::Mocap(mut human) = read_input(&[bandai("dataset-1_walk_normal_001.bvh")], &config.input).unwrap() else { panic!("mocap") };
    human.rotations = None;
    let pelvis = |m: &mimic::body::HumanMotion, f: usize| m.canonical_position(f, BodyJoint::Pelvis).unwrap();
    let travel = pelvis(&human, human.n_frames - 1) - pelvis(&human, 0);
    let turn_by = std::f64::consts::PI - travel.y.atan2(travel.x);
    let spin = nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), turn_by);
    let mut turned = human.clone();
    for p in turned.positions.iter_mut() {
        *p = spin * *p;
    }
    let robot = crate::common::g1_config();
    let model = crate::common::g1_model();
    let a = mimic::retarget::run(&human, &robot, &model, &config.retarget).unwrap().motion;
    let b = mimic::retarget::run(&turned, &robot, &model, &config.retarget).unwrap().motion;
    let (mut worst_q, mut worst_p, mut worst_r) = (0.0f64, 0.0f64, 0.0f64);
    for f in 0..a.n_frames() {
        for (x, y) in a.q[f].iter().zip(&b.q[f]) {
            worst_q = worst_q.max((x - y).abs());
        }
        worst_p = worst_p.max((spin * a.root_in_world[f] - b.root_in_world[f]).norm());
        worst_r = worst_r.max((spin * a.world_from_root_rotation[f]).angle_to(&b.world_from_root_rotation[f]));
    }
    println!("walk turned by {turn_by:.2} rad to head along −x: worst joint {worst_q:.2e} rad, root {worst_p:.2e} m, root rotation {worst_r:.2e} rad");
    assert!(worst_q < 1e-3 && worst_p < 1e-3 && worst_r < 1e-3);
}

#[test]
fn stage_two_keeps_stage_one_hands_and_feet_where_collisions_push_them() {
    // CMU 02_06 swings the hands past the hips: without the constraints in stage 1 and the hold
    // in stage 2, stage 2 pushed a hand out of the hip by several cm
    let clip = crate::human_in::shared().join("mocap/cmu/02_06.amc");
    let mut loose = Config::default();
    loose.retarget.stage1_avoids_collision = false;
    loose.retarget.stage2_holds_stage1 = false;
    let (held, free) = (retarget(&clip).stats, retarget_with(&clip, &loose).stats);
    println!(
        "stage-1 drift: {:.2} mm in {} frames held ({} frames solved under the constraints in stage 1), {:.1} mm in {} frames without",
        1e3 * held.stage1_drift_max_m,
        held.stage1_drift_frames,
        held.stage1_constrained_frames.len(),
        1e3 * free.stage1_drift_max_m,
        free.stage1_drift_frames
    );
    assert!(free.stage1_drift_max_m > 0.01, "the clip does not exercise the hold");
    let tau = Config::default().retarget.stage1_tolerance_m;
    // the tolerance, plus the solver's 0.1 mm violation tolerance
    assert!(held.stage1_drift_max_m <= tau + 1e-4 && held.stage1_drift_frames == 0);
    assert!(held.proxy_collision_frames.is_empty());
}

/// Retargets the Bandai kick with `sets` and checks it: (check's exit code, report.json).
fn kick_checked(dir: &std::path::Path, sets: &[&str]) -> (Option<i32>, serde_json::Value) {
    let bin = env!("CARGO_BIN_EXE_mimic");
    let mut args = vec!["retarget".to_string(), bandai("dataset-1_kick_normal_001.bvh").to_string_lossy().into_owned(), "--out".into(), dir.to_string_lossy().into_owned()];
    for s in sets {
        args.extend(["--set".to_string(), s.to_string()]);
    }
    let o = std::process::Command::new(bin).args(&args).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let o = std::process::Command::new(bin).arg("check").arg(dir.join("g1_motion.csv")).arg("--out").arg(dir).output().unwrap();
    let report = serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    (o.status.code(), report)
}

#[test]
fn check_fails_the_kick_retargeted_the_old_way_and_passes_it_now() {
    let dir = tempfile::tempdir().unwrap();
    // the old weights: a swing foot as heavy as a planted one, the root light (the kicking foot
    // dragged the pelvis 37 cm off its target, which snapped back in one frame)
    let (code, report) = kick_checked(&dir.path().join("old"), &["retarget.swing_foot_weight=1000", "retarget.root_weight=10"]);
    let failed: Vec<String> = report["tracks"][0]["verdict"]["failed"].as_array().unwrap().iter().map(|c| c["metric"].as_str().unwrap().to_string()).collect();
    println!("old weights: check exit {code:?}, failed {failed:?}");
    assert_eq!(code, Some(1));
    assert!(failed.contains(&"pelvis_acceleration_g.max".to_string()), "{failed:?}");
    let (code, report) = kick_checked(&dir.path().join("new"), &[]);
    println!("defaults: check exit {code:?}, pelvis acceleration max {} g", report["tracks"][0]["metrics"]["pelvis_acceleration_g"]["max"]);
    assert_eq!(code, Some(0), "{}", report["tracks"][0]["verdict"]);
}

/// Retargeting keeps every joint inside its robot.toml range (`[retarget.joint_range_rad]`), the
/// validator's URDF limits untouched: the kick lifts its right thigh 1.3 rad forward (hip pitch
/// −1.31 with the model's range); a range ending at −0.8 binds and holds on every frame.
#[test]
fn retargeting_keeps_each_joint_inside_its_robot_toml_range() {
    let MotionInput::Mocap(human) = read_input(&[bandai("dataset-1_kick_normal_001.bvh")], &Config::default().input).unwrap() else { panic!("mocap") };
    let mut robot = crate::common::g1_config();
    let model = crate::common::g1_model();
    let j = model.joint_index("right_hip_pitch_joint").unwrap();
    let lowest = |out: &mimic::retarget::RetargetOutput| out.motion.q.iter().map(|q| q[j]).fold(f64::INFINITY, f64::min);
    let free = mimic::retarget::run(&human, &robot, &model, &Config::default().retarget).unwrap();
    assert!(lowest(&free) < -1.0, "the kick lifts the thigh {}", lowest(&free));
    robot.retarget.joint_range_rad.insert("right_hip_pitch_joint".into(), [-0.8, 3.0]);
    let held = mimic::retarget::run(&human, &robot, &model, &Config::default().retarget).unwrap();
    println!("right hip pitch lowest {:.3} → {:.3}", lowest(&free), lowest(&held));
    assert!(lowest(&held) >= -0.8 - 1e-9 && lowest(&held) < -0.79, "the range binds and holds: {}", lowest(&held));
    // the G1's own ranges hold too: its hips' roll stays within 80° outward
    for (name, sign) in [("left_hip_roll_joint", 1.0), ("right_hip_roll_joint", -1.0)] {
        let k = model.joint_index(name).unwrap();
        assert!(held.motion.q.iter().all(|q| sign * q[k] <= 1.40 + 1e-9), "{name}");
    }
    // an unknown joint is named with the valid ones
    robot.retarget.joint_range_rad.insert("left_hip_twist_joint".into(), [-1.0, 1.0]);
    let Err(err) = mimic::retarget::run(&human, &robot, &model, &Config::default().retarget) else { panic!("an unknown joint was accepted") };
    let err = err.to_string();
    assert!(err.contains("left_hip_twist_joint") && err.contains("left_hip_yaw_joint"), "{err}");
}
