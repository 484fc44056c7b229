//! Retargeting continuity on synthetic humans whose right answer is known: a pivot on one foot,
//! a stance whose foot slides, and the fidelity figures' own definitions.

use mimic::body::{BodyJoint, CanonicalMap, HumanMotion, Skeleton};
use mimic::config::RetargetSection;
use mimic::retarget::RetargetOutput;
use nalgebra::{Rotation3, Vector3};

const FPS: f64 = 30.0;

/// A 1.7 m human standing at the origin facing +x (Z up, metres): each canonical joint's position.
fn standing() -> Vec<(BodyJoint, Vector3<f64>)> {
    use BodyJoint::*;
    let mut out = vec![
        (Pelvis, Vector3::new(0.0, 0.0, 0.95)),
        (Spine, Vector3::new(0.0, 0.0, 1.08)),
        (Chest, Vector3::new(0.0, 0.0, 1.25)),
        (Neck, Vector3::new(0.0, 0.0, 1.45)),
        (Head, Vector3::new(0.02, 0.0, 1.6)),
    ];
    for (side, y) in [(0, 0.09), (1, -0.09)] {
        let pick = |l: BodyJoint, r: BodyJoint| if side == 0 { l } else { r };
        out.extend([
            (pick(LeftHip, RightHip), Vector3::new(0.0, y, 0.92)),
            (pick(LeftKnee, RightKnee), Vector3::new(0.02, y, 0.5)),
            (pick(LeftAnkle, RightAnkle), Vector3::new(0.0, y, 0.08)),
            (pick(LeftHeel, RightHeel), Vector3::new(-0.05, y, 0.02)),
            (pick(LeftToe, RightToe), Vector3::new(0.16, y, 0.02)),
            (pick(LeftShoulder, RightShoulder), Vector3::new(0.0, 2.0 * y, 1.42)),
            (pick(LeftElbow, RightElbow), Vector3::new(0.0, 2.2 * y, 1.14)),
            (pick(LeftWrist, RightWrist), Vector3::new(0.06, 2.2 * y, 0.9)),
        ]);
    }
    out
}

/// A motion of `n` frames whose joint positions are `pose(frame, joint, standing position)`.
fn motion(n: usize, pose: impl Fn(usize, BodyJoint, Vector3<f64>) -> Vector3<f64>) -> HumanMotion {
    let joints = standing();
    let names: Vec<String> = joints.iter().map(|(j, _)| j.name().to_string()).collect();
    let parents = (0..joints.len()).map(|i| if i == 0 { None } else { Some(0) }).collect();
    let skeleton = Skeleton::new(names.clone(), parents).unwrap();
    let pairs: Vec<(BodyJoint, &str)> = joints.iter().zip(&names).map(|((j, _), n)| (*j, n.as_str())).collect();
    let canonical = CanonicalMap::from_names(&skeleton, &pairs).unwrap();
    let positions = (0..n).flat_map(|f| joints.iter().map(move |(j, p)| (f, *j, *p))).map(|(f, j, p)| pose(f, j, p)).collect();
    HumanMotion { skeleton, fps: FPS, n_frames: n, positions, rotations: None, canonical, kind: "synthetic".into() }
}

fn retarget(human: &HumanMotion) -> RetargetOutput {
    let robot = crate::common::g1_config();
    let model = crate::common::g1_model();
    mimic::retarget::run(human, &robot, &model, &RetargetSection::default()).unwrap()
}

/// The right foot lifted 10 cm, marching: the thigh raised forward about the hip, the shank
/// kept vertical (bone lengths kept).
fn right_foot_lifted(j: BodyJoint, p: Vector3<f64>) -> Vector3<f64> {
    use BodyJoint::*;
    if !matches!(j, RightKnee | RightAnkle | RightHeel | RightToe) {
        return p;
    }
    let (hip, knee) = (Vector3::new(0.0, -0.09, 0.92), Vector3::new(0.02, -0.09, 0.5));
    let raise = Rotation3::from_axis_angle(&Vector3::y_axis(), -((0.42f64 - 0.1) / 0.42).acos());
    let knee_raised = hip + raise * (knee - hip);
    if j == RightKnee { knee_raised } else { p + (knee_raised - knee) }
}

/// Smooth 0 → 1 over frames [a, b].
fn ramp(f: usize, a: usize, b: usize) -> f64 {
    let t = ((f as f64 - a as f64) / (b - a) as f64).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[test]
fn a_pivot_on_one_foot_turns_the_root_with_it_without_a_jump() {
    // standing on the left foot (the right one lifted 10 cm), the whole body turns 90° about
    // the vertical through the left foot's sole over 1 s
    let pivot = Vector3::new(0.055, 0.09, 0.0);
    let human = motion(60, |f, j, p| {
        let p = right_foot_lifted(j, p);
        let turn = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2 * ramp(f, 15, 45));
        pivot + turn * (p - pivot)
    });
    let out = retarget(&human);
    let fi = &out.stats.fidelity;
    println!("pivot: root {:.1} mm off (max, frame {}; xy {:.1}, z {:.1}; median {:.1}), jumps {:?}, worst step beyond the human {:.1} mm", fi.root_deviation_max_mm, fi.root_deviation_max_frame, fi.root_deviation_xy_max_mm, fi.root_deviation_z_max_mm, fi.root_deviation_median_mm, fi.root_jumps.frames, fi.root_jumps.worst_beyond_human_mm);
    assert!(fi.root_jumps.frames.is_empty(), "{:?}", fi.root_jumps);
    for f in [5, 30, 55] {
        println!("q{f} {:?} root {:?}", &out.motion.q[f][..15].iter().map(|x| (x * 100.0).round() / 100.0).collect::<Vec<_>>(), out.motion.root_in_world[f]);
    }
    assert!(fi.root_deviation_max_mm < 20.0, "{}", fi.root_deviation_max_mm);
    // the robot turned with the human: its root heading at the end is 90° from the start
    let yaw = |f: usize| {
        let x = out.motion.world_from_root_rotation[f] * Vector3::x();
        x.y.atan2(x.x)
    };
    assert!((yaw(59) - yaw(0) - std::f64::consts::FRAC_PI_2).abs() < 0.1, "turned {:.3} rad", yaw(59) - yaw(0));
}

#[test]
fn a_stance_whose_foot_slides_10_cm_ends_without_a_jump_and_the_robot_foot_holds() {
    // both feet down; the left foot slides 10 cm forward over frames 10..40 (0.1 m/s, still a
    // contact), then lifts, swings 20 cm further and lands by frame 60; the body stays
    let slide = |f: usize| 0.1 * ramp(f, 10, 40) + 0.2 * ramp(f, 44, 60);
    let lift = |f: usize| 0.08 * (ramp(f, 42, 50) - ramp(f, 52, 60));
    let left_foot = |j: BodyJoint| matches!(j, BodyJoint::LeftAnkle | BodyJoint::LeftHeel | BodyJoint::LeftToe);
    let human = motion(75, |f, j, p| {
        if left_foot(j) {
            p + Vector3::new(slide(f), 0.0, lift(f))
        } else if j == BodyJoint::LeftKnee {
            p + Vector3::new(0.5 * slide(f), 0.0, 0.5 * lift(f))
        } else {
            p
        }
    });
    let out = retarget(&human);
    let fi = &out.stats.fidelity;
    assert!(fi.root_jumps.frames.is_empty(), "{:?}", fi.root_jumps);
    // the robot's left sole centre: still while the human foot slides (planted), and no step
    // bigger than s × the human's step + 3 cm anywhere (the end of the stance included)
    let model = crate::common::g1_model();
    let foot = model.link_id("left_ankle_roll_link").unwrap();
    let at = |f: usize| model.forward_kinematics(&out.motion.world_from_root(f), &out.motion.q[f]).unwrap()[foot].translation.vector;
    let s = out.stats.scale;
    let mut held = 0.0f64;
    let mut worst_beyond = 0.0f64;
    for f in 1..75 {
        let step = (at(f) - at(f - 1)).norm();
        if (12..=38).contains(&f) {
            held = held.max(step);
        }
        let human_step = ((slide(f) - slide(f - 1)).powi(2) + (lift(f) - lift(f - 1)).powi(2)).sqrt();
        worst_beyond = worst_beyond.max(step - s * human_step);
    }
    println!("sliding stance: planted foot moved ≤ {:.2} mm/frame, worst step beyond the human {:.1} mm", 1e3 * held, 1e3 * worst_beyond);
    // planted: the validator's sliding bar is 10 mm/frame; the plant holds it to a fraction
    assert!(held < 0.002, "{held}");
    assert!(worst_beyond < 0.03, "{worst_beyond}");
}

