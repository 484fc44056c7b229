//! The IK core against targets made by FK of random in-limit configurations.

use mimic::retarget::{IkSolver, IkState, IkTask};
use nalgebra::{Isometry3, Vector3};

const END_LINKS: [&str; 6] = ["pelvis", "torso_link", "left_ankle_roll_link", "right_ankle_roll_link", "left_wrist_yaw_link", "right_wrist_yaw_link"];

#[test]
fn ik_reaches_reachable_targets_within_1mm_and_1_degree() {
    let model = crate::common::g1_model();
    let mut rng = crate::common::rng(11);
    let solver = IkSolver { max_iterations: 300, ..IkSolver::default() };
    let mut worst = (0.0f64, 0.0f64);
    for case in 0..20 {
        let q_true = crate::common::random_q(&model, &mut rng);
        let root_true = crate::common::random_pose(&mut rng);
        let poses = model.forward_kinematics(&root_true, &q_true).unwrap();
        let tasks: Vec<IkTask> = END_LINKS
            .iter()
            .map(|name| {
                let link = model.link_id(name).unwrap();
                IkTask {
                    link,
                    point_in_link: Vector3::zeros(),
                    target_in_world: poses[link].translation.vector,
                    target_rotation: Some(poses[link].rotation),
                    position_weight: 1.0,
                    rotation_weight: 0.1,
                }
            })
            .collect();
        // warm start: the true configuration perturbed by up to 0.3 rad per joint and 5 cm / 0.2 rad at the root
        let q0: Vec<f64> = q_true.iter().enumerate().map(|(k, q)| {
            let l = &model.joints[k].limits;
            (q + 0.3 * (2.0 * ((case * 29 + k) as f64 * 0.618).fract() - 1.0)).clamp(l.lower_rad, l.upper_rad)
        }).collect();
        let root0 = Isometry3::from_parts(
            (root_true.translation.vector + Vector3::new(0.05, -0.03, 0.02)).into(),
            nalgebra::UnitQuaternion::from_euler_angles(0.1, -0.2, 0.1) * root_true.rotation,
        );
        // the posture is the warm start, not the answer
        let posture = q0.clone();
        let mut state = IkState { world_from_root: root0, q: q0 };
        let out = solver.solve(&model, &mut state, &tasks, &posture);
        worst.0 = worst.0.max(out.max_position_error_m);
        worst.1 = worst.1.max(out.max_rotation_error_rad);
        for (k, q) in state.q.iter().enumerate() {
            let l = &model.joints[k].limits;
            assert!(*q >= l.lower_rad && *q <= l.upper_rad);
        }
    }
    println!("worst position error {:.3e} m, rotation error {:.3e} rad", worst.0, worst.1);
    assert!(worst.0 < 1e-3 && worst.1 < 1f64.to_radians(), "{worst:?}");
}

#[test]
fn joint_limits_hold_on_unreachable_targets() {
    let model = crate::common::g1_model();
    let solver = IkSolver::default();
    let q0 = vec![0.0; model.dof()];
    let hand = model.link_id("left_wrist_yaw_link").unwrap();
    let foot = model.link_id("right_ankle_roll_link").unwrap();
    // a hand 3 m away behind the body and a foot 1 m through the floor
    let tasks = vec![
        IkTask { link: hand, point_in_link: Vector3::zeros(), target_in_world: Vector3::new(-3.0, 0.5, 1.0), target_rotation: None, position_weight: 1.0, rotation_weight: 0.0 },
        IkTask { link: foot, point_in_link: Vector3::zeros(), target_in_world: Vector3::new(0.3, -0.1, -1.0), target_rotation: None, position_weight: 1.0, rotation_weight: 0.0 },
    ];
    let mut state = IkState { world_from_root: Isometry3::translation(0.0, 0.0, 0.78), q: q0.clone() };
    let out = solver.solve(&model, &mut state, &tasks, &q0);
    assert!(out.max_position_error_m > 0.5);
    for (k, q) in state.q.iter().enumerate() {
        let l = &model.joints[k].limits;
        assert!(*q >= l.lower_rad && *q <= l.upper_rad, "{} = {q} outside [{}, {}]", model.joints[k].name, l.lower_rad, l.upper_rad);
    }
}

/// A random standing-ish configuration, a hand held where it is and an elbow target 20 cm off:
/// returns the hand's move (m, by FK) after the solve with and without the hold.
fn held_hand_moves(seed: u64) -> (f64, f64) {
    use mimic::retarget::{HeldPoint, Stage1Hold};
    let model = crate::common::g1_model();
    let mut rng = crate::common::rng(seed);
    let q0 = crate::common::random_q(&model, &mut rng);
    let root = Isometry3::translation(0.0, 0.0, 0.78);
    let poses = model.forward_kinematics(&root, &q0).unwrap();
    let (hand, elbow) = (model.link_id("left_wrist_yaw_link").unwrap(), model.link_id("left_elbow_link").unwrap());
    let hand_then = poses[hand].translation.vector;
    let tasks = vec![
        IkTask { link: hand, point_in_link: Vector3::zeros(), target_in_world: hand_then, target_rotation: None, position_weight: 10.0, rotation_weight: 0.0 },
        IkTask { link: elbow, point_in_link: Vector3::zeros(), target_in_world: poses[elbow].translation.vector + Vector3::new(0.0, 0.2, -0.1), target_rotation: None, position_weight: 1.0, rotation_weight: 0.0 },
    ];
    let solver = IkSolver { max_iterations: 50, fixed_root: true, ..IkSolver::default() };
    let moved = |hold: Option<&Stage1Hold>| {
        let mut state = IkState { world_from_root: root, q: q0.clone() };
        solver.solve_constrained(&model, &mut state, &tasks, &q0, hold.map(|h| h as &dyn mimic::retarget::StepConstraints));
        (model.forward_kinematics(&state.world_from_root, &state.q).unwrap()[hand].translation.vector - hand_then).norm()
    };
    // the hand starts on its target: held within 2 mm of it
    let hold = Stage1Hold::new(None, vec![HeldPoint { link: hand, point_in_link: Vector3::zeros(), centre_in_world: hand_then, radius_m: 0.002 }]);
    (moved(None), moved(Some(&hold)))
}

#[test]
fn a_held_hand_stays_within_the_tolerance_while_its_elbow_is_pulled_away() {
    let mut free_worst = 0.0f64;
    let mut held_worst = 0.0f64;
    for seed in 0..8 {
        let (free, held) = held_hand_moves(100 + seed);
        free_worst = free_worst.max(free);
        held_worst = held_worst.max(held);
    }
    println!("hand moved by the elbow's pull: up to {:.1} mm free, {:.3} mm held (tolerance 2 mm)", 1e3 * free_worst, 1e3 * held_worst);
    // the pull does move a free hand (weights alone give way), and the hold keeps it within
    // 2 mm + the solver's violation tolerance (0.1 mm)
    assert!(free_worst > 0.004, "the case does not pull the hand");
    assert!(held_worst <= 0.0021, "{held_worst}");
}

#[test]
fn a_held_point_row_is_the_derivative_of_its_distance() {
    use mimic::retarget::{HeldPoint, Stage1Hold, StepConstraints};
    let model = crate::common::g1_model();
    let mut rng = crate::common::rng(7);
    let tau = 0.002;
    for _ in 0..5 {
        let q = crate::common::random_q(&model, &mut rng);
        let root = crate::common::random_pose(&mut rng);
        let state = IkState { world_from_root: root, q: q.clone() };
        let poses = model.forward_kinematics(&root, &q).unwrap();
        let hand = model.link_id("right_wrist_yaw_link").unwrap();
        let point = Vector3::new(0.03, -0.01, 0.02);
        let p = poses[hand] * nalgebra::Point3::from(point);
        // held within τ of a centre 5 mm away, so the point has its row: −n·J Δ ≥ |d| − τ
        let held = p.coords + Vector3::new(0.003, -0.004, 0.0);
        let hold = Stage1Hold::new(None, vec![HeldPoint { link: hand, point_in_link: point, centre_in_world: held, radius_m: tau }]);
        let mut rows = mimic::retarget::StepRows::new(6 + model.dof());
        hold.linearise(&model, &state, &poses, &mut rows);
        assert_eq!(rows.len(), 1);
        assert!((rows.b(0) - (0.005 - tau)).abs() < 1e-12);
        // τ − |d| along each joint by central differences equals a (the row is of τ − |d|)
        let g = |q: &[f64]| {
            let poses = model.forward_kinematics(&root, q).unwrap();
            tau - ((poses[hand] * nalgebra::Point3::from(point)).coords - held).norm()
        };
        for k in 0..model.dof() {
            let h = 1e-6;
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[k] += h;
            qm[k] -= h;
            let fd = (g(&qp) - g(&qm)) / (2.0 * h);
            assert!((rows.a(0)[6 + k] - fd).abs() < 1e-6, "joint {k}: row {} vs fd {fd}", rows.a(0)[6 + k]);
        }
    }
}

/// The G1's collision model as retargeting builds it (feet [left, right]), with its robot.
fn g1_collision_model() -> (mimic::robot::RobotConfig, mimic::robot::RobotModel, mimic::retarget::SelfCollisionModel) {
    let robot = crate::common::g1_config();
    let model = crate::common::g1_model();
    let meshes = mimic::robot::CollisionMeshes::load(&robot).unwrap();
    let cfg = mimic::config::Config::default().retarget;
    let mut feet_by_side: Vec<_> = robot.feet.iter().collect();
    feet_by_side.sort_by_key(|f| !f.side.starts_with('l'));
    let feet: Vec<String> = feet_by_side.iter().map(|f| f.body.clone()).collect();
    let c = mimic::retarget::SelfCollisionModel::build(&model, &meshes, &feet, cfg.capsules_per_link, cfg.collision_margin_m, cfg.collision_band_m, cfg.tolerated_overlap_m, true).unwrap();
    (robot, model, c)
}

#[test]
fn queries_after_a_linearisation_find_what_fresh_queries_find() {
    use mimic::retarget::StepConstraints;
    let (_, model, with_reference) = g1_collision_model();
    let (_, _, fresh) = g1_collision_model();
    let mut rng = crate::common::rng(5);
    let mut compared = 0;
    for _ in 0..6 {
        let q0 = crate::common::random_q(&model, &mut rng);
        let root = Isometry3::translation(0.0, 0.0, 0.8);
        let poses0 = model.forward_kinematics(&root, &q0).unwrap();
        // the linearisation keeps its gap bounds; the other model never linearises
        with_reference.prepare(&poses0, 0.2);
        fresh.prepare(&poses0, 0.2);
        let mut rows = mimic::retarget::StepRows::new(6 + model.dof());
        with_reference.linearise(&model, &IkState { world_from_root: root, q: q0.clone() }, &poses0, &mut rows);
        for step in [0.002, 0.01, 0.05] {
            use rand::Rng;
            let q1: Vec<f64> = q0.iter().map(|q| q + rng.random_range(-step..step)).collect();
            let poses1 = model.forward_kinematics(&root, &q1).unwrap();
            let (a, b) = (with_reference.violation(&poses1), fresh.violation(&poses1));
            assert!((a - b).abs() < 1e-5, "violation {a} after the linearisation, {b} fresh (step {step} rad)");
            let (a, b) = (with_reference.worst_violation(&poses1, 0.002), fresh.worst_violation(&poses1, 0.002));
            assert!(a == b || (a - b).abs() < 1e-5, "worst violation {a} after the linearisation, {b} fresh (step {step} rad)");
            compared += 1;
        }
    }
    assert_eq!(compared, 18);
}

#[test]
fn a_swinging_foot_must_clear_the_floor_and_a_planted_one_may_touch_it() {
    let (robot, model, c) = g1_collision_model();
    let cfg = mimic::config::Config::default().retarget;
    let q = robot.standing_q().unwrap();
    let poses_at = |h: f64| model.forward_kinematics(&Isometry3::translation(0.0, 0.0, h), &q).unwrap();
    // lower the standing robot until a swinging left foot is just inside its clearance
    let swinging = |h: f64| {
        c.set_swing_clearance([cfg.swing_clearance_m, 0.0]);
        c.worst_violation(&poses_at(h), 0.0)
    };
    let mut h = 1.0;
    while swinging(h) <= 0.0 {
        h -= 0.001;
        assert!(h > 0.3, "the swing clearance never binds");
    }
    // 5 mm lower the foot is ~5 mm above the floor: the violation grows 1:1 with the drop
    let (v1, v2) = (swinging(h), swinging(h - 0.005));
    assert!((v2 - v1 - 0.005).abs() < 1e-6, "violation {v1} → {v2} over a 5 mm drop");
    assert!(v2 < cfg.swing_clearance_m, "the foot is still above the floor");
    // the same foot planted (not swinging) may sit there; the right foot swinging binds alike
    c.set_swing_clearance([0.0, 0.0]);
    assert!(c.worst_violation(&poses_at(h - 0.005), 0.0) <= 0.0);
    c.set_swing_clearance([0.0, cfg.swing_clearance_m]);
    assert!((c.worst_violation(&poses_at(h - 0.005), 0.0) - v2).abs() < 1e-3, "the G1's feet are mirror images");
}
