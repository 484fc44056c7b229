//! Stage 2's hold on stage 1: no stage-1 position task's error grows by more than the tolerance
//! τ, i.e. its point stays in the sphere about its target of radius r = e₁ + τ − ε (e₁ the error
//! stage 1 left, ε the solver's violation tolerance, so a constraint met to ε still keeps τ), a
//! constraint r − |d(x)| ≥ 0 with d = p(x) − target, kept beside the
//! self-collision ones. Linearised (n = d/|d|, J the point's Jacobian) it is the row
//! −nᵀJ·Δ ≥ |d| − r, added for points more than r/2 from the centre (nearer, the direction is
//! noise); the line search judges the exact distance, and a point that has gone past r/2
//! without a row makes the linearisation stale, so the next iteration has its row. A sphere,
//! not a box: it turns with the motion and is its own mirror image, so a turned or mirrored
//! motion is held alike.

use std::cell::RefCell;

use nalgebra::{DVector, Isometry3, Point3, Vector3};

use super::ik_solver::{IkState, StepConstraints};
use super::step_rows::StepRows;
use crate::robot::{LinkId, RobotModel};

/// One held point: a point on a link kept within `radius_m` of a world point (its task's
/// target, r = stage-1 error + τ − ε: module doc).
#[derive(Debug, Clone)]
pub struct HeldPoint {
    pub link: LinkId,
    pub point_in_link: Vector3<f64>,
    pub centre_in_world: Vector3<f64>,
    pub radius_m: f64,
}

/// The held points, and the constraints they are kept beside (self-collision, floor).
pub struct Stage1Hold<'a> {
    pub inner: Option<&'a dyn StepConstraints>,
    pub points: Vec<HeldPoint>,
    /// Which points got a row at the last linearisation.
    with_row: RefCell<Vec<bool>>,
}

impl<'a> Stage1Hold<'a> {
    pub fn new(inner: Option<&'a dyn StepConstraints>, points: Vec<HeldPoint>) -> Self {
        let n = points.len();
        Self { inner, points, with_row: RefCell::new(vec![false; n]) }
    }

    /// Whether a point is far enough from its centre for its row's direction to mean something.
    fn needs_row(p: &HeldPoint, d: &Vector3<f64>) -> bool {
        d.norm() > 0.5 * p.radius_m
    }

    /// d = p(x) − centre of each held point.
    fn offsets<'p>(&'p self, poses: &'p [Isometry3<f64>]) -> impl Iterator<Item = (&'p HeldPoint, Vector3<f64>)> + 'p {
        self.points.iter().map(move |p| (p, (poses[p.link] * Point3::from(p.point_in_link)).coords - p.centre_in_world))
    }

    /// Σ max(0, |d| − r) over the held points (m).
    fn hold_violation(&self, poses: &[Isometry3<f64>]) -> f64 {
        self.offsets(poses).map(|(p, d)| (d.norm() - p.radius_m).max(0.0)).sum()
    }
}

impl StepConstraints for Stage1Hold<'_> {
    fn linearise(&self, model: &RobotModel, state: &IkState, poses: &[Isometry3<f64>], out: &mut StepRows) {
        if let Some(c) = self.inner {
            c.linearise(model, state, poses, out);
        }
        let mut with_row = self.with_row.borrow_mut();
        for (k, (p, d)) in self.offsets(poses).enumerate() {
            with_row[k] = Self::needs_row(p, &d);
            if !with_row[k] {
                continue;
            }
            let dist = d.norm();
            let n = d / dist;
            let a = out.push(dist - p.radius_m);
            model.for_each_jacobian_column(poses, &state.world_from_root, p.link, &p.point_in_link, |c, lin, _| a[c] = -(n.x * lin.x + n.y * lin.y + n.z * lin.z));
        }
    }

    fn violation(&self, poses: &[Isometry3<f64>]) -> f64 {
        self.inner.map_or(0.0, |c| c.violation(poses)) + self.hold_violation(poses)
    }

    fn violation_near(&self, poses: &[Isometry3<f64>], rows: &StepRows, moved: &DVector<f64>, budget_m: f64) -> f64 {
        let hold = self.hold_violation(poses);
        self.inner.map_or(0.0, |c| c.violation_near(poses, rows, moved, budget_m - hold)) + hold
    }

    fn stale(&self, poses: &[Isometry3<f64>]) -> bool {
        let with_row = self.with_row.borrow();
        self.inner.is_some_and(|c| c.stale(poses)) || self.offsets(poses).enumerate().any(|(k, (p, d))| !with_row[k] && Self::needs_row(p, &d))
    }
}
