//! The smoothing phase: a zero-phase binomial filter over the solved trajectory, then the feet
//! put back on their plan.
//!
//! x̃_t = (x_{t−1} + 2·x_t + x_{t+1}) / 4 per pass (`smoothing_passes`), on the root position, the
//! root quaternion (hemisphere-aligned, renormalised) and every joint (a convex combination:
//! inside the limits and no faster than its neighbours). Each frame is then re-solved with its
//! root held and its posture at the smoothed joints, the feet tasks alone, so planted feet stay
//! exactly where the contact plan holds them, inside the frame's speed box about the previous
//! output frame; a result that overlaps a hull pair, or puts a swinging foot more than 1 mm
//! under its clearance, is solved again under the collision and floor constraints, and a frame
//! still violating one keeps its unsmoothed answer.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::robot_dims::RobotDims;
use super::task_plan::TaskPlan;
use super::{IkSolver, IkState, RetargetError, SelfCollisionModel};
use crate::config::RetargetSection;
use crate::robot::{RobotModel, RobotMotion};

/// How far any link may move in the feet's re-solve from the smoothed pose (m): the pairs
/// farther apart there are not queried.
const RESOLVE_REACH_M: f64 = 0.1;

/// How far below its clearance a swinging foot may end in a smoothed frame (m).
const SWING_TOLERANCE_M: f64 = 0.001;

/// Lifts the root so no sole point is under the floor (as the solve does; `poses` end at the
/// lifted state), then whether two hulls overlap or a swinging foot is more than
/// `SWING_TOLERANCE_M` under its clearance.
fn violates(model: &RobotModel, dims: &RobotDims, collision: &SelfCollisionModel, foot_links: &[(usize, f64)], st: &mut IkState, poses: &mut [nalgebra::Isometry3<f64>]) -> Result<bool, RetargetError> {
    model.forward_kinematics_into(&st.world_from_root, &st.q, poses)?;
    let lowest = dims.lowest_sole_z(poses, foot_links);
    if lowest < 0.0 {
        st.world_from_root.translation.vector += Vector3::new(0.0, 0.0, -lowest);
        model.forward_kinematics_into(&st.world_from_root, &st.q, poses)?;
    }
    // (the pairs whose bounding spheres are within clearance + band here: the others cannot
    // overlap at these poses)
    collision.prepare(poses, 0.0);
    let overlaps = collision.summary(poses, 0.001).deepest.is_some();
    collision.release();
    Ok(overlaps || collision.swing_shortfall(poses) > SWING_TOLERANCE_M)
}

/// One (x_{t−1} + 2x_t + x_{t+1})/4 pass; the ends keep their value.
fn binomial<T: Clone>(x: &[T], mix: impl Fn(&T, &T, &T) -> T) -> Vec<T> {
    (0..x.len()).map(|t| if t == 0 || t + 1 == x.len() { x[t].clone() } else { mix(&x[t - 1], &x[t], &x[t + 1]) }).collect()
}

/// The smoothed motion, and the frames that kept their unsmoothed answer.
#[allow(clippy::too_many_arguments)]
pub fn smooth(motion: &RobotMotion, plan: &TaskPlan, model: &RobotModel, dims: &RobotDims, collision: &SelfCollisionModel, foot_links: &[(usize, f64)], speeds: &[Option<Vec<f64>>], cfg: &RetargetSection) -> Result<(RobotMotion, Vec<usize>), RetargetError> {
    let n = motion.n_frames();
    if cfg.smoothing_passes == 0 || n < 3 {
        return Ok((motion.clone(), Vec::new()));
    }
    // ---- filter
    let mut root = motion.root_in_world.clone();
    let mut quats: Vec<Quaternion<f64>> = Vec::with_capacity(n);
    for r in &motion.world_from_root_rotation {
        let q = *r.quaternion();
        quats.push(match quats.last() { Some(p) if p.dot(&q) < 0.0 => -q, _ => q });
    }
    let mut q = motion.q.clone();
    for _ in 0..cfg.smoothing_passes {
        root = binomial(&root, |a, b, c| (a + 2.0 * b + c) / 4.0);
        quats = binomial(&quats, |a, b, c| (a + b * 2.0 + c) / 4.0);
        q = binomial(&q, |a, b, c| a.iter().zip(b).zip(c).map(|((a, b), c)| (a + 2.0 * b + c) / 4.0).collect());
    }
    // ---- feet back on the plan: joints only, posture at the smoothed joints
    let solver = IkSolver { max_iterations: cfg.iterations, posture_weight: cfg.posture_weight, min_relative_gain: cfg.min_relative_gain, fixed_root: true, ..IkSolver::default() };
    let is_foot = |link: usize| foot_links.iter().any(|(l, _)| *l == link);
    let mut out = motion.clone();
    let mut kept = Vec::new();
    let mut poses = vec![nalgebra::Isometry3::identity(); model.links.len()];
    for f in 0..n {
        let rotation = UnitQuaternion::from_quaternion(quats[f]);
        let mut st = IkState { world_from_root: nalgebra::Isometry3::from_parts(root[f].into(), rotation), q: q[f].clone() };
        let feet: Vec<_> = plan.frames[f].stage1.iter().filter(|t| is_foot(t.link)).cloned().collect();
        // the frame's speed box about the previous output frame, as in the solve
        let dt = 1.0 / motion.fps;
        let speed_box: Option<(Vec<f64>, Vec<f64>)> =
            speeds[f].as_ref().map(|v| out.q[f - 1].iter().zip(v).map(|(q, v)| (q - (1.0 - 1e-6) * v * dt, q + (1.0 - 1e-6) * v * dt)).unzip());
        let bounds = speed_box.as_ref().map(|(l, h)| (l.as_slice(), h.as_slice()));
        collision.set_swing_clearance(plan.frames[f].swing_clearance_m);
        // the feet alone first; a result that overlaps or sinks a swinging foot under its
        // clearance is solved again from the smoothed pose under the collision and floor
        // constraints (pairs within reach of it), and a frame still violating one keeps its
        // unsmoothed answer
        let smoothed = st.clone();
        solver.solve_within(model, &mut st, &feet, &q[f], None, bounds);
        if violates(model, dims, collision, foot_links, &mut st, &mut poses)? {
            st = smoothed;
            model.forward_kinematics_into(&st.world_from_root, &st.q, &mut poses)?;
            collision.prepare(&poses, RESOLVE_REACH_M);
            solver.solve_within(model, &mut st, &feet, &q[f], Some(collision), bounds);
            collision.release();
            if violates(model, dims, collision, foot_links, &mut st, &mut poses)? {
                kept.push(f);
                continue;
            }
        }
        out.root_in_world[f] = st.world_from_root.translation.vector;
        out.world_from_root_rotation[f] = st.world_from_root.rotation;
        out.q[f] = st.q;
    }
    Ok((out, kept))
}
