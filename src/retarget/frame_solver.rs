//! The per-frame solve: two IK stages on one frame's tasks, warm-started from the frames before.
//!
//! Phases of `FrameSolver::solve`: warm start (stage 1 one frame ahead of its own last answers
//! at constant velocity, the root at its last offset from its target) → stage 1 (root, torso,
//! feet, hands to convergence; under the self-collision and floor constraints when its answer
//! without them violates one) → stage 2 (joints only, under the constraints and the stage-1
//! hold; started at stage 1's answer plus last frame's stage-2 offset) → repair (a frame still
//! overlapping gets 4× the iterations) → figures (drift, active constraints) → floor lift (no
//! sole point under z = 0). Joint limits and the per-frame velocity box are hard throughout.

use nalgebra::{Isometry3, Point3};

use super::robot_dims::RobotDims;
use super::task_plan::FrameTasks;
use super::{CollisionSummary, HeldPoint, IkSolver, IkState, IkTask, RetargetError, SelfCollisionModel, Stage1Hold};
use crate::config::RetargetSection;
use crate::robot::RobotModel;

/// How far any link may move in one constrained stage-1 solve from the warm start (m): the
/// pairs whose bounding spheres are farther apart at the start are not queried.
const STAGE1_REACH_M: f64 = 0.2;
/// The same for stage 2, which starts at stage 1's answer (m).
const STAGE2_REACH_M: f64 = 0.1;

/// What one frame's solve did, for the stage's figures.
pub struct FrameOutcome {
    /// The robot state written out (the solve's answer lifted so no sole point is below z = 0).
    pub state: IkState,
    pub iterations: usize,
    pub stage1_constrained: bool,
    pub stage2_restarted: bool,
    pub repaired: bool,
    pub restarted: bool,
    pub summary: CollisionSummary,
    /// Growth of each stage-1 position task's error in stage 2 (link, m).
    pub drift_by_task: Vec<(usize, f64)>,
    pub floor_lift_m: f64,
}

/// The solvers, the collision model and what carries from one frame to the next.
pub struct FrameSolver<'a> {
    model: &'a RobotModel,
    dims: &'a RobotDims,
    cfg: &'a RetargetSection,
    collision: SelfCollisionModel,
    stage1: IkSolver,
    stage2: IkSolver,
    repair: IkSolver,
    /// The first frame starts from the standing pose, far from the human's: 10× the
    /// iterations in both stages, or the next frames would still be converging.
    stage1_first: IkSolver,
    stage2_first: IkSolver,
    q_stand: Vec<f64>,
    /// Each foot's link and the y sign of its sole points (the right sole mirrors the left).
    foot_links: Vec<(usize, f64)>,
    /// The last frame's final state; the last two frames' stage-1 answers (joints only for
    /// the older) and root target; stage 2's change to stage 1's joints in the last frame.
    last: Option<IkState>,
    stage1_last: Option<(IkState, Option<Vec<f64>>)>,
    last_root_target: Isometry3<f64>,
    stage2_offset: Option<Vec<f64>>,
    /// Whether the last constrained stage-1 answer had a constraint within tolerance of binding.
    stage1_bound: bool,
    poses: Vec<Isometry3<f64>>,
    /// Whether a swinging foot's clearance is a hard row (off for the first frame's settle
    /// passes, which start from the standing pose with both feet on the floor).
    swing_constraint: bool,
}

impl<'a> FrameSolver<'a> {
    pub fn new(model: &'a RobotModel, dims: &'a RobotDims, cfg: &'a RetargetSection, collision: SelfCollisionModel, q_stand: Vec<f64>, foot_links: Vec<(usize, f64)>) -> Self {
        // stage 2 (and its repairs) moves the joints only when it holds the root
        let stage2 = IkSolver { max_iterations: cfg.iterations, posture_weight: cfg.posture_weight, min_relative_gain: cfg.min_relative_gain, fixed_root: cfg.stage2_holds_root, ..IkSolver::default() };
        let repair = IkSolver { max_iterations: 4 * cfg.iterations, ..stage2.clone() };
        // stage 1 runs to convergence: stage 2 holds the root it places, so an early stop would
        // carry over (and a mirrored motion stopping one iteration apart would not mirror)
        let stage1 = IkSolver { max_iterations: cfg.stage1_iterations, min_relative_gain: cfg.stage1_min_relative_gain, fixed_root: false, ..stage2.clone() };
        let first = |s: &IkSolver| IkSolver { max_iterations: 10 * s.max_iterations, ..s.clone() };
        Self {
            model,
            dims,
            cfg,
            stage1_first: first(&stage1),
            stage2_first: first(&stage2),
            collision,
            stage1,
            stage2,
            repair,
            q_stand,
            foot_links,
            last: None,
            stage1_last: None,
            last_root_target: Isometry3::identity(),
            stage2_offset: None,
            stage1_bound: false,
            swing_constraint: true,
            poses: vec![Isometry3::identity(); model.links.len()],
        }
    }

    pub fn collision(&self) -> &SelfCollisionModel {
        &self.collision
    }

    /// Solves one frame. `speed_rad_s` bounds each joint's speed from the last frame (none on
    /// the first frame); `dt_s` is the frame time.
    pub fn solve(&mut self, tasks: &FrameTasks, speed_rad_s: Option<&[f64]>, dt_s: f64) -> Result<FrameOutcome, RetargetError> {
        self.collision.set_swing_clearance(if self.swing_constraint { tasks.swing_clearance_m } else { [0.0; 2] });
        let (model, cfg) = (self.model, self.cfg);
        let first = self.last.is_none();
        let posture_base = self.last.take().unwrap_or_else(|| IkState { world_from_root: tasks.root_target, q: self.q_stand.clone() });
        let mut st = self.warm_start(tasks, &posture_base);
        // posture: the previous frame, pulled a little toward the standing pose (smooth, and the
        // redundant joints such as the wrists stay near neutral)
        let posture: Vec<f64> = posture_base.q.iter().zip(&self.q_stand).map(|(q, q0)| q + cfg.posture_to_standing * (q0 - q)).collect();
        // joint speeds: a box of ±speed·dt about the previous frame (hard, like the limits)
        let velocity_box: Option<(Vec<f64>, Vec<f64>)> =
            speed_rad_s.map(|speed| posture_base.q.iter().zip(speed).map(|(q, v)| (q - (1.0 - 1e-6) * v * dt_s, q + (1.0 - 1e-6) * v * dt_s)).unzip());
        let bounds = velocity_box.as_ref().map(|(l, h)| (l.as_slice(), h.as_slice()));
        let (solve1, solve2) = if first { (self.stage1_first.clone(), self.stage2_first.clone()) } else { (self.stage1.clone(), self.stage2.clone()) };

        // ---- stage 1
        let (stage1_iterations, stage1_constrained) = self.stage1_solve(&solve1, &mut st, &tasks.stage1, &posture, bounds)?;
        // (`poses` are at stage 1's answer: both paths of stage1_solve end with its FK)
        let err1 = position_errors(&tasks.stage1, &self.poses);

        // ---- stage 2: the stage-1 tasks ×stage1_weight_in_stage2 and the stage-2 tasks, the
        // root held; every hull pair and floor link apart (over the pairs prepared at the
        // stage-1 answer), and no stage-1 position task's error growing by more than
        // `stage1_tolerance_m` (hard, beside the collision rows)
        let mut both: Vec<IkTask> = tasks
            .stage1
            .iter()
            .map(|t| IkTask { position_weight: t.position_weight * cfg.stage1_weight_in_stage2, rotation_weight: t.rotation_weight * cfg.stage1_weight_in_stage2, ..t.clone() })
            .collect();
        both.extend(tasks.stage2.iter().cloned());
        let held: Vec<HeldPoint> = tasks
            .stage1
            .iter()
            .zip(&err1)
            .filter(|(t, _)| t.position_weight > 0.0 && cfg.stage2_holds_stage1)
            .map(|(t, e)| HeldPoint { link: t.link, point_in_link: t.point_in_link, centre_in_world: t.target_in_world, radius_m: e + cfg.stage1_tolerance_m - solve2.violation_tolerance_m })
            .collect();
        let stage1_answer = st.clone();
        let hold = Stage1Hold::new(Some(&self.collision), held);
        let (mut iterations, stage2_restarted) = self.stage2_solve(&solve2, &mut st, &both, &posture, &hold, bounds, &stage1_answer);

        // ---- repair: the final check covers every pair (the prepared ones, unless some link
        // has moved far enough for a pair left out to count)
        model.forward_kinematics_into(&st.world_from_root, &st.q, &mut self.poses)?;
        if !self.collision.prepared_covers(&self.poses, 0.001) {
            self.collision.release();
        }
        let mut summary = self.collision.summary(&self.poses, 0.001);
        self.collision.release();
        let (mut repaired, mut restarted) = (false, false);
        if summary.deepest.is_some() {
            // two hulls (or a hull and the floor) still overlap when the iterations ran out: keep
            // iterating, over every pair, with 4× the iterations (a pair inside its clearance but
            // still apart is left as it is: the clearance is a buffer, not contact)
            iterations += self.repair.solve_within(model, &mut st, &both, &posture, Some(&hold), bounds).iterations;
            repaired = true;
            model.forward_kinematics_into(&st.world_from_root, &st.q, &mut self.poses)?;
            summary = self.collision.summary(&self.poses, 0.001);
            if summary.deepest.is_some() {
                // still overlapping (the warm start can jump a hand into the hip, and pushing it
                // out fights its target): solve again from the previous frame's joints, which
                // were apart (self-collision does not depend on the root), and keep that if it
                // overlaps less
                let mut again = IkState { world_from_root: st.world_from_root, q: posture_base.q.clone() };
                iterations += self.repair.solve_within(model, &mut again, &both, &posture, Some(&hold), bounds).iterations;
                model.forward_kinematics_into(&again.world_from_root, &again.q, &mut self.poses)?;
                let second = self.collision.summary(&self.poses, 0.001);
                let depth = |s: &CollisionSummary| s.deepest.as_ref().map_or(0.0, |d| -d.gap_m);
                if depth(&second) < depth(&summary) {
                    st = again;
                    summary = second;
                    restarted = true;
                }
            }
        }

        // ---- figures: stage 2's drift of each stage-1 position task (FK at the final state
        // into `poses`, which the floor lift reads)
        model.forward_kinematics_into(&st.world_from_root, &st.q, &mut self.poses)?;
        let err2 = position_errors(&tasks.stage1, &self.poses);
        let drift_by_task = tasks.stage1.iter().zip(&err1).zip(&err2).filter(|((t, _), _)| t.position_weight > 0.0).map(|((t, a), b)| (t.link, b - a)).collect();

        // ---- floor lift: every sole point at or above the floor
        let lowest = self.dims.lowest_sole_z(&self.poses, &self.foot_links);
        let mut out = st.clone();
        if lowest < 0.0 {
            out.world_from_root.translation.vector.z -= lowest;
        }
        self.stage2_offset = Some(st.q.iter().zip(&stage1_answer.q).map(|(q2, q1)| q2 - q1).collect());
        self.stage1_last = Some((stage1_answer, self.stage1_last.take().map(|(last, _)| last.q)));
        self.last = Some(st);
        Ok(FrameOutcome { state: out, iterations: stage1_iterations + iterations, stage1_constrained, stage2_restarted, repaired, restarted, summary, drift_by_task, floor_lift_m: (-lowest).max(0.0) })
    }

    /// Turns the swinging feet's hard clearance on or off for the next solves.
    pub fn set_swing_constraint(&mut self, on: bool) {
        self.swing_constraint = on;
    }

    /// Stage 1's start: one frame ahead of its own last answers at constant velocity (they
    /// differ from stage 2's, which also has knee and elbow targets, and starting from those
    /// made both stages walk the same ~0.1 rad back and forth every frame), the root keeping its
    /// last offset from its target; the first frame starts from the standing pose.
    fn warm_start(&mut self, tasks: &FrameTasks, posture_base: &IkState) -> IkState {
        let st = match &self.stage1_last {
            Some((last, before)) => {
                let lo_hi = self.model.joints.iter().map(|j| (j.limits.lower_rad, j.limits.upper_rad));
                let q = last.q.iter().zip(before.as_ref().unwrap_or(&last.q)).zip(lo_hi).map(|((a, b), (lo, hi))| (2.0 * a - b).clamp(lo, hi)).collect();
                let target_from_root = self.last_root_target.inverse() * last.world_from_root;
                IkState { world_from_root: tasks.root_target * target_from_root, q }
            }
            None => posture_base.clone(),
        };
        self.last_root_target = tasks.root_target;
        st
    }

    /// Stage 1 must itself be collision-free, or stage 2 (which keeps the constraints) would
    /// push the hands and feet off it. Most frames' unconstrained answer is; a frame whose answer
    /// violates any constraint is solved again from the warm start under the constraints (any:
    /// at a threshold the two answers would differ by the threshold's worth, and a mirrored
    /// motion crossing it on the other side would not mirror), and while the constrained answers
    /// keep a constraint near binding the next frames go to the constrained solve directly (an
    /// unconstrained answer whose constraints all stay slack is the constrained one). Returns
    /// the iterations and whether the constraints were on; `poses` end at the answer.
    fn stage1_solve(&mut self, solver: &IkSolver, st: &mut IkState, tasks: &[IkTask], posture: &[f64], bounds: Option<(&[f64], &[f64])>) -> Result<(usize, bool), RetargetError> {
        let (model, cfg) = (self.model, self.cfg);
        let start = st.clone();
        let mut iterations = 0;
        let mut constrained = cfg.stage1_avoids_collision && self.stage1_bound;
        if !constrained {
            iterations += solver.solve_within(model, st, tasks, posture, None, bounds).iterations;
            model.forward_kinematics_into(&st.world_from_root, &st.q, &mut self.poses)?;
            self.collision.prepare(&self.poses, STAGE2_REACH_M);
            constrained = cfg.stage1_avoids_collision && self.collision.worst_violation(&self.poses, 0.0) > 0.0;
        }
        self.stage1_bound = false;
        if constrained {
            *st = start;
            model.forward_kinematics_into(&st.world_from_root, &st.q, &mut self.poses)?;
            self.collision.prepare(&self.poses, STAGE1_REACH_M);
            iterations += solver.solve_within(model, st, tasks, posture, Some(&self.collision), bounds).iterations;
            model.forward_kinematics_into(&st.world_from_root, &st.q, &mut self.poses)?;
            // judged on the pairs the solve kept (all of them if some link went beyond their
            // reach), whose last linearisation's gap bounds skip most
            if !self.collision.prepared_covers(&self.poses, cfg.stage1_tolerance_m) {
                self.collision.release();
            }
            self.stage1_bound = self.collision.worst_violation(&self.poses, cfg.stage1_tolerance_m) > -cfg.stage1_tolerance_m;
            self.collision.prepare(&self.poses, STAGE2_REACH_M);
        }
        Ok((iterations, constrained))
    }

    /// Stage 2 from stage 1's answer plus the offset stage 2 added to it last frame (the solver
    /// clamps it into the limits and the velocity box); a start too far outside the holds or the
    /// collision constraints for the iterations to get back inside is solved again from stage
    /// 1's answer, which keeps them (the better of the two kept). Returns the iterations and
    /// whether it restarted.
    #[allow(clippy::too_many_arguments)]
    fn stage2_solve(&self, solver: &IkSolver, st: &mut IkState, tasks: &[IkTask], posture: &[f64], hold: &Stage1Hold, bounds: Option<(&[f64], &[f64])>, stage1_answer: &IkState) -> (usize, bool) {
        let model = self.model;
        if let Some(offset) = &self.stage2_offset {
            for (q, d) in st.q.iter_mut().zip(offset) {
                *q += d;
            }
        }
        let mut o2 = solver.solve_within(model, st, tasks, posture, Some(hold), bounds);
        let mut restarted = false;
        if self.stage2_offset.is_some() && o2.violation_m > solver.violation_tolerance_m {
            restarted = true;
            let mut again = stage1_answer.clone();
            let o = solver.solve_within(model, &mut again, tasks, posture, Some(hold), bounds);
            let iterations = o2.iterations + o.iterations;
            if (o.violation_m, o.cost) < (o2.violation_m, o2.cost) {
                *st = again;
                o2 = o;
            }
            o2.iterations = iterations;
        }
        (o2.iterations, restarted)
    }
}

/// Position error of each task at link poses already computed (m; 0 for a task without a
/// position weight).
fn position_errors(tasks: &[IkTask], poses: &[Isometry3<f64>]) -> Vec<f64> {
    tasks
        .iter()
        .map(|t| if t.position_weight > 0.0 { (poses[t.link] * Point3::from(t.point_in_link) - Point3::from(t.target_in_world)).norm() } else { 0.0 })
        .collect()
}
