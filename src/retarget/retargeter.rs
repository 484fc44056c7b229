//! The retargeting stage: `run(human, robot, &RetargetSection) -> RetargetOutput`.
//!
//! Per frame, warm-started from the previous frame (stage 1 from its own last two answers at
//! constant velocity, the root at its last offset from its target; stage 2 from stage 1's answer
//! plus the offset stage 2 added last frame), two IK stages on mimic's own kinematics:
//! (1) root and end effectors: pelvis pose, feet (sole centre and orientation; flat and planted
//! while the human foot is in contact), hands, and on the G1 the torso orientation, solved to
//! convergence, under the self-collision and floor constraints in frames where its answer
//! without them violates one; (2) the same tasks ×`stage1_weight_in_stage2` plus hips, knees,
//! shoulders and elbows, moving the joints only (the root stays where stage 1 put it), under the
//! constraints and with no stage-1 task's error growing by more than `stage1_tolerance_m`
//! (`stage1_hold.rs`). The stage of each
//! correspondence is the robot config's. Joint limits are hard (the
//! solver's box), and so are the URDF velocity limits (a ±limit·dt box about the previous
//! frame; in frames where no human limb segment turns faster than `joint_speed_cap_rad_s`,
//! the box also holds every joint under that cap). Targets: human positions relative to the human's floor level, scaled by
//! s = robot leg length / human leg length (arms relative to the shoulder by the arm ratio);
//! the root corresponds at the hip centre. After IK no sole point is below z = 0.

use std::time::Instant;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

use super::contact_plan::FootPlan;
use super::fidelity::{self, Fidelity, FidelityInput, MeasuredPoint};
use super::human_targets::{HumanTargets, require};
use super::{HeldPoint, IkSolver, IkState, IkTask, RetargetError, SelfCollisionModel, Stage1Hold};
use crate::body::{BodyJoint, HumanMotion, median};
use crate::config::RetargetSection;
use crate::robot::{CollisionMeshes, CorrespondenceKind, RobotConfig, RobotModel, RobotMotion};

/// How far any link may move in one constrained stage-1 solve from the warm start (m): the
/// pairs whose bounding spheres are farther apart at the start are not queried.
const STAGE1_REACH_M: f64 = 0.2;
/// The same for stage 2, which starts at stage 1's answer (m).
const STAGE2_REACH_M: f64 = 0.1;

/// What retargeting measured about its own solve.
#[derive(Debug, Clone, Serialize)]
pub struct RetargetStats {
    pub frames: usize,
    /// Uniform scale s (robot leg / human leg) and the arm scale.
    pub scale: f64,
    pub arm_scale: f64,
    pub human_floor_z_m: f64,
    pub contact_frames: [usize; 2],
    /// Contacts whose plant pivots with the human foot: (foot, first frame, turn in rad).
    pub pivot_contacts: Vec<(String, usize, f64)>,
    /// Largest stage-1 position-task error increase caused by stage 2 (m), and frames over the tolerance.
    pub stage1_drift_max_m: f64,
    pub stage1_drift_frames: usize,
    /// The same largest increase per stage-1 task, by the task's link (m): which of root, feet
    /// and hands stage 2 moves.
    pub stage1_drift_max_by_task_m: std::collections::BTreeMap<String, f64>,
    /// Frames where some joint moves faster than its URDF velocity limit (the solve's velocity box
    /// keeps this empty; it is measured, not assumed).
    pub velocity_limit_frames: Vec<usize>,
    /// Frames where some joint moves faster than `retarget.joint_speed_cap_rad_s`, and those of
    /// them where no human limb segment turns that fast (in the world or relative to its parent)
    /// within ±1 frame (not demanded by the human).
    pub speed_cap_frames: Vec<usize>,
    pub speed_cap_frames_not_demanded: Vec<usize>,
    /// Frames where a human limb segment turns faster than the cap, in the world or relative to its parent.
    pub human_fast_frames: usize,
    /// Mean IK iterations per frame (both stages).
    pub mean_iterations: f64,
    /// Link pairs kept apart by the self-collision constraints (capsule proxies), and frames where
    /// the final pose still has two proxies overlapping or a floor link below z = 0, with the
    /// deepest such overlap.
    pub collision_pairs_checked: usize,
    /// Frames whose stage 1 was solved under the collision constraints (its unconstrained
    /// answer violated one, or the previous frame's constrained answer had one near binding).
    pub stage1_constrained_frames: Vec<usize>,
    /// Frames whose stage 2, started at stage 1's answer plus the previous frame's stage-2
    /// offset, ended outside the hold or collision constraints and was solved again from stage
    /// 1's answer (the better of the two kept).
    pub stage2_restarted_frames: Vec<usize>,
    /// Frames whose stage-2 solve ended with two hulls (or a hull and the floor) overlapping, and
    /// got 4× the iterations.
    pub repaired_frames: Vec<usize>,
    /// Of those, frames still overlapping that were solved again from the previous frame's joints.
    pub restarted_frames: Vec<usize>,
    pub proxy_collision_frames: Vec<usize>,
    pub deepest_proxy_collision: Option<super::ProxyGap>,
    /// Frames in which each collision constraint is active at the end of the solve (within 1 mm
    /// of its clearance), "link_a / link_b" (or "link / floor").
    pub active_collision_constraints: std::collections::BTreeMap<String, usize>,
    /// Largest lift applied to keep every sole point at or above the floor (m).
    pub max_floor_lift_m: f64,
    pub solve_s: f64,
    /// Of which: reading the robot's meshes and fitting proxies (once per call), and the per-frame loop.
    pub setup_s: f64,
    pub per_frame_loop_s: f64,
    /// The human's own foot sliding (mm/frame at the robot's scale): horizontal motion of the lower
    /// sole joint (heel or toe) between consecutive contact frames, the yardstick for the robot's.
    pub human_foot_sliding_mm_per_frame: crate::validate::MeanP95,
    /// How closely the motion follows the scaled human (`fidelity.rs`, docs/metrics.md).
    pub fidelity: Fidelity,
}

pub struct RetargetOutput {
    pub motion: RobotMotion,
    pub stats: RetargetStats,
}

/// Robot geometry the mapping needs, from FK at the zero pose.
struct RobotDims {
    leg_m: f64,
    arm_m: f64,
    upper_arm_m: f64,
    forearm_m: f64,
    /// Pelvis origin relative to the hip centre, in the pelvis frame.
    pelvis_from_hip_centre: Vector3<f64>,
    /// Sole centre in the foot link frame, and the sole points relative to it.
    sole_centre: Vector3<f64>,
    sole_points: Vec<Vector3<f64>>,
    /// Half the hip-centre distance (m).
    half_hip_m: f64,
    /// The torso link's origin (the waist pivot) in the pelvis frame, and each shoulder (left,
    /// right) in the torso frame, at the zero pose: the arms hang from the robot's own shoulders.
    torso_in_pelvis: Vector3<f64>,
    shoulder_in_torso: [Vector3<f64>; 2],
}

fn robot_dims(model: &RobotModel, robot: &RobotConfig, meshes: &CollisionMeshes) -> Result<RobotDims, RetargetError> {
    let poses = model.forward_kinematics(&Isometry3::identity(), &vec![0.0; model.dof()])?;
    let at = |name: &str| -> Result<Vector3<f64>, RetargetError> { Ok(poses[model.link_id(name)?].translation.vector) };
    let foot = robot.feet.first().ok_or(RetargetError::Input { reason: "robot.toml has no feet".into() })?;
    // the sole: the foot mesh's vertices within 5 mm of its bottom and the sphere bottoms; the
    // sole centre is the spheres' mean at the lowest height of either
    let n = foot.sole_spheres.len() as f64;
    let mut centre = foot.sole_spheres.iter().fold(Vector3::zeros(), |a, s| a + Vector3::from(s.center_in_foot)) / n;
    let mesh = meshes.vertices(&foot.body)?;
    let mut sole: Vec<Vector3<f64>> = foot.sole_spheres.iter().map(|s| Vector3::new(s.center_in_foot[0], s.center_in_foot[1], s.center_in_foot[2] - s.radius_m)).collect();
    let mesh_low = mesh.iter().map(|v| v.z).fold(f64::INFINITY, f64::min);
    sole.extend(mesh.iter().filter(|v| v.z < mesh_low + 0.005).copied());
    centre.z = sole.iter().map(|v| v.z).fold(f64::INFINITY, f64::min);
    let sole_points: Vec<Vector3<f64>> = sole.iter().map(|v| v - centre).collect();
    let hip = at("left_hip_roll_link")?;
    let knee = at("left_knee_link")?;
    let ankle = at("left_ankle_roll_link")?;
    let hip_r = at("right_hip_roll_link")?;
    let shoulder = at("left_shoulder_roll_link")?;
    let elbow = at("left_elbow_link")?;
    let wrist = at("left_wrist_yaw_link")?;
    Ok(RobotDims {
        leg_m: (hip - knee).norm() + (knee - ankle).norm() - centre.z,
        arm_m: (shoulder - elbow).norm() + (elbow - wrist).norm(),
        upper_arm_m: (shoulder - elbow).norm(),
        forearm_m: (elbow - wrist).norm(),
        pelvis_from_hip_centre: -(hip + hip_r) / 2.0,
        sole_centre: centre,
        sole_points,
        half_hip_m: (hip - hip_r).norm() / 2.0,
        torso_in_pelvis: at("torso_link")?,
        shoulder_in_torso: [shoulder - at("torso_link")?, at("right_shoulder_roll_link")? - at("torso_link")?],
    })
}

fn bone(m: &HumanMotion, a: BodyJoint, b: BodyJoint) -> Result<f64, RetargetError> {
    let mut v = Vec::with_capacity(m.n_frames);
    for f in 0..m.n_frames {
        v.push((require(m, f, a)? - require(m, f, b)?).norm());
    }
    Ok(median(&mut v).unwrap_or(0.0))
}

pub fn run(human: &HumanMotion, robot: &RobotConfig, model: &RobotModel, cfg: &RetargetSection) -> Result<RetargetOutput, RetargetError> {
    use BodyJoint::*;
    let t0 = Instant::now();
    human.check_finite().map_err(|e| RetargetError::Input { reason: e.to_string() })?;
    let targets = HumanTargets::build(human, cfg)?;
    let meshes = CollisionMeshes::load(robot)?;
    let dims = robot_dims(model, robot, &meshes)?;
    let n = human.n_frames;
    let floor = targets.floor_z;

    // ---- scales
    let mut ankle_h: Vec<f64> = Vec::new();
    for (s, ankle) in [LeftAnkle, RightAnkle].iter().enumerate() {
        for f in 0..n {
            if targets.feet[s].in_contact[f] {
                ankle_h.push(require(human, f, *ankle)?.z - floor);
            }
        }
    }
    let ankle_h = median(&mut ankle_h).unwrap_or(0.0).max(0.0);
    let human_leg = (bone(human, LeftHip, LeftKnee)? + bone(human, RightHip, RightKnee)? + bone(human, LeftKnee, LeftAnkle)? + bone(human, RightKnee, RightAnkle)?) / 2.0 + ankle_h;
    let human_arm = (bone(human, LeftShoulder, LeftElbow)? + bone(human, RightShoulder, RightElbow)? + bone(human, LeftElbow, LeftWrist)? + bone(human, RightElbow, RightWrist)?) / 2.0;
    if !(human_leg > 0.2 && human_arm > 0.1) {
        return Err(RetargetError::Input { reason: format!("implausible human limb lengths (leg {human_leg:.3} m, arm {human_arm:.3} m); check the input units") });
    }
    let s = dims.leg_m / human_leg;
    let s_arm = dims.arm_m / human_arm;
    let scaled = |p: Vector3<f64>| Vector3::new(s * p.x, s * p.y, s * (p.z - floor));
    // the G1's pelvis and shoulders are wider than a scaled human's: each leg's and arm's targets
    // move sideways (along the pelvis / torso left axis) by the width difference, so a foot under
    // the human's hip lands under the robot's hip and legs and arms do not cut into each other
    let human_half_hip = bone(human, LeftHip, RightHip)? / 2.0;
    let hip_shift = dims.half_hip_m - s * human_half_hip;
    let left_axis = |q: &UnitQuaternion<f64>| {
        let y = q * Vector3::y();
        Vector3::new(y.x, y.y, 0.0).try_normalize(1e-9).unwrap_or(Vector3::y())
    };
    let side_sign = |j: BodyJoint| if j.name().starts_with("left") { 1.0 } else { -1.0 };
    let leg_shift = |f: usize, j: BodyJoint| side_sign(j) * hip_shift * left_axis(&targets.pelvis_rotation[f]);

    // ---- the contact plan: each foot's target and weight per frame
    let mut human_soles: [Vec<Vector3<f64>>; 2] = [Vec::new(), Vec::new()];
    let plans: [FootPlan; 2] = [0, 1].map(|side| {
        let foot = &targets.feet[side];
        let ankle = if side == 0 { LeftAnkle } else { RightAnkle };
        let human_foot: Vec<(Vector3<f64>, UnitQuaternion<f64>)> = (0..n).map(|f| (scaled(foot.sole_mid[f]) + leg_shift(f, ankle), foot.rotation[f])).collect();
        // the scaled human's own sole centres, before planting (what fidelity is measured against)
        human_soles[side] = human_foot.iter().map(|t| t.0).collect();
        // the right sole mirrors the left
        let mirror = if side == 0 { 1.0 } else { -1.0 };
        let soles: Vec<Vector3<f64>> = dims.sole_points.iter().map(|p| Vector3::new(p.x, mirror * p.y, p.z)).collect();
        FootPlan::build(human_foot, foot, &soles, cfg)
    });

    // ---- tasks per frame
    let link = |name: &str| model.link_id(name);
    let table = &robot.retarget.correspondences;
    let joint_of = |name: &str| -> Result<BodyJoint, RetargetError> {
        BodyJoint::ALL.iter().copied().find(|j| j.name() == name).ok_or_else(|| RetargetError::Input {
            reason: format!("robot.toml [retarget] names unknown human joint '{name}'; valid: {}", BodyJoint::ALL.map(|j| j.name()).join(", ")),
        })
    };
    let mut resolved = Vec::new();
    for c in table {
        resolved.push((joint_of(&c.human)?, link(&c.link)?, c.kind, c.stage));
    }
    // self-collision and floor constraints on capsule proxies of every link
    let foot_bodies: Vec<String> = robot.feet.iter().map(|f| f.body.clone()).collect();
    let collision = SelfCollisionModel::build(model, &meshes, &foot_bodies, cfg.capsules_per_link, cfg.collision_margin_m, cfg.collision_band_m, cfg.tolerated_overlap_m, cfg.avoid_self_collision)?;
    // each foot's link and the y sign of its sole points (the right sole mirrors the left)
    let foot_links: Vec<(usize, f64)> = robot
        .feet
        .iter()
        .map(|foot| Ok((model.link_id(&foot.body)?, if foot.side == robot.feet[0].side { 1.0 } else { -1.0 })))
        .collect::<Result<_, RetargetError>>()?;
    let human_fast = human_fast_frames(human, &targets, cfg)?;
    let demanded = |f: usize| (f.saturating_sub(1)..=(f + 1).min(n - 1)).any(|k| human_fast[k]);
    let setup_s = t0.elapsed().as_secs_f64();
    let t_loop = Instant::now();
    // stage 2 (and its repairs) moves the joints only when it holds the root
    let stage2_solver = IkSolver { max_iterations: cfg.iterations, posture_weight: cfg.posture_weight, min_relative_gain: cfg.min_relative_gain, fixed_root: cfg.stage2_holds_root, ..IkSolver::default() };
    let repair = IkSolver { max_iterations: 4 * cfg.iterations, ..stage2_solver.clone() };
    // stage 1 runs to convergence: stage 2 holds the root it places, so an early stop would
    // carry over (and a mirrored motion stopping one iteration apart would not mirror)
    let stage1_solver = IkSolver { max_iterations: cfg.stage1_iterations, min_relative_gain: cfg.stage1_min_relative_gain, fixed_root: false, ..stage2_solver.clone() };
    // the first frame starts from the standing pose, far from the human's: 10× the iterations in
    // both stages, or the next frames would still be converging (joint-speed spikes)
    let first_frame = |s: &IkSolver| IkSolver { max_iterations: 10 * s.max_iterations, ..s.clone() };
    let (stage1_first, stage2_first) = (first_frame(&stage1_solver), first_frame(&stage2_solver));
    let q_stand = robot.standing_q()?;
    let mut motion = RobotMotion { fps: human.fps, root_in_world: Vec::with_capacity(n), world_from_root_rotation: Vec::with_capacity(n), q: Vec::with_capacity(n) };
    let mut state: Option<IkState> = None;
    // the last two frames' stage-1 answers (joints only for the older), the last root target,
    // and stage 2's change to stage 1's joints in the last frame: the next frame's starts
    let mut stage1_last: Option<(IkState, Option<Vec<f64>>)> = None;
    let mut last_root_target = Isometry3::identity();
    let mut stage2_offset: Option<Vec<f64>> = None;
    let mut drift_max = 0.0f64;
    let mut drift_by_task = std::collections::BTreeMap::new();
    let mut drift_frames = 0;
    let mut iterations = 0usize;
    let mut max_lift = 0.0f64;
    let mut proxy_collision_frames = Vec::new();
    let mut closest: Option<super::ProxyGap> = None;
    let mut active_constraints = std::collections::BTreeMap::new();
    let mut repaired_frames = Vec::new();
    let mut restarted_frames = Vec::new();
    let mut stage1_constrained_frames = Vec::new();
    let mut stage2_restarted_frames = Vec::new();
    // whether the last constrained stage-1 answer had a constraint within tolerance of binding
    let mut stage1_bound = false;
    let mut poses = vec![Isometry3::identity(); model.links.len()];
    let mut human_pelvis = Vec::with_capacity(n);
    let mut root_targets = Vec::with_capacity(n);
    let mut measured: Vec<MeasuredPoint> = Vec::new();
    for f in 0..n {
        let hip_centre = (require(human, f, LeftHip)? + require(human, f, RightHip)?) / 2.0;
        let root_rot = targets.pelvis_rotation[f];
        let root_pos = scaled(hip_centre) + root_rot * dims.pelvis_from_hip_centre;
        human_pelvis.push(hip_centre);
        root_targets.push(root_pos);
        let mut stage1 = Vec::new();
        let mut stage2 = Vec::new();
        let mut n_measured = 0;
        // the robot's shoulder with its pelvis at the root target and its torso at the human's
        // torso orientation: the arm targets hang from it (a scaled human shoulder sits lower on
        // the G1's longer torso, and hands placed from it pulled the whole robot 4 cm down)
        let robot_shoulder = |j: BodyJoint| root_pos + root_rot * dims.torso_in_pelvis + targets.torso_rotation[f] * dims.shoulder_in_torso[if side_sign(j) > 0.0 { 0 } else { 1 }];
        for &(hj, l, kind, stage) in &resolved {
            let task = match kind {
                CorrespondenceKind::Root => IkTask { link: l, point_in_link: Vector3::zeros(), target_in_world: root_pos, target_rotation: Some(root_rot), position_weight: cfg.root_weight, rotation_weight: cfg.root_rotation_weight },
                CorrespondenceKind::Foot => {
                    let side = if matches!(hj, LeftAnkle | LeftHeel | LeftToe) { 0 } else { 1 };
                    let (p, r) = plans[side].target[f];
                    let w = plans[side].weight_share[f];
                    IkTask { link: l, point_in_link: dims.sole_centre, target_in_world: p, target_rotation: Some(r), position_weight: w * cfg.foot_weight, rotation_weight: w * cfg.foot_rotation_weight }
                }
                CorrespondenceKind::Orientation => {
                    IkTask { link: l, point_in_link: Vector3::zeros(), target_in_world: Vector3::zeros(), target_rotation: Some(targets.torso_rotation[f]), position_weight: 0.0, rotation_weight: cfg.torso_rotation_weight }
                }
                CorrespondenceKind::Point => {
                    let p = require(human, f, hj)?;
                    // arms by direction: the robot's own segment lengths along the human's upper
                    // arm and forearm directions, from the (scaled, shifted) shoulder, so hand and
                    // elbow targets agree with each other and with the robot's reach
                    let arm = |sj: BodyJoint, ej: BodyJoint, wj: BodyJoint| -> Result<(Vector3<f64>, Vector3<f64>), RetargetError> {
                        let (sh, el, wr) = (require(human, f, sj)?, require(human, f, ej)?, require(human, f, wj)?);
                        let base = robot_shoulder(sj);
                        let elbow = base + dims.upper_arm_m * (el - sh).try_normalize(1e-9).unwrap_or(-Vector3::z());
                        let wrist = elbow + dims.forearm_m * (wr - el).try_normalize(1e-9).unwrap_or(-Vector3::z());
                        Ok((elbow, wrist))
                    };
                    let target = match hj {
                        LeftElbow => arm(LeftShoulder, LeftElbow, LeftWrist)?.0,
                        LeftWrist => arm(LeftShoulder, LeftElbow, LeftWrist)?.1,
                        RightElbow => arm(RightShoulder, RightElbow, RightWrist)?.0,
                        RightWrist => arm(RightShoulder, RightElbow, RightWrist)?.1,
                        LeftShoulder | RightShoulder => robot_shoulder(hj),
                        LeftHip | RightHip | LeftKnee | RightKnee => scaled(p) + leg_shift(f, hj),
                        _ => scaled(p),
                    };
                    let w = if stage == 1 { cfg.hand_weight } else { cfg.joint_weight };
                    IkTask { link: l, point_in_link: Vector3::zeros(), target_in_world: target, target_rotation: None, position_weight: w, rotation_weight: 0.0 }
                }
            };
            // fidelity is measured against the scaled human: a foot's own sole, not its plant
            if task.position_weight > 0.0 {
                let human_target = match kind {
                    CorrespondenceKind::Foot => human_soles[if matches!(hj, LeftAnkle | LeftHeel | LeftToe) { 0 } else { 1 }][f],
                    _ => task.target_in_world,
                };
                if f == 0 {
                    measured.push(MeasuredPoint { link: task.link, point_in_link: task.point_in_link, human_target_in_world: Vec::with_capacity(n) });
                }
                measured[n_measured].human_target_in_world.push(human_target);
                n_measured += 1;
            }
            if stage == 1 { stage1.push(task) } else { stage2.push(task) }
        }
        let root_target = Isometry3::from_parts(Translation3::from(root_pos), root_rot);
        let posture_base = state.take().unwrap_or_else(|| IkState { world_from_root: root_target, q: q_stand.clone() });
        // stage 1 starts one frame ahead of its own last answers (constant velocity; they
        // differ from stage 2's, which also has knee and elbow targets, and starting from
        // those made both stages walk the same ~0.1 rad back and forth every frame), the root
        // keeping its last offset from its target; the posture stays the previous frame
        let mut st = match &stage1_last {
            Some((last, before)) => {
                let lo_hi = model.joints.iter().map(|j| (j.limits.lower_rad, j.limits.upper_rad));
                let q = last.q.iter().zip(before.as_ref().unwrap_or(&last.q)).zip(lo_hi).map(|((a, b), (lo, hi))| (2.0 * a - b).clamp(lo, hi)).collect();
                let target_from_root = last_root_target.inverse() * last.world_from_root;
                IkState { world_from_root: root_target * target_from_root, q }
            }
            None => posture_base.clone(),
        };
        last_root_target = root_target;
        // posture: the previous frame, pulled a little toward the standing pose (smooth, and the
        // redundant joints such as the wrists stay near neutral)
        let posture: Vec<f64> = posture_base.q.iter().zip(&q_stand).map(|(q, q0)| q + cfg.posture_to_standing * (q0 - q)).collect();
        let (solve1, solve2) = if f == 0 { (&stage1_first, &stage2_first) } else { (&stage1_solver, &stage2_solver) };
        // joint speeds stay within the URDF velocity limits, and under the speed cap where no
        // human limb demands more: a box of ±speed·dt about the previous frame (hard, like the
        // position limits)
        let velocity_box: Option<(Vec<f64>, Vec<f64>)> = (f > 0).then(|| {
            let dt = 1.0 / human.fps;
            let capped = cfg.cap_joint_speed && !demanded(f);
            let speed = |j: &crate::robot::ActuatedJoint| if capped { j.limits.velocity_rad_per_s.min(cfg.joint_speed_cap_rad_s) } else { j.limits.velocity_rad_per_s };
            model.joints.iter().zip(&posture_base.q).map(|(j, q)| (q - (1.0 - 1e-6) * speed(j) * dt, q + (1.0 - 1e-6) * speed(j) * dt)).unzip()
        });
        let bounds = velocity_box.as_ref().map(|(l, h)| (l.as_slice(), h.as_slice()));
        // stage 1's answer must itself be collision-free, or stage 2 (which keeps the
        // constraints) would push the hands and feet off it. Most frames' unconstrained answer
        // is; a frame whose answer violates any constraint is solved again from the warm start
        // under the constraints (any: at a threshold the two answers would differ by the
        // threshold's worth, and a mirrored motion crossing it on the other side would not
        // mirror), and while the constrained answers keep a constraint near binding the next
        // frames go to the constrained solve directly (an unconstrained answer whose constraints
        // all stay slack is the constrained one)
        let start = st.clone();
        let mut stage1_iterations = 0;
        let mut constrained = cfg.stage1_avoids_collision && stage1_bound;
        if !constrained {
            stage1_iterations += solve1.solve_within(model, &mut st, &stage1, &posture, None, bounds).iterations;
            model.forward_kinematics_into(&st.world_from_root, &st.q, &mut poses)?;
            collision.prepare(&poses, STAGE2_REACH_M);
            constrained = cfg.stage1_avoids_collision && collision.worst_violation(&poses, 0.0) > 0.0;
        }
        stage1_bound = false;
        if constrained {
            st = start;
            model.forward_kinematics_into(&st.world_from_root, &st.q, &mut poses)?;
            collision.prepare(&poses, STAGE1_REACH_M);
            stage1_iterations += solve1.solve_within(model, &mut st, &stage1, &posture, Some(&collision), bounds).iterations;
            model.forward_kinematics_into(&st.world_from_root, &st.q, &mut poses)?;
            // judged on the pairs the solve kept (all of them if some link went beyond their
            // reach), whose last linearisation's gap bounds skip most
            if !collision.prepared_covers(&poses, cfg.stage1_tolerance_m) {
                collision.release();
            }
            stage1_bound = collision.worst_violation(&poses, cfg.stage1_tolerance_m) > -cfg.stage1_tolerance_m;
            collision.prepare(&poses, STAGE2_REACH_M);
            stage1_constrained_frames.push(f);
        }
        // (`poses` are at stage 1's answer: both paths above end with its FK)
        let err1 = position_errors(&stage1, &poses);
        let mut both: Vec<IkTask> = stage1
            .iter()
            .map(|t| IkTask { position_weight: t.position_weight * cfg.stage1_weight_in_stage2, rotation_weight: t.rotation_weight * cfg.stage1_weight_in_stage2, ..t.clone() })
            .collect();
        both.extend(stage2);
        // stage 2 keeps every capsule pair and floor link apart (hard constraints in the solve,
        // over the pairs prepared at the stage-1 answer), and no stage-1 position task's error
        // grows by more than `stage1_tolerance_m` (hard, beside the collision rows)
        let held: Vec<HeldPoint> = stage1
            .iter()
            .zip(&err1)
            .filter(|(t, _)| t.position_weight > 0.0 && cfg.stage2_holds_stage1)
            .map(|(t, e)| HeldPoint { link: t.link, point_in_link: t.point_in_link, centre_in_world: t.target_in_world, radius_m: e + cfg.stage1_tolerance_m - solve2.violation_tolerance_m })
            .collect();
        let hold = Stage1Hold::new(Some(&collision), held);
        // stage 2 starts at stage 1's answer plus the offset stage 2 added to it last frame
        // (the solver clamps it into the limits and the velocity box)
        let stage1_answer = st.clone();
        if let Some(offset) = &stage2_offset {
            for (q, d) in st.q.iter_mut().zip(offset) {
                *q += d;
            }
        }
        let mut o2 = solve2.solve_within(model, &mut st, &both, &posture, Some(&hold), bounds);
        if stage2_offset.is_some() && o2.violation_m > solve2.violation_tolerance_m {
            // that start was too far outside the holds or the collision constraints for the
            // iterations to get back inside: solve again from stage 1's answer, which keeps them
            stage2_restarted_frames.push(f);
            let mut again = stage1_answer.clone();
            let o = solve2.solve_within(model, &mut again, &both, &posture, Some(&hold), bounds);
            let iterations = o2.iterations + o.iterations;
            if (o.violation_m, o.cost) < (o2.violation_m, o2.cost) {
                st = again;
                o2 = o;
            }
            o2.iterations = iterations;
        }
        // the final check covers every pair: the prepared ones, unless some link has moved far
        // enough for a pair left out to count
        model.forward_kinematics_into(&st.world_from_root, &st.q, &mut poses)?;
        if !collision.prepared_covers(&poses, 0.001) {
            collision.release();
        }
        let mut summary = collision.summary(&poses, 0.001);
        collision.release();
        if summary.deepest.is_some() {
            // two hulls (or a hull and the floor) still overlap when the iterations ran out: keep
            // iterating, over every pair, with 4× the iterations (a pair inside its clearance but
            // still apart is left as it is: the clearance is a buffer, not contact)
            let first = repair.solve_within(model, &mut st, &both, &posture, Some(&hold), bounds);
            o2.iterations += first.iterations;
            repaired_frames.push(f);
            model.forward_kinematics_into(&st.world_from_root, &st.q, &mut poses)?;
            summary = collision.summary(&poses, 0.001);
            if summary.deepest.is_some() {
                // still overlapping (the warm start can jump a hand into the hip, and pushing it
                // out fights its target): solve again from the previous frame's joints, which
                // were apart (self-collision does not depend on the root), and keep that if it
                // overlaps less
                let mut again = IkState { world_from_root: st.world_from_root, q: posture_base.q.clone() };
                let o = repair.solve_within(model, &mut again, &both, &posture, Some(&hold), bounds);
                o2.iterations += o.iterations;
                model.forward_kinematics_into(&again.world_from_root, &again.q, &mut poses)?;
                let second = collision.summary(&poses, 0.001);
                let depth = |s: &super::CollisionSummary| s.deepest.as_ref().map_or(0.0, |d| -d.gap_m);
                if depth(&second) < depth(&summary) {
                    st = again;
                    summary = second;
                    restarted_frames.push(f);
                }
            }
        }
        // (FK into `poses` at the final state: the sole check below reads them)
        let err2 = task_errors(model, &st, &stage1, &mut poses);
        for (a, b) in &summary.active {
            *active_constraints.entry(format!("{a} / {b}")).or_insert(0) += 1;
        }
        if let Some(c) = summary.deepest {
            proxy_collision_frames.push(f);
            if closest.as_ref().is_none_or(|b: &super::ProxyGap| c.gap_m < b.gap_m) {
                closest = Some(c);
            }
        }
        // position tasks only (an orientation task's "position error" is no target's)
        let mut drift = 0.0f64;
        for ((t, a), b) in stage1.iter().zip(&err1).zip(&err2).filter(|((t, _), _)| t.position_weight > 0.0) {
            let worst = drift_by_task.entry(model.links[t.link].name.clone()).or_insert(0.0f64);
            *worst = worst.max(b - a);
            drift = drift.max(b - a);
        }
        drift_max = drift_max.max(drift);
        if drift > cfg.stage1_tolerance_m {
            drift_frames += 1;
        }
        iterations += stage1_iterations + o2.iterations;
        // keep every sole point at or above the floor
        let mut lowest = f64::INFINITY;
        for &(fl, mirror) in &foot_links {
            for p in &dims.sole_points {
                let v = dims.sole_centre + p;
                lowest = lowest.min((poses[fl] * Point3::new(v.x, mirror * v.y, v.z)).z);
            }
        }
        let mut out = st.clone();
        if lowest < 0.0 {
            out.world_from_root.translation.vector.z -= lowest;
            max_lift = max_lift.max(-lowest);
        }
        motion.root_in_world.push(out.world_from_root.translation.vector);
        motion.world_from_root_rotation.push(out.world_from_root.rotation);
        motion.q.push(out.q.clone());
        stage2_offset = Some(st.q.iter().zip(&stage1_answer.q).map(|(q2, q1)| q2 - q1).collect());
        stage1_last = Some((stage1_answer, stage1_last.take().map(|(last, _)| last.q)));
        state = Some(st);
    }
    let loop_s = t_loop.elapsed().as_secs_f64();
    // one pass over the joint speeds: URDF velocity limits and the cap
    let mut over_cap_frames = Vec::new();
    let mut over_cap_not_demanded = Vec::new();
    let mut velocity_limit_frames = Vec::new();
    for f in 1..n {
        let speeds = model.joints.iter().enumerate().map(|(j, joint)| ((motion.q[f][j] - motion.q[f - 1][j]).abs() * human.fps, joint.limits.velocity_rad_per_s));
        let (fastest, over_limit) = speeds.fold((0.0f64, false), |(m, o), (v, lim)| (m.max(v), o || v > lim));
        if over_limit {
            velocity_limit_frames.push(f);
        }
        if fastest > cfg.joint_speed_cap_rad_s {
            over_cap_frames.push(f);
            if !demanded(f) {
                over_cap_not_demanded.push(f);
            }
        }
    }
    // the human's own sliding, same contact frames as planted, at the robot's scale
    let mut hs = Vec::new();
    for (side, (heel, toe)) in [(LeftHeel, LeftToe), (RightHeel, RightToe)].iter().enumerate() {
        for f in 1..n {
            if !(targets.feet[side].in_contact[f] && targets.feet[side].in_contact[f - 1]) {
                continue;
            }
            // the lower of heel and toe, as contact detection uses
            let (h, t) = (require(human, f, *heel)?, require(human, f, *toe)?);
            let lower = if h.z <= t.z { *heel } else { *toe };
            let d = require(human, f, lower)? - require(human, f - 1, lower)?;
            hs.push(s * (d.x * d.x + d.y * d.y).sqrt() * 1000.0);
        }
    }
    let human_sliding = crate::validate::MeanP95 { mean: crate::validate::mean(&hs), p95: crate::validate::percentile(&hs, 95.0) };
    let fidelity = fidelity::measure(&FidelityInput { human, robot: &motion, model, scale: s, human_pelvis: &human_pelvis, root_target: &root_targets, points: &measured })?;
    let stats = RetargetStats {
        frames: n,
        scale: s,
        arm_scale: s_arm,
        human_floor_z_m: floor,
        contact_frames: [0, 1].map(|i| targets.feet[i].in_contact.iter().filter(|c| **c).count()),
        pivot_contacts: (0..2).flat_map(|i| plans[i].pivots.iter().map(move |(f, t)| (if i == 0 { "left" } else { "right" }.to_string(), *f, *t))).collect(),
        stage1_drift_max_m: drift_max,
        stage1_drift_frames: drift_frames,
        stage1_drift_max_by_task_m: drift_by_task,
        velocity_limit_frames,
        speed_cap_frames: over_cap_frames,
        speed_cap_frames_not_demanded: over_cap_not_demanded,
        human_fast_frames: human_fast.iter().filter(|x| **x).count(),
        mean_iterations: iterations as f64 / n as f64,
        collision_pairs_checked: collision.pair_count(),
        repaired_frames,
        restarted_frames,
        stage1_constrained_frames,
        stage2_restarted_frames,
        proxy_collision_frames,
        deepest_proxy_collision: closest,
        active_collision_constraints: active_constraints,
        max_floor_lift_m: max_lift,
        solve_s: t0.elapsed().as_secs_f64(),
        setup_s,
        per_frame_loop_s: loop_s,
        human_foot_sliding_mm_per_frame: human_sliding,
        fidelity,
    };
    Ok(RetargetOutput { motion, stats })
}

/// Frames where a human limb segment (thigh, shank, foot, upper arm, forearm) turns faster
/// than the cap either in the world (a pelvis spinning over a planted foot: the robot's planted
/// foot cannot pivot, so its hip turns at that rate) or relative to its parent (the pelvis or
/// torso frame for thighs and upper arms, the angle to the parent segment for the rest: a knee
/// can bend at 12 rad/s while neither thigh nor shank turns at more than 6 in the world). A
/// robot joint faster than the cap is "demanded" within ±1 frame of one.
fn human_fast_frames(human: &HumanMotion, targets: &HumanTargets, cfg: &RetargetSection) -> Result<Vec<bool>, RetargetError> {
    use BodyJoint::*;
    let n = human.n_frames;
    let chains: [(BodyJoint, BodyJoint, Option<(BodyJoint, BodyJoint)>, bool); 10] = [
        (LeftHip, LeftKnee, None, false), (RightHip, RightKnee, None, false),
        (LeftKnee, LeftAnkle, Some((LeftHip, LeftKnee)), false), (RightKnee, RightAnkle, Some((RightHip, RightKnee)), false),
        (LeftAnkle, LeftToe, Some((LeftKnee, LeftAnkle)), false), (RightAnkle, RightToe, Some((RightKnee, RightAnkle)), false),
        (LeftShoulder, LeftElbow, None, true), (RightShoulder, RightElbow, None, true),
        (LeftElbow, LeftWrist, Some((LeftShoulder, LeftElbow)), true), (RightElbow, RightWrist, Some((RightShoulder, RightElbow)), true),
    ];
    let mut human_fast = vec![false; n];
    for f in 1..n {
        for &(a, b, parent, upper) in &chains {
            let seg = |k: usize| -> Result<Vector3<f64>, RetargetError> { Ok(require(human, k, b)? - require(human, k, a)?) };
            let (d0, d1) = (seg(f - 1)?, seg(f)?);
            if d0.norm() < 1e-9 || d1.norm() < 1e-9 {
                continue;
            }
            let world_rate = d0.angle(&d1) * human.fps;
            let rate = match parent {
                // the angle between the segment and its parent segment
                Some((pa, pb)) => {
                    let p = |k: usize| -> Result<Vector3<f64>, RetargetError> { Ok(require(human, k, pb)? - require(human, k, pa)?) };
                    (d1.angle(&p(f)?) - d0.angle(&p(f - 1)?)).abs() * human.fps
                }
                // the segment's direction in the pelvis (legs) or torso (arms) frame
                None => {
                    let frame = |k: usize| if upper { targets.torso_rotation[k] } else { targets.pelvis_rotation[k] };
                    (frame(f).inverse() * d1).angle(&(frame(f - 1).inverse() * d0)) * human.fps
                }
            };
            if rate.max(world_rate) > cfg.joint_speed_cap_rad_s {
                human_fast[f] = true;
            }
        }
    }
    Ok(human_fast)
}

/// Position error of each task at a state (m), after FK into `poses`.
fn task_errors(model: &RobotModel, st: &IkState, tasks: &[IkTask], poses: &mut [Isometry3<f64>]) -> Vec<f64> {
    model.forward_kinematics_into(&st.world_from_root, &st.q, poses).expect("dof");
    position_errors(tasks, poses)
}

/// Position error of each task at link poses already computed (m; 0 for a task without a
/// position weight).
fn position_errors(tasks: &[IkTask], poses: &[Isometry3<f64>]) -> Vec<f64> {
    tasks
        .iter()
        .map(|t| if t.position_weight > 0.0 { (poses[t.link] * Point3::from(t.point_in_link) - Point3::from(t.target_in_world)).norm() } else { 0.0 })
        .collect()
}
