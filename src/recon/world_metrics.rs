//! World-motion quality against ground truth (GVHMR/WHAM's definitions, FACTS §6): over the
//! canonical joints, W-MPJPE100 (100-frame chunks rigidly aligned on their first two frames),
//! WA-MPJPE100 (aligned on the whole chunk), RTE (root error after a rigid alignment of the
//! whole path, % of the true path length), jitter (third difference × fps³, in 10 m/s³), foot
//! sliding (mm/frame of the estimate's heels and toes on the truth's contact steps), penetration (mm of
//! sole under the estimate's ground z = 0).

use nalgebra::{Matrix3, Vector3};

use crate::body::{BodyJoint, HumanMotion};

#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct ReconMetrics {
    pub w_mpjpe100_mm: f64,
    pub wa_mpjpe100_mm: f64,
    pub rte_percent: f64,
    pub jitter_10m_s3: f64,
    pub truth_jitter_10m_s3: f64,
    pub foot_sliding_mm_per_frame: f64,
    /// The truth's own sliding on its contact frames (the floor the estimate can reach).
    pub truth_foot_sliding_mm_per_frame: f64,
    pub penetration_mean_mm: f64,
}

/// The rigid transform (R, t) minimising Σ|R·a + t − b|² (Kabsch; no scale).
pub fn rigid_align(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> (Matrix3<f64>, Vector3<f64>) {
    let n = a.len().max(1) as f64;
    let (ca, cb) = (a.iter().sum::<Vector3<f64>>() / n, b.iter().sum::<Vector3<f64>>() / n);
    let mut h = Matrix3::zeros();
    for (p, q) in a.iter().zip(b) {
        h += (p - ca) * (q - cb).transpose();
    }
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u.expect("u"), svd.v_t.expect("v_t"));
    let mut d = Matrix3::identity();
    if (vt.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = vt.transpose() * d * u.transpose();
    (r, cb - r * ca)
}

fn joints(m: &HumanMotion, f: usize) -> Vec<Vector3<f64>> {
    BodyJoint::ALL.iter().map(|j| m.canonical_position(f, *j).expect("canonical joint")).collect()
}

fn mpjpe(est: &[Vec<Vector3<f64>>], gt: &[Vec<Vector3<f64>>], r: &Matrix3<f64>, t: &Vector3<f64>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for (e, g) in est.iter().zip(gt) {
        for (p, q) in e.iter().zip(g) {
            sum += (r * p + t - q).norm();
            n += 1;
        }
    }
    sum / n.max(1) as f64
}

/// Mean |third difference| × fps³ over joints and frames (m/s³).
fn jitter(frames: &[Vec<Vector3<f64>>], fps: f64) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for w in frames.windows(4) {
        for j in 0..w[0].len() {
            sum += (w[3][j] - 3.0 * w[2][j] + 3.0 * w[1][j] - w[0][j]).norm() * fps.powi(3);
            n += 1;
        }
    }
    sum / n.max(1) as f64
}

/// The foot points sliding is measured on: each foot's heel and toe.
const FOOT_POINTS: [BodyJoint; 4] = [BodyJoint::LeftHeel, BodyJoint::LeftToe, BodyJoint::RightHeel, BodyJoint::RightToe];

/// Highest speed of a truth foot point that still counts as contact (m/s): WHAM/GVHMR's
/// 1 cm/frame at their 30 fps.
const CONTACT_SPEED_M_PER_S: f64 = 0.3;

/// Per frame step t−1 → t (index t − 1) and foot point, whether the truth's point is in
/// contact: it moved less than `CONTACT_SPEED_M_PER_S` over that step (WHAM/GVHMR's test).
fn truth_contacts(gt: &[Vec<Vector3<f64>>], fps: f64) -> Vec<[bool; 4]> {
    gt.windows(2).map(|w| FOOT_POINTS.map(|j| (w[1][j.index()] - w[0][j.index()]).norm() * fps < CONTACT_SPEED_M_PER_S)).collect()
}

/// Mean 3D step (m/frame) of the foot points of `joints` over the steps where the truth's
/// point is in contact (WHAM/GVHMR's foot sliding).
fn sliding(joints: &[Vec<Vector3<f64>>], contacts: &[[bool; 4]]) -> f64 {
    let (mut slide, mut n) = (0.0, 0usize);
    for (w, c) in joints.windows(2).zip(contacts) {
        for (k, j) in FOOT_POINTS.iter().enumerate() {
            if c[k] {
                slide += (w[1][j.index()] - w[0][j.index()]).norm();
                n += 1;
            }
        }
    }
    slide / n.max(1) as f64
}

/// Every metric of `est` against `gt` (same frames and rate).
pub fn measure(gt: &HumanMotion, est: &HumanMotion) -> ReconMetrics {
    let n = gt.n_frames.min(est.n_frames);
    let g: Vec<Vec<Vector3<f64>>> = (0..n).map(|f| joints(gt, f)).collect();
    let e: Vec<Vec<Vector3<f64>>> = (0..n).map(|f| joints(est, f)).collect();
    let (mut w, mut wa, mut chunks) = (0.0, 0.0, 0usize);
    let mut start = 0;
    while start + 2 <= n {
        let end = (start + 100).min(n);
        let flat = |v: &[Vec<Vector3<f64>>]| -> Vec<Vector3<f64>> { v.iter().flatten().copied().collect() };
        let (r2, t2) = rigid_align(&flat(&e[start..start + 2]), &flat(&g[start..start + 2]));
        let (ra, ta) = rigid_align(&flat(&e[start..end]), &flat(&g[start..end]));
        w += mpjpe(&e[start..end], &g[start..end], &r2, &t2);
        wa += mpjpe(&e[start..end], &g[start..end], &ra, &ta);
        chunks += 1;
        start = end;
    }
    let root = |v: &[Vec<Vector3<f64>>]| -> Vec<Vector3<f64>> { v.iter().map(|j| j[BodyJoint::Pelvis.index()]).collect() };
    let (re, rg) = (root(&e), root(&g));
    let (r, t) = rigid_align(&re, &rg);
    let path: f64 = rg.windows(2).map(|p| (p[1] - p[0]).norm()).sum();
    let root_err = re.iter().zip(&rg).map(|(a, b)| (r * a + t - b).norm()).sum::<f64>() / n.max(1) as f64;
    let contacts = truth_contacts(&g, gt.fps);
    let soles = [BodyJoint::LeftHeel, BodyJoint::LeftToe, BodyJoint::RightHeel, BodyJoint::RightToe];
    let pen = (0..n).map(|f| soles.iter().map(|j| e[f][j.index()].z).fold(f64::INFINITY, f64::min).min(0.0).abs()).sum::<f64>() / n.max(1) as f64;
    ReconMetrics {
        w_mpjpe100_mm: 1000.0 * w / chunks.max(1) as f64,
        wa_mpjpe100_mm: 1000.0 * wa / chunks.max(1) as f64,
        rte_percent: 100.0 * root_err / path.max(1e-9),
        jitter_10m_s3: jitter(&e, est.fps) / 10.0,
        truth_jitter_10m_s3: jitter(&g, gt.fps) / 10.0,
        foot_sliding_mm_per_frame: 1000.0 * sliding(&e, &contacts),
        truth_foot_sliding_mm_per_frame: 1000.0 * sliding(&g, &contacts),
        penetration_mean_mm: 1000.0 * pen,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    #[test]
    fn kabsch_recovers_a_known_rigid_motion() {
        let a: Vec<Vector3<f64>> = (0..10).map(|i| Vector3::new(i as f64, (i * i) as f64 * 0.1, (i as f64).sin())).collect();
        let r = Rotation3::from_euler_angles(0.3, -0.2, 1.1);
        let t = Vector3::new(1.0, -2.0, 0.5);
        let b: Vec<Vector3<f64>> = a.iter().map(|p| r * p + t).collect();
        let (rr, tt) = rigid_align(&a, &b);
        assert!((rr - r.matrix()).norm() < 1e-9 && (tt - t).norm() < 1e-9);
    }
}
