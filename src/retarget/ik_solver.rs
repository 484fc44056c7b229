//! Whole-body IK on mimic's own kinematics: pose tasks on points of links, hard joint box limits.
//!
//! Each iteration solves the damped, weighted least-squares step
//!   (JᵀWJ + λ²I + w_p·P) Δ = JᵀW e + w_p·P (q_posture − q)
//! (factored on the tree of the step columns, `tree_cholesky.rs`: a task's Jacobian is non-zero
//! only on its link's ancestors),
//! with J the stacked task Jacobians (rows: point linear velocity, link angular velocity, world),
//! e the task errors (target − current position; rotation vector of R_target·Rᵀ), W the task
//! weights and P selecting the joint columns (posture regularisation). A joint at a limit whose
//! step points outward gets the row ±Δ_j ≥ (limit − q_j) in the step's QP (below) and the step
//! is solved again on the same factor (an active set on the box), then the step is clamped
//! into the box, so limits are never violated. The root is updated on SE(3): translation
//! += Δ_lin, rotation = exp(Δ_ang)·R.
//!
//! Optional inequality constraints (self-collision, floor), linearised at each iterate as
//! a_i·Δ ≥ b_i, make each step the QP  min ½ΔᵀHΔ − gᵀΔ  s.t. a_i·Δ ≥ b_i  (H, g the system
//! above), solved through its dual: Δ = Δ₀ + Σ λ_i H⁻¹a_i with λ ≥ 0 minimising
//! ½λᵀ(A H⁻¹ Aᵀ)λ − λᵀ(b − AΔ₀), by the Lawson–Hanson active set (`DualQp`).
//! Steps are then accepted on the merit cost + ρ·max(0, Σ max(0, violation_i) − tol) (an exact
//! l1 penalty, blind to the total violation that counts as satisfied).
//! The rows are linearised once and kept while the task iterations converge; the exact
//! violation is then measured and the rows re-linearised where it is still off
//! (`solve_constrained`). A step whose predicted gain 2gᵀΔ − ΔᵀHΔ (the model's decrease of
//! the cost) is below `min_relative_gain` of the cost, with the constraints kept, is not taken:
//! the solve has converged.

use std::cell::RefCell;

use nalgebra::{DMatrix, DVector, Isometry3, UnitQuaternion, Vector3};

use super::step_rows::StepRows;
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

/// Inequality constraints the solver keeps: linearised at each iterate (from the link poses of
/// that iterate), and their total violation (m) for the line search's merit.
pub trait StepConstraints {
    fn linearise(&self, model: &RobotModel, state: &IkState, poses: &[Isometry3<f64>], out: &mut StepRows);
    fn violation(&self, poses: &[Isometry3<f64>]) -> f64;
    /// The total violation at a state `moved` (step coordinates) from the last linearisation,
    /// judging constraints that have moved little since by their rows (`rows`: what the last
    /// `linearise` wrote) and the rest exactly. Past `budget_m` the caller's decision is made:
    /// the sum may then stop early, any value ≥ `budget_m` being as good as the total.
    fn violation_near(&self, poses: &[Isometry3<f64>], rows: &StepRows, moved: &DVector<f64>, budget_m: f64) -> f64;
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

/// A row of the step's QP: a linearised constraint (by index), or a joint limit ±Δ_c ≥ b.
#[derive(Debug, Clone, Copy)]
enum QpRow {
    Linear(usize),
    Limit { column: usize, sign: f64 },
}

/// The QP step (module doc) through its dual, min_{λ ≥ 0} ½λᵀSλ − rᵀλ with S = A H⁻¹ Aᵀ and
/// r = b − AΔ₀ (then Δ = Δ₀ + H⁻¹Aᵀλ), by the Lawson–Hanson active set: add the most violated
/// row, solve S_PP λ_P = r_P over the positive set P, and step back to the boundary whenever
/// some λ would turn negative. S_PP gets a 1e-10 relative ridge, so rows that depend on each
/// other (more rows than joints, or a patch's corners) cannot make it singular. The rows are
/// the linearised constraints, and joint-limit rows added as the steps find joints at a limit
/// moving outward (`add_limit`); H is factored once, and H⁻¹aᵢ and aⱼ·H⁻¹aᵢ for every row j are
/// only computed for rows that enter P, and kept for the solves after more rows are added.
/// The `frozen` step columns (a held root) are zeroed in the rows.
struct DualQp<'a> {
    ch: &'a TreeCholesky,
    delta0: &'a DVector<f64>,
    frozen: &'a [bool],
    linear: &'a StepRows,
    rows: Vec<QpRow>,
    b: Vec<f64>,
    /// aᵢ·Δ₀ per row.
    a_delta0: Vec<f64>,
    /// Whether a row moves anything unfrozen (None: not judged yet; a row with nothing movable
    /// cannot enter P, its S entry would be 0).
    movable: Vec<Option<bool>>,
    /// H⁻¹aⱼ (frozen columns masked) and the column aᵢ·H⁻¹aⱼ over all rows i, for rows j that
    /// have entered P once.
    y: Vec<Option<(DVector<f64>, Vec<f64>)>>,
}

impl<'a> DualQp<'a> {
    fn new(ch: &'a TreeCholesky, delta0: &'a DVector<f64>, frozen: &'a [bool], linear: &'a StepRows, b: &[f64]) -> Self {
        let m = linear.len();
        Self {
            ch,
            delta0,
            frozen,
            linear,
            rows: (0..m).map(QpRow::Linear).collect(),
            b: b.to_vec(),
            a_delta0: (0..m).map(|k| linear.dot(k, delta0)).collect(),
            movable: vec![None; m],
            y: vec![None; m],
        }
    }

    /// aᵢ·v for row i.
    fn dot(&self, i: usize, v: &DVector<f64>) -> f64 {
        match self.rows[i] {
            QpRow::Linear(k) => self.linear.dot(k, v),
            QpRow::Limit { column, sign } => sign * v[column],
        }
    }

    /// A joint-limit row sign·Δ_column ≥ b.
    fn add_limit(&mut self, column: usize, sign: f64, b: f64) {
        self.rows.push(QpRow::Limit { column, sign });
        self.b.push(b);
        self.a_delta0.push(sign * self.delta0[column]);
        self.movable.push(Some(!self.frozen[column]));
        self.y.push(None);
        for (y, col) in self.y.iter_mut().flatten() {
            col.push(sign * y[column]);
        }
    }

    fn is_movable(&mut self, i: usize) -> bool {
        let (rows, linear, frozen) = (&self.rows, self.linear, self.frozen);
        *self.movable[i].get_or_insert_with(|| match rows[i] {
            QpRow::Linear(k) => linear.a(k).iter().zip(frozen).filter(|(_, f)| !**f).map(|(x, _)| x * x).sum::<f64>() > 1e-12,
            QpRow::Limit { column, .. } => !frozen[column],
        })
    }

    /// H⁻¹aᵢ and its column, computed the first time row i enters P.
    fn enter(&mut self, i: usize) {
        if self.y[i].is_some() {
            return;
        }
        // H⁻¹aᵢ with the frozen columns masked: H is the identity there and uncoupled, so
        // solving with the whole row and zeroing those entries is the same
        let mut yi = DVector::<f64>::zeros(self.delta0.len());
        match self.rows[i] {
            QpRow::Linear(k) => self.ch.solve_into(self.linear.a(k), yi.as_mut_slice()),
            QpRow::Limit { column, sign } => {
                let mut e = vec![0.0; self.delta0.len()];
                e[column] = sign;
                self.ch.solve_into(&e, yi.as_mut_slice());
            }
        }
        for (c, f) in self.frozen.iter().enumerate() {
            if *f {
                yi[c] = 0.0;
            }
        }
        let col = (0..self.rows.len()).map(|r| self.dot(r, &yi)).collect();
        self.y[i] = Some((yi, col));
    }

    /// The step Δ over the rows so far (Lawson–Hanson from λ = 0).
    fn solve(&mut self) -> DVector<f64> {
        let m = self.rows.len();
        let mut lambda = vec![0.0f64; m];
        let mut positive: Vec<usize> = Vec::new();
        let mut in_p = vec![false; m];
        // aᵢ·Δ = aᵢ·Δ₀ + Σⱼ λⱼ aᵢ·H⁻¹aⱼ: S_PP and the violations are read off the columns, with
        // no dot products over the step's columns inside the iterations
        let mut a_delta = self.a_delta0.clone();
        // violation tolerance of a row (m): far below the clearances, above round-off
        const TOL: f64 = 1e-9;
        for _ in 0..2 * m + 2 {
            // the most violated row outside P
            let mut worst: Option<(usize, f64)> = None;
            for i in 0..m {
                let w = self.b[i] - a_delta[i];
                if !in_p[i] && w > TOL && worst.is_none_or(|(_, x)| w > x) && self.is_movable(i) {
                    worst = Some((i, w));
                }
            }
            let Some((entering, _)) = worst else { break };
            positive.push(entering);
            in_p[entering] = true;
            self.enter(entering);
            let column = |j: usize| &self.y[j].as_ref().expect("rows in P have their column").1;
            // inner loop: the unconstrained λ over P, stepping back while some turn non-positive
            loop {
                let k = positive.len();
                let mut s = DMatrix::<f64>::zeros(k, k);
                let mut r = DVector::<f64>::zeros(k);
                for (u, &i) in positive.iter().enumerate() {
                    r[u] = self.b[i] - self.a_delta0[i];
                    for (v, &j) in positive.iter().enumerate() {
                        s[(u, v)] = column(j)[i];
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
            a_delta.copy_from_slice(&self.a_delta0);
            for &j in &positive {
                for (ad, c) in a_delta.iter_mut().zip(column(j)) {
                    *ad += lambda[j] * c;
                }
            }
        }
        let mut delta = self.delta0.clone();
        for &i in &positive {
            delta.axpy(lambda[i], &self.y[i].as_ref().expect("rows in P have H⁻¹a").0, 1.0);
        }
        delta
    }
}

/// JᵀJ (upper triangle) and Jᵀe, task by task over each task's own columns (the root and its
/// link's chain): a task's rows of one column are contiguous in the column-major `jac`, so each
/// entry is a dot product of two fixed-length column pieces (`pieces`: scratch).
fn assemble(jtj: &mut DMatrix<f64>, jte: &mut DVector<f64>, task_rows: &[(usize, usize)], task_cols: &[Vec<usize>], jac: &DMatrix<f64>, err: &DVector<f64>, pieces: &mut Vec<f64>) {
    let (nr, nc) = (jac.nrows(), jtj.nrows());
    let (j, h, g, e) = (jac.as_slice(), jtj.as_mut_slice(), jte.as_mut_slice(), err.as_slice());
    // only the entries the tasks write are reset (the others stay zero from the start)
    for cols in task_cols {
        for (u, &a) in cols.iter().enumerate() {
            g[a] = 0.0;
            for &b in &cols[u..] {
                h[a + b * nc] = 0.0;
            }
        }
    }
    for (&(r0, n), cols) in task_rows.iter().zip(task_cols) {
        match n {
            3 => task_gram::<3>(j, nr, r0, cols, e, h, nc, g, pieces),
            6 => task_gram::<6>(j, nr, r0, cols, e, h, nc, g, pieces),
            _ => unreachable!("a task has 3 or 6 rows"),
        }
    }
}

/// One task's share of JᵀJ and Jᵀe ([`assemble`]), its R rows starting at `r0`.
#[allow(clippy::too_many_arguments)]
fn task_gram<const R: usize>(j: &[f64], nr: usize, r0: usize, cols: &[usize], e: &[f64], h: &mut [f64], nc: usize, g: &mut [f64], pieces: &mut Vec<f64>) {
    let e: [f64; R] = e[r0..r0 + R].try_into().expect("R rows");
    let dot = |x: &[f64; R], y: &[f64; R]| (0..R).map(|k| x[k] * y[k]).sum::<f64>();
    pieces.clear();
    for &c in cols {
        pieces.extend_from_slice(&j[c * nr + r0..c * nr + r0 + R]);
    }
    let (pieces, _) = pieces.as_chunks::<R>();
    for (u, (&a, pa)) in cols.iter().zip(pieces).enumerate() {
        g[a] += dot(pa, &e);
        for (&b, pb) in cols[u..].iter().zip(&pieces[u..]) {
            h[a + b * nc] += dot(pa, pb);
        }
    }
}

thread_local! {
    /// The last solves' column trees and factor storage (free and held root), reused while the
    /// robot is the same.
    static STEP_TREES: RefCell<Vec<TreeCholesky>> = const { RefCell::new(Vec::new()) };
}

/// The step columns' tree: the root's six in a chain (linear, then angular), each joint below
/// its parent joint (the root's last column when it has none). A held root's columns are frozen
/// (H is the identity there, uncoupled): then they stand alone and each limb from the root is
/// a tree of its own, which the factor and solves no longer span.
fn step_column_parents(model: &RobotModel, fixed_root: bool) -> Vec<Option<usize>> {
    let root_last = (!fixed_root).then_some(5);
    (0..6 + model.dof())
        .map(|c| match c {
            0 => None,
            1..6 => root_last.map(|_| c - 1),
            _ => model.parent_joint(c - 6).map(|p| 6 + p).or(root_last),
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
        let mut linear = StepRows::new(cols);
        let mut x_ref = state.clone();
        if let Some(c) = constraints {
            c.linearise(model, state, &poses, &mut linear);
        }
        let mut moved_from_ref = DVector::<f64>::zeros(cols);
        let linear_violation = |linear: &StepRows, x_ref: &IkState, s: &IkState, d: &mut DVector<f64>| -> f64 {
            if linear.is_empty() {
                return 0.0;
            }
            state_difference(s, x_ref, d);
            linear.violation(0..linear.len(), d)
        };
        let mut violated = linear_violation(&linear, &x_ref, state, &mut moved_from_ref);
        let mut cost = merit(&err, state, violated);
        let mut exact_violation = None;
        let mut iterations = 0;
        let mut cons_b: Vec<f64> = Vec::new();
        // buffers reused by every iteration
        let mut jtj = DMatrix::<f64>::zeros(cols, cols);
        let mut jte = DVector::<f64>::zeros(cols);
        let mut pieces: Vec<f64> = Vec::with_capacity(6 * cols);
        let mut g = DVector::<f64>::zeros(cols);
        // H has the branch-induced pattern of the step columns' tree (a task's Jacobian is
        // non-zero on its link's ancestors only): factored on that tree, without fill-in
        let parents = step_column_parents(model, self.fixed_root);
        let cached = STEP_TREES.with(|t| {
            let mut trees = t.borrow_mut();
            let at = trees.iter().position(|f| f.is_tree_of(&parents));
            at.map(|k| trees.swap_remove(k))
        });
        let mut factor = cached.unwrap_or_else(|| TreeCholesky::new(&parents).expect("a robot's joints form a tree"));
        // a held root's six step columns are frozen: H has the identity's rows and columns there
        let frozen: Vec<bool> = (0..cols).map(|c| c < 6 && self.fixed_root).collect();
        let diagonal_extra = |c: usize| self.damping * self.damping + if c >= 6 { self.posture_weight } else { 0.0 };
        // each task's rows and columns (the root's 6 unless held, and its link's chain, sorted:
        // the upper triangle of JᵀJ is then a < b)
        let mut task_rows = Vec::with_capacity(tasks.len());
        let mut task_cols: Vec<Vec<usize>> = Vec::with_capacity(tasks.len());
        let mut first_row = 0;
        for t in tasks {
            let n_rows = 3 + if t.target_rotation.is_some() { 3 } else { 0 };
            task_rows.push((first_row, n_rows));
            first_row += n_rows;
            // (a held root's columns are frozen: H and g are the identity's and zero there, so
            // its JᵀJ and Jᵀe entries are not needed)
            let root_columns = if self.fixed_root { 0..0 } else { 0..6 };
            let mut c: Vec<usize> = root_columns.chain(model.chain_joints(t.link).into_iter().map(|j| 6 + j)).collect();
            c.sort_unstable();
            task_cols.push(c);
        }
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
                    cons_b.extend((0..linear.len()).map(|k| linear.b(k) - linear.dot(k, &moved_from_ref)));
                }
                // JᵀJ (upper triangle) and Jᵀe over each task's columns only: the root and its
                // own chain, ≤ 16 of the 35
                assemble(&mut jtj, &mut jte, &task_rows, &task_cols, &jac, &err, &mut pieces);
                // no step (predicted gain 0) when H cannot be factored
                let mut delta0 = DVector::<f64>::zeros(cols);
                g.copy_from(&jte);
                for k in 0..n {
                    g[6 + k] += self.posture_weight * (posture[k] - state.q[k]);
                }
                for c in (0..cols).filter(|&c| frozen[c]) {
                    g[c] = 0.0;
                }
                let factored = factor.factor(|a, b| match (a == b, frozen[a] || frozen[b]) {
                    (true, true) => 1.0,
                    (true, false) => jtj[(a, a)] + diagonal_extra(a),
                    (false, true) => 0.0,
                    (false, false) => jtj[(a.min(b), a.max(b))],
                });
                let delta = if !factored {
                    delta0
                } else {
                    factor.solve_into(g.as_slice(), delta0.as_mut_slice());
                    // active set on the box: a joint at a limit whose step would leave it gets
                    // the row ±Δ ≥ (limit − q) in the QP, and the step is solved again (H stays
                    // factored); the step is then clamped into the box
                    let outward = |delta: &DVector<f64>, k: usize| {
                        let d = delta[6 + k];
                        if state.q[k] <= lo[k] + 1e-9 && d < -1e-9 {
                            Some((1.0, lo[k] - state.q[k]))
                        } else if state.q[k] >= hi[k] - 1e-9 && d > 1e-9 {
                            Some((-1.0, state.q[k] - hi[k]))
                        } else {
                            None
                        }
                    };
                    let mut qp = DualQp::new(&factor, &delta0, &frozen, &linear, &cons_b);
                    let mut limited = vec![false; n];
                    let mut delta = if linear.is_empty() { delta0.clone() } else { qp.solve() };
                    loop {
                        let mut changed = false;
                        for k in 0..n {
                            if let Some((sign, b)) = outward(&delta, k).filter(|_| !limited[k]) {
                                limited[k] = true;
                                changed = true;
                                qp.add_limit(6 + k, sign, b);
                            }
                        }
                        if !changed {
                            break delta;
                        }
                        delta = qp.solve();
                    }
                };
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
                                // a violation at which the trial's merit reaches the current cost
                                // rejects it whatever the rest adds (with a relative margin
                                // over rounding)
                                let base = trial_err.norm_squared() + posture_cost(&trial);
                                let budget = self.violation_tolerance_m + (cost - base).max(0.0) / self.constraint_penalty * (1.0 + 1e-9) + 1e-15;
                                c.violation_near(&poses, &linear, &moved_from_ref, budget)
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
        STEP_TREES.with(|t| {
            let mut trees = t.borrow_mut();
            // two trees (free and held root) per robot; a new robot's replace the old ones
            if trees.len() >= 2 {
                trees.remove(0);
            }
            trees.push(factor);
        });
        IkOutcome { iterations, max_position_error_m: pmax, max_rotation_error_rad: rmax, violation_m: violated, cost }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A random SPD matrix on a chain of n columns (every entry on the pattern), its factor, and a g.
    fn random_system(rng: &mut rand::rngs::StdRng, n: usize) -> (DMatrix<f64>, TreeCholesky, DVector<f64>) {
        let a = DMatrix::<f64>::from_fn(n + 3, n, |_, _| rng.random_range(-1.0..1.0));
        let h = a.transpose() * &a + DMatrix::<f64>::identity(n, n) * 0.1;
        let parents: Vec<Option<usize>> = (0..n).map(|c| c.checked_sub(1)).collect();
        let mut ch = TreeCholesky::new(&parents).unwrap();
        assert!(ch.factor(|i, j| h[(i, j)]));
        let g = DVector::<f64>::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
        (h, ch, g)
    }

    #[test]
    fn limit_rows_give_the_step_with_those_joints_held() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let n = 9;
        let mut checked = 0;
        for _ in 0..50 {
            let (h, ch, g) = random_system(&mut rng, n);
            let mut delta0 = DVector::<f64>::zeros(n);
            ch.solve_into(g.as_slice(), delta0.as_mut_slice());
            let frozen = vec![false; n];
            // hold every column the unconstrained step moves below −0.1 at Δ ≥ 0
            let held: Vec<usize> = (0..n).filter(|&c| delta0[c] < -0.1).collect();
            if held.is_empty() {
                continue;
            }
            let no_rows = StepRows::new(n);
            let mut qp = DualQp::new(&ch, &delta0, &frozen, &no_rows, &[]);
            for &c in &held {
                qp.add_limit(c, 1.0, 0.0);
            }
            let delta = qp.solve();
            checked += 1;
            // independent answer: the KKT system of min ½ΔᵀHΔ − gᵀΔ with the held Δ = 0 when
            // every multiplier is ≥ 0 (else the QP frees that column): check the optimality
            // conditions directly, H Δ − g = Σ μ_c e_c with μ ≥ 0 on the held, 0 elsewhere
            let residual = &h * &delta - &g;
            for c in 0..n {
                if held.contains(&c) {
                    assert!(delta[c] >= -1e-9, "held column {c} moved to {}", delta[c]);
                    assert!(residual[c] >= -1e-9, "multiplier of {c} is {}", residual[c]);
                    assert!((residual[c] * delta[c]).abs() < 1e-9, "complementarity at {c}");
                } else {
                    assert!(residual[c].abs() < 1e-9, "free column {c} has gradient {}", residual[c]);
                }
            }
        }
        assert!(checked >= 20, "only {checked} cases held a column");
    }
}
