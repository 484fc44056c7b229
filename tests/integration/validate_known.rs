//! Physics validation on motions with known answers, measured by both engines.

use std::sync::OnceLock;

use mimic::config::Config;
use mimic::robot::RobotMotion;
use mimic::validate::{TrackReport, Validator, standing_motion};
use nalgebra::{UnitQuaternion, Vector3};

/// The validator is loaded once per test binary; the embedded Python serialises calls anyway.
fn validator() -> &'static std::sync::Mutex<Validator> {
    static V: OnceLock<std::sync::Mutex<Validator>> = OnceLock::new();
    V.get_or_init(|| std::sync::Mutex::new(Validator::open(&crate::common::paths(), &Config::default()).expect("validator opens")))
}

fn run(motion: &RobotMotion) -> TrackReport {
    let v = validator().lock().unwrap_or_else(|e| e.into_inner());
    v.run(motion, &Config::default().validate, 0).expect("validation runs")
}

fn standing(frames: usize) -> RobotMotion {
    let v = validator().lock().unwrap_or_else(|e| e.into_inner());
    standing_motion(&v, 30.0, frames).unwrap()
}

#[test]
fn standing_pose_held_still_tracks_with_no_assist_and_never_falls() {
    let m = standing(300);
    let r = run(&m);
    let x = &r.metrics;
    println!("{}", serde_json::to_string_pretty(x).unwrap());
    assert!(x.tracking_error_mm.mean < 20.0, "tracking {:?}", x.tracking_error_mm);
    // PD alone sags a few mm under gravity (no feedforward), so the assist holds ~3 mm of error: < 5 % of m·g
    assert!(x.assist_force_fraction_of_weight.mean < 0.05, "assist {:?}", x.assist_force_fraction_of_weight);
    assert!(!x.free_rollout_fell && (x.free_rollout_s - m.duration_s()).abs() < 1e-9);
    assert!(x.tracking_success.phc && x.tracking_success.beyondmimic);
    // feet flat on the floor: touching (gap 0), not sinking, not sliding
    assert!(x.penetration_mm.max < 0.5, "{:?}", x.penetration_mm);
    let gap = x.stance_ground_gap_mm.median.expect("both feet bear weight");
    assert!(gap.abs() < 0.5, "gap {gap}");
    assert_eq!(x.stance_ground_gap_mm.samples, 600);
    assert_eq!(x.foot_sliding_mm_per_frame.p95, 0.0);
    assert_eq!(x.joint_limit_violations.count, 0);
    assert_eq!(x.self_collision_frames, 0, "{:?}", x.self_collision_pairs);
    assert_eq!(x.rapier_contact_agreement, 1.0);
    assert!(r.verdict.pass, "{:?}", r.verdict);
}

#[test]
fn foot_dragged_1cm_per_frame_slides_10mm_per_frame_in_both_engines() {
    let mut m = standing(60);
    for f in 0..m.n_frames() {
        m.root_in_world[f].x += 0.01 * f as f64;
    }
    let r = run(&m);
    let x = &r.metrics;
    for (engine, s) in [("mujoco", &x.foot_sliding_mm_per_frame), ("rapier", &x.rapier_foot_sliding_mm_per_frame)] {
        assert!((s.mean - 10.0).abs() < 1e-6 && (s.p95 - 10.0).abs() < 1e-6, "{engine}: {s:?}");
    }
    // every contact step slides by exactly 10 mm, at the 10 mm threshold (not above it)
    assert_eq!(x.foot_contact_frames, 120);
    assert_eq!(x.rapier_contact_agreement, 1.0);
}

#[test]
fn foot_sunk_2cm_penetrates_20mm_in_both_engines() {
    let mut m = standing(30);
    for p in m.root_in_world.iter_mut() {
        p.z -= 0.02;
    }
    let r = run(&m);
    let x = &r.metrics;
    assert!((x.penetration_mm.max - 20.0).abs() < 0.05, "mujoco {:?}", x.penetration_mm);
    assert!((x.rapier_foot_penetration_mm.max - 20.0).abs() < 0.05, "rapier {:?}", x.rapier_foot_penetration_mm);
    assert!(x.rapier_depth_diff_mm.max < 0.05);
    assert_eq!(x.penetration_fraction, 1.0);
    assert!(!r.verdict.pass);
}

#[test]
fn joint_driven_past_its_limit_is_counted_with_the_excess() {
    let mut m = standing(30);
    let (j, upper) = {
        let v = validator().lock().unwrap_or_else(|e| e.into_inner());
        let j = v.model.joint_index("left_elbow_joint").unwrap();
        (j, v.model.joints[j].limits.upper_rad)
    };
    for f in 10..20 {
        m.q[f][j] = upper + 0.1;
    }
    let x = run(&m).metrics;
    assert_eq!(x.joint_limit_violations.count, 10);
    assert!((x.joint_limit_violations.max_rad - 0.1).abs() < 1e-9, "{}", x.joint_limit_violations.max_rad);
    assert_eq!(x.joint_limit_violations.by_joint["left_elbow_joint"], 10);
    assert!(x.joint_limit_violations.limits.starts_with("urdf"));
    assert!((x.joint_limit_margin_rad.min + 0.1).abs() < 1e-9 && x.joint_limit_margin_rad.joint == "left_elbow_joint");
}

#[test]
fn validation_is_deterministic() {
    let mut m = standing(45);
    for f in 0..m.n_frames() {
        m.root_in_world[f].y += 0.01 * (f as f64 * 0.3).sin();
    }
    let a = run(&m).metrics;
    let b = run(&m).metrics;
    assert_eq!(a, b);
}

#[test]
fn a_root_that_teleports_is_flagged() {
    let mut m = standing(150);
    for f in 75..150 {
        m.root_in_world[f] += Vector3::new(1.0, 0.0, 0.0);
    }
    let r = run(&m);
    let x = &r.metrics;
    assert!(x.assist_force_fraction_of_weight.max > 1.0, "{:?}", x.assist_force_fraction_of_weight);
    assert!(x.free_rollout_fell && (x.free_rollout_s - 75.0 / 30.0).abs() < 0.05, "{}", x.free_rollout_s);
    assert!(!x.tracking_success.phc);
    // a 1 m step has third differences 1, −2, 1 m: mean jitter = 4·fps³ / (frames − 3)
    let expected = 4.0 * 30f64.powi(3) / 147.0;
    assert!((x.jitter_m_per_s3 - expected).abs() < 1e-6 * expected, "{} vs {expected}", x.jitter_m_per_s3);
    // the jump is one frame, so sliding shows it too
    assert!(x.foot_sliding_mm_per_frame.p95 <= 10.0 && x.foot_sliding_mm_per_frame.mean > 1.0);
}

#[test]
fn a_robot_floating_5cm_above_the_floor_is_flagged() {
    let mut m = standing(90);
    for p in m.root_in_world.iter_mut() {
        p.z += 0.05;
    }
    let r = run(&m);
    let x = &r.metrics;
    let gap = x.stance_ground_gap_mm.median.unwrap();
    assert!((gap - 50.0).abs() < 0.5, "gap {gap}");
    assert_eq!(x.foot_contact_frames, 0);
    assert!(x.assist_force_fraction_of_weight.mean > 0.5, "{:?}", x.assist_force_fraction_of_weight);
    assert!(!r.verdict.pass);
    assert!(r.verdict.failed.iter().any(|f| f.metric.contains("stance_ground_gap")));
}

#[test]
fn a_tilted_pose_is_placed_by_both_engines_alike() {
    // random-ish tilts of the whole robot standing on one foot's edge: both engines report the
    // same distances within float precision
    let mut m = standing(40);
    for f in 0..m.n_frames() {
        let a = 0.01 * f as f64;
        m.world_from_root_rotation[f] = UnitQuaternion::from_euler_angles(0.3 * a.sin(), 0.2 * a, 0.0);
    }
    let x = run(&m).metrics;
    assert!(x.rapier_contact_agreement >= 0.99, "{} {:?}", x.rapier_contact_agreement, x.rapier_disagreements);
    assert!(x.rapier_depth_diff_mm.max < 0.05, "{}", x.rapier_depth_diff_mm.max);
}

/// The verdict's continuity checks (accelerations and peak assist) among those failed.
fn continuity_failures(r: &TrackReport) -> Vec<&mimic::validate::FailedCheck> {
    r.verdict.failed.iter().filter(|c| c.metric.contains("acceleration") || c.metric == "assist_force_fraction_of_weight.max").collect()
}

#[test]
fn a_40cm_root_teleport_fails_the_continuity_gate_in_its_two_frames() {
    let mut m = standing(90);
    for f in 45..90 {
        m.root_in_world[f] += Vector3::new(0.4, 0.0, 0.0);
    }
    let r = run(&m);
    // a 0.4 m step has second differences 0.4 m at frames 44 and 45: 0.4·fps²/g
    let expected = 0.4 * 900.0 / 9.81;
    let p = &r.metrics.pelvis_acceleration_g;
    assert!((p.max - expected).abs() < 1e-6, "{} vs {expected}", p.max);
    assert_eq!(p.frames_over_limit, vec![44, 45]);
    let failed = continuity_failures(&r);
    let pelvis = failed.iter().find(|c| c.metric == "pelvis_acceleration_g.max").expect("the pelvis check fails");
    assert_eq!(pelvis.frames, vec![44, 45]);
    assert!(failed.iter().any(|c| c.metric == "link_acceleration_g.max" && c.frames == vec![44, 45]), "{failed:?}");
    assert!(!r.verdict.pass);
}

#[test]
fn a_smooth_fast_sway_passes_the_continuity_gate() {
    // the whole robot sways ±10 cm sideways at 2.2 Hz: peak acceleration 2 g, smooth
    let mut m = standing(90);
    let (a, w) = (0.1, (2.0f64 * 9.81 / 0.1).sqrt());
    for f in 0..90 {
        m.root_in_world[f].y += a * (w * f as f64 / 30.0).sin();
    }
    let r = run(&m);
    // the second difference of a·sin(ωt) peaks at 2a(1 − cos ω·dt)·fps²
    let expected = 2.0 * a * (1.0 - (w / 30.0).cos()) * 900.0 / 9.81;
    let p = &r.metrics.pelvis_acceleration_g;
    assert!((p.max - expected).abs() < 0.02 * expected, "{} vs {expected}", p.max);
    assert!(continuity_failures(&r).is_empty(), "{:?}", r.verdict.failed);
}
