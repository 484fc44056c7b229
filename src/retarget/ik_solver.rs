//! Whole-body IK on mimic's own kinematics: pose tasks on points of links, hard joint box limits.
//!
//! Each iteration solves the damped, weighted least-squares step
//!   (JᵀWJ + λ²I + w_p·P) Δ = JᵀW e + w_p·P (q_posture − q)
//! (factored on the tree of the step columns, `tree_cholesky.rs`: a task's Jacobian is non-zero
//! only on its link's ancestors),
//! with J the stacked task Jacobians (rows: point linear velocity, link angular velocity, world),
//! e the task errors (target − current position; rotation vector of R_target·Rᵀ), W the task
//! weights and P selecting the joint columns (posture regularisation). Joints at a limit whose
//! step points outward are frozen and the step re-solved (an active set), then the step is
//! clamped into the box, so limits are never violated. The root is updated on SE(3): translation
//! += Δ_lin, rotation = exp(Δ_ang)·R.
//!
//! Optional inequality constraints (self-collision, floor), linearised at each iterate as
//! a_i·Δ ≥ b_i, make each step the QP  min ½ΔᵀHΔ − gᵀΔ  s.t. a_i·Δ ≥ b_i  (H, g the system
//! above), solved through its dual: Δ = Δ₀ + Σ λ_i H⁻¹a_i with λ ≥ 0 minimising
//! ½λᵀ(A H⁻¹ Aᵀ)λ − λᵀ(b − AΔ₀), by the Lawson–Hanson active set (`constrained_step`).
//! Steps are then accepted on the merit cost + ρ·max(0, Σ max(0, violation_i) − tol) (an exact
//! l1 penalty, blind to the total violation that counts as satisfied).
//! The rows are linearised once and kept while the task iterations converge; the exact
//! violation is then measured and the rows re-linearised where it is still off
//! (`solve_constrained`). A step whose predicted gain 2gᵀΔ − ΔᵀHΔ (the model's decrease of
//! the cost) is below `min_relative_gain` of the cost, with the constraints kept, is not taken:
//! the solve has converged.

use std::cell::RefCell;

use nalgebra::{DMatrix, DVector, Isometry3, UnitQuaternion, Vector3};

use super::tree_cholesky::TreeCholesky;
use crate::robot::{LinkId, RobotModel};

/// One pose task: a point on a link should reach a world position (and the link a world rotation).
#[derive(Debug, Clone)]
pub struct IkTask {
    pub link: LinkId,
    pub point_in_link: Vector3<f64>,
    pub target_in_world: Vector3<f64>,
    pub target_rotation: Option<UnitQuaternion<f64>>,
    /// Weight of the position rows (1/m²) and of the rotation rows (1/rad²).
    pub position_weight: f64,
    pub rotation_weight: f64,
}

/// The robot's configuration the solver works on.
#[derive(Debug, Clone, PartialEq)]
pub struct IkState {
    pub world_from_root: Isometry3<f64>,
    pub q: Vec<f64>,
}

/// A linearised inequality on the solver's step Δ (root linear, root angular, joints): a·Δ ≥ b.
#[derive(Debug, Clone)]
pub struct StepConstraint {
    pub a: DVector<f64>,
    pub b: f64,
}

/// Inequality constraints the solver keeps: linearised at each iterate (from the link poses of
/// that iterate), and their total violation (m) for the line search's merit.
pub trait StepConstraints {
    fn linearise(&self, model: &RobotModel, state: &IkState, poses: &[Isometry3<f64>], out: &mut Vec<StepConstraint>);
    fn violation(&self, poses: &[Isometry3<f64>]) -> f64;
    /// The total violation at a state `moved` (step coordinates) from the last linearisation,
    /// judging constraints that have moved little since by their rows and the rest exactly.
    fn violation_near(&self, poses: &[Isometry3<f64>], moved: &DVector<f64>) -> f64;
    /// Whether the last linearisation no longer stands for these poses.
    fn stale(&self, poses: &[Isometry3<f64>]) -> bool;
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOutcome {
    pub iterations: usize,
    pub max_position_error_m: f64,
    pub max_rotation_error_rad: f64,
    /// Total constraint violation at the end (m; 0 without constraints).
    pub violation_m: f64,
    /// The merit at the end: |W^½ e|² + w_p|q − q_posture|² + ρ·max(0, violation − tol).
    pub cost: f64,
}

/// Solver settings (documented defaults in `Default`).
#[derive(Debug, Clone)]
pub struct IkSolver {
    /// λ of the damped least squares (default 1e-3: keeps steps finite near singularities).
    pub damping: f64,
    pub max_iterations: usize,
    /// Stop when every position error is below this (m; default 1e-4) …
    pub tolerance_m: f64,
    /// … and every rotation error below this (rad; default 1e-3).
    pub tolerance_rad: f64,
    /// Largest joint change per iteration (rad; default 0.3: keeps the linearisation valid).
    pub max_step_rad: f64,
    /// Weight pulling joints toward the posture (default 1e-4: breaks redundancy and conditions the
    /// step; 1e-6 converges worse on the random-target test).
    pub posture_weight: f64,
    /// Stop when the largest step component falls below this (rad or m; default 1e-6).
    pub min_step: f64,
    /// … or when a step lowers the cost by less than this share, or its quadratic model
    /// predicts it would (then it is not taken) (default 1e-10): near a singularity (a straight
    /// limb) Gauss–Newton only halves its distance per step.
    pub min_relative_gain: f64,
    /// ρ of the merit's l1 constraint penalty (1/m; default 1e5: well above any multiplier the
    /// task weights produce, so a step that trades violation for task error is never accepted).
    pub constraint_penalty: f64,
    /// Total constraint violation that counts as satisfied (m; default 1e-4: 5 % of the 2 mm
    /// clearance, above the hull distances' 15 µm warm-start error).
    pub violation_tolerance_m: f64,
    /// Hold the root where it is (its six step columns frozen): the retarget's stage 2 keeps the
    /// root stage 1 placed, and moves only joints (default false).
    pub fixed_root: bool,
}

impl Default for IkSolver {
    fn default() -> Self {
        Self { damping: 1e-3, max_iterations: 100, tolerance_m: 1e-4, tolerance_rad: 1e-3, max_step_rad: 0.3, posture_weight: 1e-4, min_step: 1e-6, min_relative_gain: 1e-10, constraint_penalty: 1e5, violation_tolerance_m: 1e-4, fixed_root: false }
    }
}

/// Rotation vector of R_target · R_currentᵀ (world frame).
fn rotation_error(target: &UnitQuaternion<f64>, current: &UnitQuaternion<f64>) -> Vector3<f64> {
    (target * current.inverse()).scaled_axis()
}

/// Weighted task errors (and, when `jac` is given, their Jacobian rows) at a state, after FK
/// into `poses` (see `evaluate_at` for poses already at the state).
/// Returns (largest position error, largest rotation error) over tasks with a non-zero weight.
fn evaluate(model: &RobotModel, state: &IkState, tasks: &[IkTask], poses: &mut [Isometry3<f64>], err: &mut DVector<f64>, jac: Option<&mut DMatrix<f64>>) -> (f64, f64) {
    model.forward_kinematics_into(&state.world_from_root, &state.q, poses).expect("state has dof joints");
    evaluate_at(model, state, tasks, poses, err, jac)
}

/// [`evaluate`] with `poses` already the state's link poses. `jac` is written on each task's
/// root and chain columns only: its other entries must be (and stay) zero.
fn evaluate_at(model: &RobotModel, state: &IkState, tasks: &[IkTask], poses: &[Isometry3<f64>], err: &mut DVector<f64>, mut jac: Option<&mut DMatrix<f64>>) -> (f64, f64) {
    let mut r = 0;
    let (mut pmax, mut rmax) = (0.0f64, 0.0f64);
    for t in tasks {
        let p = poses[t.link] * nalgebra::Point3::from(t.point_in_link);
        let ep = t.target_in_world - p.coords;
        if t.position_weight > 0.0 {
            pmax = pmax.max(ep.norm());
        }
        let wp = t.position_weight.sqrt();
        for k in 0..3 {
            err[r + k] = wp * ep[k];
        }
        // three weighted position rows, then (with a target rotation) three rotation rows
        let rotation_rows = t.target_rotation.map(|target| {
            let er = rotation_error(&target, &poses[t.link].rotation);
            if t.rotation_weight > 0.0 {
                rmax = rmax.max(er.norm());
            }
            let wr = t.rotation_weight.sqrt();
            for k in 0..3 {
                err[r + 3 + k] = wr * er[k];
            }
            wr
        });
        if let Some(j) = jac.as_deref_mut() {
            model.for_each_jacobian_column(poses, &state.world_from_root, t.link, &t.point_in_link, |c, lin, ang| {
                for k in 0..3 {
                    j[(r + k, c)] = wp * lin[k];
                }
                if let Some(wr) = rotation_rows {
                    for k in 0..3 {
                        j[(r + 3 + k, c)] = wr * ang[k];
                    }
                }
            });
        }
        r += if rotation_rows.is_some() { 6 } else { 3 };
    }
    (pmax, rmax)
}

/// x − x_ref in the step's coordinates: root translation, root rotation vector of R·R_refᵀ, joints.
fn state_difference(x: &IkState, x_ref: &IkState, out: &mut DVector<f64>) {
    let t = x.world_from_root.translation.vector - x_ref.world_from_root.translation.vector;
    let r = (x.world_from_root.rotation * x_ref.world_from_root.rotation.inverse()).scaled_axis();
    for k in 0..3 {
        out[k] = t[k];
        out[3 + k] = r[k];
    }
    for (k, (q, q0)) in x.q.iter().zip(&x_ref.q).enumerate() {
        out[6 + k] = q - q0;
    }
}

/// `state` moved by `alpha·delta` (root on SE(3), joints clamped into their limits).
fn stepped(state: &IkState, delta: &DVector<f64>, alpha: f64, lo: &[f64], hi: &[f64]) -> IkState {
    let mut s = state.clone();
    s.world_from_root.translation.vector += Vector3::new(delta[0], delta[1], delta[2]) * alpha;
    s.world_from_root.rotation = UnitQuaternion::from_scaled_axis(Vector3::new(delta[3], delta[4], delta[5]) * alpha) * s.world_from_root.rotation;
    for k in 0..s.q.len() {
        s.q[k] = (s.q[k] + alpha * delta[6 + k]).clamp(lo[k], hi[k]);
    }
    s
}

/// The QP step (module doc) through its dual, min_{λ ≥ 0} ½λᵀSλ − rᵀλ with S = A H⁻¹ Aᵀ and
/// r = b − AΔ₀ (then Δ = Δ₀ + H⁻¹Aᵀλ), by the Lawson–Hanson active set: add the most violated
/// row, solve S_PP λ_P = r_P over the positive set P, and step back to the boundary whenever
/// some λ would turn negative. S_PP gets a 1e-10 relative ridge, so rows that depend on each
/// other (more rows than joints, or a patch's corners) cannot make it singular; H⁻¹aᵢ, and
/// aⱼ·H⁻¹aᵢ for every row j, are only computed for rows that enter P. The `frozen` step
/// columns (a held root, joints at a limit) are zeroed in the rows.
fn constrained_step(ch: &TreeCholesky, delta0: &DVector<f64>, rows: &[StepConstraint], b: &[f64], frozen: &[bool]) -> DVector<f64> {
    let m = rows.len();
    // a row with nothing movable cannot enter P (its S entry would be 0); judged once per row,
    // the first time it is the most violated
    let mut movable: Vec<Option<bool>> = vec![None; m];
    let mut is_movable = |i: usize| *movable[i].get_or_insert_with(|| rows[i].a.iter().zip(frozen).filter(|(_, f)| !**f).map(|(x, _)| x * x).sum::<f64>() > 1e-12);
    // aᵢ·Δ₀ for every row, and for each row j that has entered P the column aᵢ·H⁻¹aⱼ over all
    // rows i: then aᵢ·Δ = aᵢ·Δ₀ + Σⱼ λⱼ aᵢ·H⁻¹aⱼ and S_PP are read off, with no dot products
    // over the step's columns inside the iterations
    let a_delta0: Vec<f64> = rows.iter().map(|r| r.a.dot(delta0)).collect();
    let mut y: Vec<Option<DVector<f64>>> = vec![None; m];
    let mut column: Vec<Option<Vec<f64>>> = vec![None; m];
    let mut lambda = vec![0.0f64; m];
    let mut positive: Vec<usize> = Vec::new();
    let mut in_p = vec![false; m];
    let mut a_delta = a_delta0.clone();
    // violation tolerance of a row (m): far below the clearances, above round-off
    const TOL: f64 = 1e-9;
    for _ in 0..2 * m + 2 {
        // the most violated row outside P
        let worst = (0..m)
            .filter(|&i| !in_p[i])
            .map(|i| (i, b[i] - a_delta[i]))
            .filter(|(_, w)| *w > TOL)
            .filter(|(i, _)| is_movable(*i))
            .max_by(|x, y| x.1.total_cmp(&y.1));
        let Some((entering, _)) = worst else { break };
        positive.push(entering);
        in_p[entering] = true;
        if y[entering].is_none() {
            // H⁻¹aᵢ with the frozen columns masked: H is the identity there and uncoupled, so
            // solving with the whole row and zeroing those entries is the same
            let mut yi = DVector::<f64>::zeros(delta0.len());
            ch.solve_into(rows[entering].a.as_slice(), yi.as_mut_slice());
            for (c, f) in frozen.iter().enumerate() {
                if *f {
                    yi[c] = 0.0;
                }
            }
            column[entering] = Some(rows.iter().map(|r| r.a.dot(&yi)).collect());
            y[entering] = Some(yi);
        }
        // inner loop: the unconstrained λ over P, stepping back while some turn non-positive
        loop {
            let k = positive.len();
            let mut s = DMatrix::<f64>::zeros(k, k);
            let mut r = DVector::<f64>::zeros(k);
            for (u, &i) in positive.iter().enumerate() {
                r[u] = b[i] - a_delta0[i];
                for (v, &j) in positive.iter().enumerate() {
                    s[(u, v)] = column[j].as_ref().expect("rows in P have their column")[i];
                }
            }
            let ridge = 1e-10 * (0..k).map(|u| s[(u, u)]).fold(0.0, f64::max) + 1e-300;
            for u in 0..k {
                s[(u, u)] += ridge;
            }
            let Some(z) = s.cholesky().map(|c| c.solve(&r)) else { break };
            if z.iter().all(|v| *v > 0.0) {
                for (u, &i) in positive.iter().enumerate() {
                    lambda[i] = z[u];
                }
                break;
            }
            // step from λ toward z until the first λ_i reaches 0, and drop it
            let mut alpha = 1.0f64;
            for (u, &i) in positive.iter().enumerate() {
                if z[u] <= 0.0 {
                    alpha = alpha.min(lambda[i] / (lambda[i] - z[u]));
                }
            }
            for (u, &i) in positive.iter().enumerate() {
                lambda[i] += alpha * (z[u] - lambda[i]);
            }
            positive.retain(|&i| {
                let keep = lambda[i] > 1e-14 * (1.0 + lambda[i].abs());
                if !keep {
                    lambda[i] = 0.0;
                    in_p[i] = false;
                }
                keep
            });
            if positive.is_empty() {
                break;
            }
        }
        a_delta.copy_from_slice(&a_delta0);
        for &j in &positive {
            let col = column[j].as_ref().expect("rows in P have their column");
            for (ad, c) in a_delta.iter_mut().zip(col) {
                *ad += lambda[j] * c;
            }
        }
    }
    let mut delta = delta0.clone();
    for &i in &positive {
        delta.axpy(lambda[i], y[i].as_ref().expect("rows in P have H⁻¹a"), 1.0);
    }
    delta
}

thread_local! {
    /// The last solve's column tree and factor storage, reused while the robot is the same.
    static STEP_TREE: RefCell<Option<TreeCholesky>> = const { RefCell::new(None) };
}

/// The step columns' tree: the root's six in a chain (linear, then angular), each joint below
/// its parent joint (the root's last column when it has none).
fn step_column_parents(model: &RobotModel) -> Vec<Option<usize>> {
    (0..6 + model.dof())
        .map(|c| match c {
            0 => None,
            1..6 => Some(c - 1),
            _ => Some(model.parent_joint(c - 6).map_or(5, |p| 6 + p)),
        })
        .collect()
}

impl IkSolver {
    /// Iterates from `state` (a warm start) until the tolerances hold, the step vanishes or the
    /// iterations run out; `state` is left at the best iterate, always inside the joint limits.
    /// Each step is accepted only if it lowers the cost |W^½ e|² + w_p|q − q_posture|²
    /// (halved up to 5 times otherwise), so the iteration cannot oscillate.
    pub fn solve(&self, model: &RobotModel, state: &mut IkState, tasks: &[IkTask], posture: &[f64]) -> IkOutcome {
        self.solve_constrained(model, state, tasks, posture, None)
    }

    /// [`solve`](Self::solve) with inequality constraints (module doc). The constraints are
    /// linearised at the start, as rows a·(x − x_ref) ≥ b about that iterate x_ref; each step is
    /// the QP on those rows, and the line search's merit (cost + ρ·violation) takes the
    /// violation from `StepConstraints::violation_near` (the rows where they still stand for the
    /// constraint, exact queries elsewhere). The rows are linearised again when the constraints
    /// say they are stale, and when the iterations have converged while the exact violation is
    /// still over `violation_tolerance_m`: sequential linearisation, with a few exact passes per
    /// solve instead of one per trial point.
    pub fn solve_constrained(&self, model: &RobotModel, state: &mut IkState, tasks: &[IkTask], posture: &[f64], constraints: Option<&dyn StepConstraints>) -> IkOutcome {
        self.solve_within(model, state, tasks, posture, constraints, None)
    }

    /// [`solve_constrained`](Self::solve_constrained) with each joint also kept inside a box of
    /// its own, `bounds` = (lower, upper) (rad; intersected with the joint limits): the
    /// retarget's per-frame velocity box.
    pub fn solve_within(&self, model: &RobotModel, state: &mut IkState, tasks: &[IkTask], posture: &[f64], constraints: Option<&dyn StepConstraints>, bounds: Option<(&[f64], &[f64])>) -> IkOutcome {
        let n = model.dof();
        let cols = 6 + n;
        let rows: usize = tasks.iter().map(|t| 3 + if t.target_rotation.is_some() { 3 } else { 0 }).sum();
        let (mut lo, mut hi): (Vec<f64>, Vec<f64>) = model.joints.iter().map(|j| (j.limits.lower_rad, j.limits.upper_rad)).unzip();
        if let Some((blo, bhi)) = bounds {
            for k in 0..n {
                // an empty intersection keeps the joint limits' side nearest the box
                lo[k] = lo[k].max(blo[k]).min(hi[k]);
                hi[k] = hi[k].min(bhi[k]).max(lo[k]);
            }
        }
        for (k, q) in state.q.iter_mut().enumerate() {
            *q = q.clamp(lo[k], hi[k]);
        }
        let mut poses = vec![Isometry3::identity(); model.links.len()];
        let mut jac = DMatrix::<f64>::zeros(rows, cols);
        let mut err = DVector::<f64>::zeros(rows);
        let mut trial_err = DVector::<f64>::zeros(rows);
        // the merit's l1 term counts violation beyond `violation_tolerance_m` only: a step that
        // slides along an active constraint leaves its curved surface by second-order amounts
        // (tens of µm), and charging those rejected nearly every full step near a contact
        let penalty = |v: f64| self.constraint_penalty * (v - self.violation_tolerance_m).max(0.0);
        let posture_cost = |s: &IkState| -> f64 { self.posture_weight * s.q.iter().zip(posture).map(|(q, p)| (q - p) * (q - p)).sum::<f64>() };
        // the merit of a state from its weighted task errors and its constraint violation
        let merit = |e: &DVector<f64>, s: &IkState, v: f64| e.norm_squared() + posture_cost(s) + penalty(v);
        let (mut pmax, mut rmax) = evaluate(model, state, tasks, &mut poses, &mut err, Some(&mut jac));
        // the linearised rows about x_ref, and their violation at a state
        let mut linear: Vec<StepConstraint> = Vec::new();
        let mut x_ref = state.clone();
        if let Some(c) = constraints {
            c.linearise(model, state, &poses, &mut linear);
        }
        let mut moved_from_ref = DVector::<f64>::zeros(cols);
        let linear_violation = |linear: &[StepConstraint], x_ref: &IkState, s: &IkState, d: &mut DVector<f64>| -> f64 {
            if linear.is_empty() {
                return 0.0;
            }
            state_difference(s, x_ref, d);
            linear.iter().map(|r| (r.b - r.a.dot(d)).max(0.0)).sum()
        };
        let mut violated = linear_violation(&linear, &x_ref, state, &mut moved_from_ref);
        let mut cost = merit(&err, state, violated);
        let mut exact_violation = None;
        let mut iterations = 0;
        let mut cons_b: Vec<f64> = Vec::new();
        // buffers reused by every iteration
        let mut jtj = DMatrix::<f64>::zeros(cols, cols);
        let mut jte = DVector::<f64>::zeros(cols);
        let mut g = DVector::<f64>::zeros(cols);
        // H has the branch-induced pattern of the step columns' tree (a task's Jacobian is
        // non-zero on its link's ancestors only): factored on that tree, without fill-in
        let parents = step_column_parents(model);
        let mut factor = STEP_TREE.with(|t| t.borrow_mut().take()).filter(|f| f.is_tree_of(&parents)).unwrap_or_else(|| TreeCholesky::new(&parents).expect("a robot's joints form a tree"));
        let diagonal_extra = |c: usize| self.damping * self.damping + if c >= 6 { self.posture_weight } else { 0.0 };
        // each task's rows and columns (the root's 6 and its link's chain, sorted: the upper
        // triangle of JᵀJ is then a < b)
        let mut task_rows = Vec::with_capacity(tasks.len());
        let mut task_cols: Vec<Vec<usize>> = Vec::with_capacity(tasks.len());
        let mut first_row = 0;
        for t in tasks {
            let n_rows = 3 + if t.target_rotation.is_some() { 3 } else { 0 };
            task_rows.push((first_row, n_rows));
            first_row += n_rows;
            let mut c: Vec<usize> = (0..6).chain(model.chain_joints(t.link).into_iter().map(|j| 6 + j)).collect();
            c.sort_unstable();
            task_cols.push(c);
        }
        let mut row_buf: Vec<f64> = Vec::with_capacity(cols);
        loop {
            let converged = iterations >= self.max_iterations || (pmax < self.tolerance_m && rmax < self.tolerance_rad && violated <= self.violation_tolerance_m);
            // the iterations have nothing more to do on these rows
            let mut done = converged;
            if !converged {
                iterations += 1;
                // the linearisation no longer stands for this iterate: linearise again here
                if let Some(c) = constraints {
                    if x_ref != *state && c.stale(&poses) {
                        x_ref = state.clone();
                        linear.clear();
                        c.linearise(model, state, &poses, &mut linear);
                        violated = linear_violation(&linear, &x_ref, state, &mut moved_from_ref);
                        cost = merit(&err, state, violated);
                    }
                }
                // the rows at this iterate: a·Δ ≥ b − a·(x − x_ref)
                cons_b.clear();
                if !linear.is_empty() {
                    state_difference(state, &x_ref, &mut moved_from_ref);
                    cons_b.extend(linear.iter().map(|r| r.b - r.a.dot(&moved_from_ref)));
                }
                // JᵀJ (upper triangle) and Jᵀe over each task's columns only: the root and its
                // own chain, ≤ 16 of the 35
                jtj.fill(0.0);
                jte.fill(0.0);
                for (t, (first_row, n_rows)) in task_rows.iter().enumerate() {
                    let cols_t = &task_cols[t];
                    for r in *first_row..first_row + n_rows {
                        let e = err[r];
                        row_buf.clear();
                        row_buf.extend(cols_t.iter().map(|&c| jac[(r, c)]));
                        for (u, &a) in cols_t.iter().enumerate() {
                            let ja = row_buf[u];
                            jte[a] += ja * e;
                            for (v, &b) in cols_t.iter().enumerate().skip(u) {
                                jtj[(a, b)] += ja * row_buf[v];
                            }
                        }
                    }
                }
                // active set: freeze joints at a limit whose step would leave the box (per step
                // column; a held root's six are frozen from the start)
                let mut frozen: Vec<bool> = (0..cols).map(|c| c < 6 && self.fixed_root).collect();
                let mut delta = DVector::<f64>::zeros(cols);
                // H = JᵀJ + λ²I + w_p·P with the frozen columns' rows and columns the
                // identity's; no step (predicted gain 0) when it cannot be factored
                let mut factored = false;
                for _pass in 0..4 {
                    g.copy_from(&jte);
                    for k in 0..n {
                        g[6 + k] += self.posture_weight * (posture[k] - state.q[k]);
                    }
                    for c in (0..cols).filter(|&c| frozen[c]) {
                        g[c] = 0.0;
                    }
                    factored = factor.factor(|a, b| match (a == b, frozen[a] || frozen[b]) {
                        (true, true) => 1.0,
                        (true, false) => jtj[(a, a)] + diagonal_extra(a),
                        (false, true) => 0.0,
                        (false, false) => jtj[(a.min(b), a.max(b))],
                    });
                    if !factored {
                        delta.fill(0.0);
                        break;
                    }
                    factor.solve_into(g.as_slice(), delta.as_mut_slice());
                    if !linear.is_empty() {
                        delta = constrained_step(&factor, &delta, &linear, &cons_b, &frozen);
                    }
                    let mut changed = false;
                    for k in 0..n {
                        let d = delta[6 + k];
                        if !frozen[6 + k] && ((state.q[k] <= lo[k] + 1e-9 && d < -1e-9) || (state.q[k] >= hi[k] - 1e-9 && d > 1e-9)) {
                            frozen[6 + k] = true;
                            changed = true;
                        }
                    }
                    if !changed {
                        break;
                    }
                }
                // the step's predicted gain, 2gᵀΔ − ΔᵀHΔ (the model's decrease of the cost): once
                // it is below `min_relative_gain` with the constraints kept, the step would not
                // count, so stop here and save its trial and the Jacobian after it
                let predicted = if factored { 2.0 * g.dot(&delta) - factor.quadratic_form(delta.as_slice()) } else { 0.0 };
                if violated <= self.violation_tolerance_m && predicted < self.min_relative_gain * cost {
                    done = true;
                } else {
                    let biggest = (0..n).map(|k| delta[6 + k].abs()).fold(0.0, f64::max);
                    let mut alpha = if biggest > self.max_step_rad { self.max_step_rad / biggest } else { 1.0 };
                    let mut accepted = None;
                    for _ in 0..6 {
                        let trial = stepped(state, &delta, alpha, &lo, &hi);
                        evaluate(model, &trial, tasks, &mut poses, &mut trial_err, None);
                        let v = match constraints {
                            Some(c) => {
                                state_difference(&trial, &x_ref, &mut moved_from_ref);
                                c.violation_near(&poses, &moved_from_ref)
                            }
                            None => 0.0,
                        };
                        let c = merit(&trial_err, &trial, v);
                        if c < cost {
                            accepted = Some((trial, c, v));
                            break;
                        }
                        alpha *= 0.5;
                    }
                    let poses_at_trial = accepted.is_some();
                    let stalled = match accepted {
                        Some((next, c, v)) => {
                            let moved = alpha * delta.amax();
                            let relative_gain = (cost - c) / cost.max(1e-300);
                            *state = next;
                            cost = c;
                            violated = v;
                            exact_violation = None;
                            // a violated row keeps the iteration going as long as steps are accepted
                            moved < self.min_step || (relative_gain < self.min_relative_gain && violated <= self.violation_tolerance_m)
                        }
                        None => true,
                    };
                    // an accepted trial was the last one evaluated: `poses` are at the new state
                    (pmax, rmax) = if poses_at_trial { evaluate_at(model, state, tasks, &poses, &mut err, Some(&mut jac)) } else { evaluate(model, state, tasks, &mut poses, &mut err, Some(&mut jac)) };
                    done = stalled;
                    if !stalled {
                        continue;
                    }
                }
            }
            // converged on these rows, or due for a refresh: measure the real violation, and
            // linearise again here unless it is done
            let Some(c) = constraints else { break };
            let exact = *exact_violation.get_or_insert_with(|| c.violation(&poses));
            if (done && exact <= self.violation_tolerance_m) || iterations >= self.max_iterations || (done && x_ref == *state) {
                break;
            }
            x_ref = state.clone();
            linear.clear();
            c.linearise(model, state, &poses, &mut linear);
            violated = linear_violation(&linear, &x_ref, state, &mut moved_from_ref);
            cost = merit(&err, state, violated);
        }
        let violated = match (constraints, exact_violation) {
            (Some(c), None) => c.violation(&poses),
            (_, v) => v.unwrap_or(0.0),
        };
        cost = merit(&err, state, violated);
        STEP_TREE.with(|t| *t.borrow_mut() = Some(factor));
        IkOutcome { iterations, max_position_error_m: pmax, max_rotation_error_rad: rmax, violation_m: violated, cost }
    }
}
