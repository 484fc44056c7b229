//! The targets phase: scales the human into the robot's size and turns every frame into its
//! IK tasks (stage 1: root, torso orientation, feet, hands; stage 2: hips, knees, shoulders,
//! elbows), the feet from the contact plan.
//!
//! Targets: positions relative to the human's floor level × s = robot leg / human leg; legs
//! moved sideways by the hip-width difference; arms by direction from the robot's own shoulder
//! (the robot's segment lengths along the human's upper arm and forearm).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::contact_plan::FootPlan;
use super::fidelity::MeasuredPoint;
use super::human_targets::{HumanTargets, require};
use super::robot_dims::RobotDims;
use super::{IkTask, RetargetError};
use crate::body::{BodyJoint, HumanMotion, median};
use crate::config::RetargetSection;
use crate::robot::{CorrespondenceKind, RobotConfig, RobotModel};

/// One frame's tasks.
pub struct FrameTasks {
    pub stage1: Vec<IkTask>,
    pub stage2: Vec<IkTask>,
    pub root_target: Isometry3<f64>,
    /// [left, right]: how high the foot's sole must stay above the floor this frame (m;
    /// `swing_clearance_m` where it swings clear of its plants and their blends, else 0).
    pub swing_clearance_m: [f64; 2],
}

/// Every frame's tasks, and what the figures compare against.
pub struct TaskPlan {
    pub frames: Vec<FrameTasks>,
    /// s (robot leg / human leg) and the arm ratio.
    pub scale: f64,
    pub arm_scale: f64,
    pub feet: [FootPlan; 2],
    /// The human hip centre per frame (world, unscaled).
    pub human_pelvis: Vec<Vector3<f64>>,
    /// Each positioned correspondence's link point and its scaled human target per frame.
    pub measured: Vec<MeasuredPoint>,
}

fn bone(m: &HumanMotion, a: BodyJoint, b: BodyJoint) -> Result<f64, RetargetError> {
    let mut v = Vec::with_capacity(m.n_frames);
    for f in 0..m.n_frames {
        v.push((require(m, f, a)? - require(m, f, b)?).norm());
    }
    Ok(median(&mut v).unwrap_or(0.0))
}

fn side_sign(j: BodyJoint) -> f64 {
    if j.name().starts_with("left") { 1.0 } else { -1.0 }
}

fn foot_side(j: BodyJoint) -> usize {
    use BodyJoint::*;
    if matches!(j, LeftAnkle | LeftHeel | LeftToe) { 0 } else { 1 }
}

/// The horizontal left axis of a frame's rotation.
fn left_axis(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let y = q * Vector3::y();
    Vector3::new(y.x, y.y, 0.0).try_normalize(1e-9).unwrap_or(Vector3::y())
}

/// The robot config's correspondences, resolved: (human joint, link, kind, stage).
fn correspondences(robot: &RobotConfig, model: &RobotModel) -> Result<Vec<(BodyJoint, usize, CorrespondenceKind, u8)>, RetargetError> {
    robot
        .retarget
        .correspondences
        .iter()
        .map(|c| {
            let joint = BodyJoint::ALL.iter().copied().find(|j| j.name() == c.human).ok_or_else(|| RetargetError::Input {
                reason: format!("robot.toml [retarget] names unknown human joint '{}'; valid: {}", c.human, BodyJoint::ALL.map(|j| j.name()).join(", ")),
            })?;
            Ok((joint, model.link_id(&c.link)?, c.kind, c.stage))
        })
        .collect()
}

impl TaskPlan {
    pub fn build(human: &HumanMotion, targets: &HumanTargets, dims: &RobotDims, robot: &RobotConfig, model: &RobotModel, cfg: &RetargetSection) -> Result<Self, RetargetError> {
        use BodyJoint::*;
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
        let scaled = |p: Vector3<f64>| Vector3::new(s * p.x, s * p.y, s * (p.z - floor));
        // the G1's pelvis is wider than a scaled human's: each leg's targets move sideways (along
        // the pelvis left axis) by the width difference, so a foot under the human's hip lands
        // under the robot's hip
        let hip_shift = dims.half_hip_m - s * bone(human, LeftHip, RightHip)? / 2.0;
        let leg_shift = |f: usize, j: BodyJoint| side_sign(j) * hip_shift * left_axis(&targets.pelvis_rotation[f]);

        // ---- the contact plan: each foot's target and weight per frame
        let mut human_soles: [Vec<Vector3<f64>>; 2] = [Vec::new(), Vec::new()];
        let feet: [FootPlan; 2] = [0, 1].map(|side| {
            let foot = &targets.feet[side];
            let ankle = if side == 0 { LeftAnkle } else { RightAnkle };
            let human_foot: Vec<(Vector3<f64>, UnitQuaternion<f64>)> = (0..n).map(|f| (scaled(foot.sole_mid[f]) + leg_shift(f, ankle), foot.rotation[f])).collect();
            // the scaled human's own sole centres, before planting (what fidelity is measured against)
            human_soles[side] = human_foot.iter().map(|t| t.0).collect();
            // the right sole mirrors the left
            let mirror = if side == 0 { 1.0 } else { -1.0 };
            let soles: Vec<Vector3<f64>> = dims.sole_points.iter().map(|p| Vector3::new(p.x, mirror * p.y, p.z)).collect();
            FootPlan::build(human_foot, foot, &soles, human.fps, cfg)
        });

        // ---- every frame's tasks
        let resolved = correspondences(robot, model)?;
        let mut frames = Vec::with_capacity(n);
        let mut human_pelvis = Vec::with_capacity(n);
        let mut measured: Vec<MeasuredPoint> = Vec::new();
        for f in 0..n {
            let hip_centre = (require(human, f, LeftHip)? + require(human, f, RightHip)?) / 2.0;
            let root_rot = targets.pelvis_rotation[f];
            let root_pos = scaled(hip_centre) + root_rot * dims.pelvis_from_hip_centre;
            human_pelvis.push(hip_centre);
            // the robot's shoulder with its pelvis at the root target and its torso at the human's
            // torso orientation: the arm targets hang from it (a scaled human shoulder sits lower
            // on the G1's longer torso, and hands placed from it pulled the whole robot 4 cm down)
            let robot_shoulder = |j: BodyJoint| root_pos + root_rot * dims.torso_in_pelvis + targets.torso_rotation[f] * dims.shoulder_in_torso[if side_sign(j) > 0.0 { 0 } else { 1 }];
            // arms by direction: the robot's own segment lengths along the human's upper arm and
            // forearm, so hand and elbow targets agree with each other and with the robot's reach
            let arm = |sj: BodyJoint, ej: BodyJoint, wj: BodyJoint| -> Result<(Vector3<f64>, Vector3<f64>), RetargetError> {
                let (sh, el, wr) = (require(human, f, sj)?, require(human, f, ej)?, require(human, f, wj)?);
                let elbow = robot_shoulder(sj) + dims.upper_arm_m * (el - sh).try_normalize(1e-9).unwrap_or(-Vector3::z());
                let wrist = elbow + dims.forearm_m * (wr - el).try_normalize(1e-9).unwrap_or(-Vector3::z());
                Ok((elbow, wrist))
            };
            let swing_clearance_m = [feet[0].clearance_m[f], feet[1].clearance_m[f]];
            let mut tasks = FrameTasks { stage1: Vec::new(), stage2: Vec::new(), root_target: Isometry3::from_parts(Translation3::from(root_pos), root_rot), swing_clearance_m };
            let mut k = 0;
            for &(hj, l, kind, stage) in &resolved {
                let task = match kind {
                    CorrespondenceKind::Root => IkTask { link: l, point_in_link: Vector3::zeros(), target_in_world: root_pos, target_rotation: Some(root_rot), position_weight: cfg.root_weight, rotation_weight: cfg.root_rotation_weight },
                    CorrespondenceKind::Foot => {
                        let plan = &feet[foot_side(hj)];
                        let ((p, r), w) = (plan.target[f], plan.weight_share[f]);
                        IkTask { link: l, point_in_link: dims.sole_centre, target_in_world: p, target_rotation: Some(r), position_weight: w * cfg.foot_weight, rotation_weight: w * cfg.foot_rotation_weight }
                    }
                    CorrespondenceKind::Orientation => {
                        IkTask { link: l, point_in_link: Vector3::zeros(), target_in_world: Vector3::zeros(), target_rotation: Some(targets.torso_rotation[f]), position_weight: 0.0, rotation_weight: cfg.torso_rotation_weight }
                    }
                    CorrespondenceKind::Point => {
                        let target = match hj {
                            LeftElbow => arm(LeftShoulder, LeftElbow, LeftWrist)?.0,
                            LeftWrist => arm(LeftShoulder, LeftElbow, LeftWrist)?.1,
                            RightElbow => arm(RightShoulder, RightElbow, RightWrist)?.0,
                            RightWrist => arm(RightShoulder, RightElbow, RightWrist)?.1,
                            LeftShoulder | RightShoulder => robot_shoulder(hj),
                            LeftHip | RightHip | LeftKnee | RightKnee => scaled(require(human, f, hj)?) + leg_shift(f, hj),
                            _ => scaled(require(human, f, hj)?),
                        };
                        let w = if stage == 1 { cfg.hand_weight } else { cfg.joint_weight };
                        IkTask { link: l, point_in_link: Vector3::zeros(), target_in_world: target, target_rotation: None, position_weight: w, rotation_weight: 0.0 }
                    }
                };
                // fidelity is measured against the scaled human: a foot's own sole, not its plant
                if task.position_weight > 0.0 {
                    let human_target = if kind == CorrespondenceKind::Foot { human_soles[foot_side(hj)][f] } else { task.target_in_world };
                    if f == 0 {
                        measured.push(MeasuredPoint { link: task.link, point_in_link: task.point_in_link, human_target_in_world: Vec::with_capacity(n) });
                    }
                    measured[k].human_target_in_world.push(human_target);
                    k += 1;
                }
                if stage == 1 { tasks.stage1.push(task) } else { tasks.stage2.push(task) }
            }
            frames.push(tasks);
        }
        Ok(Self { frames, scale: s, arm_scale: dims.arm_m / human_arm, feet, human_pelvis, measured })
    }
}
