//! The retargeting stage: `run(human, robot, &RetargetSection) -> RetargetOutput`, in phases:
//! targets (`TaskPlan`: scaling, the contact plan, every frame's tasks) → the per-frame solve
//! (`FrameSolver`, two IK stages per frame inside the joint limits, the velocity box and the
//! self-collision and floor constraints) → smoothing (`motion_smoother.rs`) → figures (the
//! solver's counts, joint speeds, and fidelity to the human). docs/retargeting.md has the design.

use std::time::Instant;

use std::collections::BTreeMap;

use nalgebra::Vector3;
use serde::Serialize;

use super::fidelity::{self, Fidelity, FidelityInput};
use super::frame_solver::FrameSolver;
use super::motion_smoother;
use super::human_targets::{HumanTargets, require};
use super::robot_dims::RobotDims;
use super::task_plan::TaskPlan;
use super::{RetargetError, SelfCollisionModel};
use crate::body::{BodyJoint, HumanMotion};
use crate::config::RetargetSection;
use crate::robot::{CollisionMeshes, RobotConfig, RobotModel, RobotMotion};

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
    /// them where the human segment such a joint turns (`joint_segments`) does not turn that fast
    /// (in the world or relative to its parent) within ±(1 + smoothing passes) frames (not
    /// demanded by the human).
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
    /// Frames that kept their unsmoothed answer: smoothed, they overlapped a hull pair
    /// (`motion_smoother.rs`).
    pub smoothing_kept_frames: Vec<usize>,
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
    /// Of the loop: the first frame (started from the standing pose with 10× the iterations, and
    /// settled `first_frame_settle_passes` times); the rest run at (frames − 1) / (loop − this).
    pub first_frame_s: f64,
    /// The human's own foot sliding (mm/frame at the robot's scale): horizontal motion of the lower
    /// sole joint (heel or toe) between consecutive contact frames, the yardstick for the robot's.
    pub human_foot_sliding_mm_per_frame: crate::validate::MeanP95,
    /// How closely the motion follows the scaled human (`fidelity.rs`, docs/metrics.md).
    pub fidelity: Fidelity,
}

pub struct RetargetOutput {
    pub motion: RobotMotion,
    pub stats: RetargetStats,
    /// Per frame, whether the human's left and right foot were in contact (what the plan planted).
    pub human_contact: [Vec<bool>; 2],
}

pub fn run(human: &HumanMotion, robot: &RobotConfig, model: &RobotModel, cfg: &RetargetSection) -> Result<RetargetOutput, RetargetError> {
    run_with_contacts(human, None, robot, model, cfg)
}

/// `run` with the human's foot contacts given (per frame, left and right probability: the
/// world stage's soft contacts) instead of detected.
pub fn run_with_contacts(human: &HumanMotion, contacts: Option<&[[f64; 2]]>, robot: &RobotConfig, model: &RobotModel, cfg: &RetargetSection) -> Result<RetargetOutput, RetargetError> {
    let t0 = Instant::now();
    human.check_finite().map_err(|e| RetargetError::Input { reason: e.to_string() })?;
    // ---- targets: human frames and contacts, the robot's geometry, the contact plan, every
    // frame's tasks
    let targets = HumanTargets::build_with_contacts(human, cfg, contacts)?;
    // the IK's joint ranges: the model's limits, narrowed where robot.toml says so
    let model = &model.with_ranges(&robot.retarget.joint_range_rad)?;
    let meshes = CollisionMeshes::load(robot)?;
    let dims = RobotDims::measure(model, robot, &meshes)?;
    let plan = TaskPlan::build(human, &targets, &dims, robot, model, cfg)?;
    let human_fast = human_fast_frames(human, &targets, cfg)?;
    // ---- the per-frame solve
    // [left, right], the plan's side order
    let mut feet_by_side: Vec<&crate::robot::FootConfig> = robot.feet.iter().collect();
    feet_by_side.sort_by_key(|f| !f.side.starts_with('l'));
    let foot_bodies: Vec<String> = feet_by_side.iter().map(|f| f.body.clone()).collect();
    let collision = SelfCollisionModel::build(model, &meshes, &foot_bodies, cfg.capsules_per_link, cfg.collision_margin_m, cfg.collision_band_m, cfg.tolerated_overlap_m, cfg.avoid_self_collision)?;
    let foot_links: Vec<(usize, f64)> = robot
        .feet
        .iter()
        .map(|foot| Ok((model.link_id(&foot.body)?, if foot.side == robot.feet[0].side { 1.0 } else { -1.0 })))
        .collect::<Result<_, RetargetError>>()?;
    let mut solver = FrameSolver::new(model, &dims, cfg, collision, robot.standing_q()?, foot_links.clone());
    let segments = joint_segments(robot, model)?;
    let setup_s = t0.elapsed().as_secs_f64();
    let t_loop = Instant::now();
    let speeds = speed_boxes(model, &human_fast, &segments, cfg);
    let (solved, mut loop_figures) = solve_frames(&mut solver, &plan, &speeds, human.fps, model, cfg)?;
    // ---- smoothing, the feet put back on their plan
    let (motion, kept) = motion_smoother::smooth(&solved, &plan, model, &dims, solver.collision(), &foot_links, &speeds, cfg)?;
    loop_figures.smoothing_kept_frames = kept;
    let per_frame_loop_s = t_loop.elapsed().as_secs_f64();
    // ---- figures
    let pairs = solver.collision().pair_count();
    let stats = figures(human, &targets, &plan, &motion, model, cfg, (&human_fast, &segments), loop_figures, pairs, (t0, setup_s, per_frame_loop_s))?;
    let human_contact = [0, 1].map(|i| targets.feet[i].in_contact.clone());
    Ok(RetargetOutput { motion, stats, human_contact })
}

/// The human joints whose robot correspondences end the four limbs (left leg, right leg, left
/// arm, right arm), and each limb's segments in `CHAINS`.
const LIMB_ENDS: [(BodyJoint, [usize; 3]); 4] = [
    (BodyJoint::LeftAnkle, [0, 2, 4]),
    (BodyJoint::RightAnkle, [1, 3, 5]),
    (BodyJoint::LeftWrist, [6, 8, 8]),
    (BodyJoint::RightWrist, [7, 9, 9]),
];

/// The human limb segments whose speed is judged (`human_fast_frames`): start, end, parent
/// segment (its angle to it is the segment's own turn), whether it hangs from the torso.
const CHAINS: [(BodyJoint, BodyJoint, Option<(BodyJoint, BodyJoint)>, bool); 10] = {
    use BodyJoint::*;
    [
        (LeftHip, LeftKnee, None, false), (RightHip, RightKnee, None, false),
        (LeftKnee, LeftAnkle, Some((LeftHip, LeftKnee)), false), (RightKnee, RightAnkle, Some((RightHip, RightKnee)), false),
        (LeftAnkle, LeftToe, Some((LeftKnee, LeftAnkle)), false), (RightAnkle, RightToe, Some((RightKnee, RightAnkle)), false),
        (LeftShoulder, LeftElbow, None, true), (RightShoulder, RightElbow, None, true),
        (LeftElbow, LeftWrist, Some((LeftShoulder, LeftElbow)), true), (RightElbow, RightWrist, Some((RightShoulder, RightElbow)), true),
    ]
};

/// Segments whose speed demand is judged apart: the ten `CHAINS` and the trunk.
const SEGMENTS: usize = 11;
const TRUNK: usize = 10;

/// Per robot joint, the human segment it turns (an index into `human_fast_frames`' flags): on
/// the path to a limb's end link (the robot config's correspondence of a `LIMB_ENDS` joint), the
/// limb segment whose start joint's correspondence link stands nearest the joint in the standing
/// pose (a hip joint the thigh, the knee the shank, an ankle joint the foot, a wrist joint the
/// forearm); a joint above both arms (the waist) the trunk, whose demand is the torso's turn on
/// the pelvis; `None` (any segment) for a joint on no limb's path (none on the G1).
fn joint_segments(robot: &RobotConfig, model: &RobotModel) -> Result<Vec<Option<usize>>, RetargetError> {
    let standing = model.forward_kinematics(&nalgebra::Isometry3::identity(), &robot.standing_q()?)?;
    let link_of = |j: BodyJoint| -> Result<Option<usize>, RetargetError> {
        robot.retarget.correspondences.iter().find(|c| c.human == j.name()).map(|c| model.link_id(&c.link)).transpose().map_err(Into::into)
    };
    let mut limbs = vec![[false; 4]; model.joints.len()];
    for (limb, (end, _)) in LIMB_ENDS.iter().enumerate() {
        let mut link = link_of(*end)?;
        while let Some(l) = link {
            if let Some(j) = model.links[l].joint {
                limbs[j][limb] = true;
            }
            link = model.links[l].parent;
        }
    }
    let mut out = Vec::with_capacity(model.joints.len());
    for (j, on) in limbs.iter().enumerate() {
        if on[2] && on[3] {
            out.push(Some(TRUNK));
            continue;
        }
        let Some(limb) = on.iter().position(|x| *x) else {
            out.push(None);
            continue;
        };
        let at = standing[model.joints[j].link].translation.vector;
        let mut best: Option<(f64, usize)> = None;
        for &c in &LIMB_ENDS[limb].1 {
            if let Some(l) = link_of(CHAINS[c].0)? {
                let d = (standing[l].translation.vector - at).norm();
                if best.is_none_or(|b| d < b.0) {
                    best = Some((d, c));
                }
            }
        }
        out.push(best.map(|(_, c)| c));
    }
    Ok(out)
}

/// Whether the human `segment` (any, for `None`) turns faster than the speed cap within
/// ±(1 + smoothing passes) frames of frame `f` (each smoothing pass mixes a frame's joint step
/// with its neighbours').
fn demanded_at(human_fast: &[[bool; SEGMENTS]], f: usize, segment: Option<usize>, cfg: &RetargetSection) -> bool {
    let reach = 1 + cfg.smoothing_passes;
    (f.saturating_sub(reach)..=(f + reach).min(human_fast.len() - 1)).any(|k| match segment {
        Some(s) => human_fast[k][s],
        None => human_fast[k].iter().any(|x| *x),
    })
}

/// Each frame's joint speed box (rad/s; none on the first frame): the URDF velocity limits, and
/// under the speed cap for each joint whose segment the human does not turn faster (an arm's
/// whip or a foot's flick does not free a hip to snap: the reconstructed spinning kick's kicking
/// hip flipped 1.07 rad in one frame while the human's thigh turned 0.12, free because a wrist
/// was fast).
fn speed_boxes(model: &RobotModel, human_fast: &[[bool; SEGMENTS]], segments: &[Option<usize>], cfg: &RetargetSection) -> Vec<Option<Vec<f64>>> {
    let limits: Vec<f64> = model.joints.iter().map(|j| j.limits.velocity_rad_per_s).collect();
    (0..human_fast.len())
        .map(|f| {
            (f > 0).then(|| limits.iter().zip(segments).map(|(&v, &seg)| if cfg.cap_joint_speed && !demanded_at(human_fast, f, seg, cfg) { v.min(cfg.joint_speed_cap_rad_s) } else { v }).collect())
        })
        .collect()
}

/// What the per-frame loop gathers for the figures.
#[derive(Default)]
struct LoopFigures {
    drift_max_m: f64,
    drift_by_task: BTreeMap<String, f64>,
    drift_frames: usize,
    iterations: usize,
    max_lift_m: f64,
    proxy_collision_frames: Vec<usize>,
    closest: Option<super::ProxyGap>,
    active_constraints: BTreeMap<String, usize>,
    repaired_frames: Vec<usize>,
    restarted_frames: Vec<usize>,
    stage1_constrained_frames: Vec<usize>,
    stage2_restarted_frames: Vec<usize>,
    smoothing_kept_frames: Vec<usize>,
    first_frame_s: f64,
}

/// Every frame in order: the solve within its speed box, and what it did.
fn solve_frames(solver: &mut FrameSolver, plan: &TaskPlan, speeds: &[Option<Vec<f64>>], fps: f64, model: &RobotModel, cfg: &RetargetSection) -> Result<(RobotMotion, LoopFigures), RetargetError> {
    let n = plan.frames.len();
    let mut motion = RobotMotion { fps, root_in_world: Vec::with_capacity(n), world_from_root_rotation: Vec::with_capacity(n), q: Vec::with_capacity(n) };
    let mut fig = LoopFigures::default();
    // the first frame is solved again from its own answer, as if the clip began with the human
    // holding it: its posture term then pulls toward itself, not the standing pose, and the
    // next frames carry no start-up transient
    let t_first = Instant::now();
    // (without the swing feet's hard clearance: the standing start has both feet on the floor,
    // and frame 0 is solved with it below, from the settled answer)
    solver.set_swing_constraint(false);
    for _ in 0..cfg.first_frame_settle_passes {
        solver.solve(&plan.frames[0], None, 1.0 / fps)?;
    }
    solver.set_swing_constraint(true);
    for (f, tasks) in plan.frames.iter().enumerate() {
        let o = solver.solve(tasks, speeds[f].as_deref(), 1.0 / fps)?;
        for (a, b) in &o.summary.active {
            *fig.active_constraints.entry(format!("{a} / {b}")).or_insert(0) += 1;
        }
        if let Some(c) = o.summary.deepest {
            fig.proxy_collision_frames.push(f);
            if fig.closest.as_ref().is_none_or(|b: &super::ProxyGap| c.gap_m < b.gap_m) {
                fig.closest = Some(c);
            }
        }
        let mut drift = 0.0f64;
        for (link, d) in o.drift_by_task {
            let worst = fig.drift_by_task.entry(model.links[link].name.clone()).or_insert(0.0f64);
            *worst = worst.max(d);
            drift = drift.max(d);
        }
        fig.drift_max_m = fig.drift_max_m.max(drift);
        fig.drift_frames += usize::from(drift > cfg.stage1_tolerance_m);
        fig.iterations += o.iterations;
        fig.max_lift_m = fig.max_lift_m.max(o.floor_lift_m);
        for (flag, list) in [(o.stage1_constrained, &mut fig.stage1_constrained_frames), (o.stage2_restarted, &mut fig.stage2_restarted_frames), (o.repaired, &mut fig.repaired_frames), (o.restarted, &mut fig.restarted_frames)] {
            if flag {
                list.push(f);
            }
        }
        motion.root_in_world.push(o.state.world_from_root.translation.vector);
        motion.world_from_root_rotation.push(o.state.world_from_root.rotation);
        motion.q.push(o.state.q);
        if f == 0 {
            fig.first_frame_s = t_first.elapsed().as_secs_f64();
        }
    }
    Ok((motion, fig))
}

/// The stage's own figures: joint speeds against the limits and the cap, the human's sliding,
/// fidelity to the human, and what the loop gathered.
#[allow(clippy::too_many_arguments)]
fn figures(human: &HumanMotion, targets: &HumanTargets, plan: &TaskPlan, motion: &RobotMotion, model: &RobotModel, cfg: &RetargetSection, (human_fast, segments): (&[[bool; SEGMENTS]], &[Option<usize>]), fig: LoopFigures, pairs: usize, (t0, setup_s, per_frame_loop_s): (Instant, f64, f64)) -> Result<RetargetStats, RetargetError> {
    use BodyJoint::*;
    let n = motion.n_frames();
    let s = plan.scale;
    // one pass over the joint speeds: URDF velocity limits and the cap
    let mut over_cap_frames = Vec::new();
    let mut over_cap_not_demanded = Vec::new();
    let mut velocity_limit_frames = Vec::new();
    for f in 1..n {
        let speeds: Vec<f64> = (0..model.joints.len()).map(|j| (motion.q[f][j] - motion.q[f - 1][j]).abs() * human.fps).collect();
        if speeds.iter().zip(&model.joints).any(|(v, joint)| *v > joint.limits.velocity_rad_per_s) {
            velocity_limit_frames.push(f);
        }
        let over: Vec<usize> = (0..speeds.len()).filter(|&j| speeds[j] > cfg.joint_speed_cap_rad_s).collect();
        if !over.is_empty() {
            over_cap_frames.push(f);
            if over.iter().any(|&j| !demanded_at(human_fast, f, segments[j], cfg)) {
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
    let root_targets: Vec<nalgebra::Isometry3<f64>> = plan.frames.iter().map(|t| t.root_target).collect();
    let fidelity = fidelity::measure(&FidelityInput { human, robot: motion, model, scale: s, human_pelvis: &plan.human_pelvis, root_target: &root_targets, points: &plan.measured })?;
    Ok(RetargetStats {
        frames: n,
        scale: s,
        arm_scale: plan.arm_scale,
        human_floor_z_m: targets.floor_z,
        contact_frames: [0, 1].map(|i| targets.feet[i].in_contact.iter().filter(|c| **c).count()),
        pivot_contacts: (0..2).flat_map(|i| plan.feet[i].pivots.iter().map(move |(f, t)| (if i == 0 { "left" } else { "right" }.to_string(), *f, *t))).collect(),
        stage1_drift_max_m: fig.drift_max_m,
        stage1_drift_frames: fig.drift_frames,
        stage1_drift_max_by_task_m: fig.drift_by_task,
        velocity_limit_frames,
        speed_cap_frames: over_cap_frames,
        speed_cap_frames_not_demanded: over_cap_not_demanded,
        human_fast_frames: human_fast.iter().filter(|x| x.iter().any(|y| *y)).count(),
        mean_iterations: fig.iterations as f64 / n as f64,
        collision_pairs_checked: pairs,
        repaired_frames: fig.repaired_frames,
        restarted_frames: fig.restarted_frames,
        stage1_constrained_frames: fig.stage1_constrained_frames,
        stage2_restarted_frames: fig.stage2_restarted_frames,
        smoothing_kept_frames: fig.smoothing_kept_frames,
        proxy_collision_frames: fig.proxy_collision_frames,
        deepest_proxy_collision: fig.closest,
        active_collision_constraints: fig.active_constraints,
        max_floor_lift_m: fig.max_lift_m,
        solve_s: t0.elapsed().as_secs_f64(),
        setup_s,
        per_frame_loop_s,
        first_frame_s: fig.first_frame_s,
        human_foot_sliding_mm_per_frame: human_sliding,
        fidelity,
    })
}

/// Frames where a human limb segment (thigh, shank, foot, upper arm, forearm) turns faster
/// than the cap either in the world (a pelvis spinning over a planted foot: the robot's planted
/// foot cannot pivot, so its hip turns at that rate) or relative to its parent (the pelvis or
/// torso frame for thighs and upper arms, the angle to the parent segment for the rest: a knee
/// can bend at 12 rad/s while neither thigh nor shank turns at more than 6 in the world). A
/// robot joint faster than the cap is "demanded" within ±(1 + smoothing passes) frames of one
/// on the segment the joint turns (`joint_segments`); the trunk is fast where the torso turns on the
/// pelvis faster than the cap. Per frame, per segment of `CHAINS`, then the trunk.
fn human_fast_frames(human: &HumanMotion, targets: &HumanTargets, cfg: &RetargetSection) -> Result<Vec<[bool; SEGMENTS]>, RetargetError> {
    let n = human.n_frames;
    let mut human_fast = vec![[false; SEGMENTS]; n];
    for f in 1..n {
        for (chain, &(a, b, parent, upper)) in CHAINS.iter().enumerate() {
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
                human_fast[f][chain] = true;
            }
        }
        // the trunk: the torso frame's turn in the pelvis frame
        let twist = |k: usize| targets.pelvis_rotation[k].inverse() * targets.torso_rotation[k];
        if twist(f).angle_to(&twist(f - 1)) * human.fps > cfg.joint_speed_cap_rad_s {
            human_fast[f][TRUNK] = true;
        }
    }
    Ok(human_fast)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn g1() -> (RobotConfig, RobotModel) {
        let paths = crate::project::ProjectPaths::discover().expect("project root");
        let config = RobotConfig::load_named(&paths.robots_dir(), "unitree_g1").expect("G1 config loads");
        let model = RobotModel::load(&config).expect("G1 URDF loads (run `bash scripts/setup` first)");
        (config, model)
    }

    #[test]
    fn each_g1_joint_answers_to_the_human_segment_it_turns() {
        let (config, model) = g1();
        let segments = joint_segments(&config, &model).unwrap();
        let chain = |start: BodyJoint| CHAINS.iter().position(|c| c.0 == start).unwrap();
        for (j, joint) in model.joints.iter().enumerate() {
            let name = joint.name.as_str();
            let side = if name.starts_with("left_") { "Left" } else { "Right" };
            let part = name.trim_start_matches("left_").trim_start_matches("right_");
            let expected = match part.split('_').next().unwrap() {
                // the G1's shoulder yaw sits halfway down the upper arm, nearer the elbow: it
                // twists the upper arm, which swings the bent forearm
                "shoulder" if part.starts_with("shoulder_yaw") => Some("Elbow"),
                "hip" => Some("Hip"),
                "knee" => Some("Knee"),
                "ankle" => Some("Ankle"),
                "shoulder" => Some("Shoulder"),
                "elbow" | "wrist" => Some("Elbow"),
                "waist" => None,
                other => panic!("unexpected joint {other}"),
            };
            let want = match expected {
                Some(start) => chain(*BodyJoint::ALL.iter().find(|b| format!("{b:?}") == format!("{side}{start}")).unwrap()),
                None => TRUNK,
            };
            assert_eq!(segments[j], Some(want), "{name}");
        }
    }

    #[test]
    fn a_fast_arm_does_not_lift_the_speed_cap_off_the_legs() {
        let (config, model) = g1();
        let cfg = RetargetSection::default();
        let segments = joint_segments(&config, &model).unwrap();
        // 10 frames; the left forearm turns faster than the cap in frame 5
        let mut fast = vec![[false; SEGMENTS]; 10];
        fast[5][CHAINS.iter().position(|c| c.0 == BodyJoint::LeftElbow).unwrap()] = true;
        let boxes = speed_boxes(&model, &fast, &segments, &cfg);
        let speed = |f: usize, name: &str| boxes[f].as_ref().unwrap()[model.joints.iter().position(|j| j.name == name).unwrap()];
        let cap = cfg.joint_speed_cap_rad_s;
        for name in ["left_hip_pitch_joint", "right_knee_joint", "waist_yaw_joint", "right_elbow_joint", "left_shoulder_pitch_joint"] {
            assert!((speed(5, name) - cap).abs() < 1e-12, "{name} freed by the left forearm");
        }
        for name in ["left_elbow_joint", "left_wrist_roll_joint"] {
            assert!(speed(5, name) > cap, "{name} capped though its forearm is fast");
        }
        // a frame far from the fast one caps the forearm too
        assert!((speed(9, "left_elbow_joint") - cap).abs() < 1e-12);
    }
}
