//! The rig a position-only motion is smoothed in: per frame the root position and, per
//! non-root joint, the world rotation of the bone that ends there, p_j = p_parent + R_j·o_j with a
//! fixed offset o_j = L_j·d_j (L_j the median bone length, d_j its first-frame direction).
//! Fitting aims each bone from its rebuilt parent at the observed joint (length errors do not
//! add up down the chain) and carries its rotation from frame to frame by the smallest turn that meets the
//! observed direction (parallel transport), so its twist stays continuous.

use nalgebra::{UnitQuaternion, Vector3};

use crate::body::Skeleton;

/// A rig over a skeleton with one root.
#[derive(Debug, Clone)]
pub struct BoneRig {
    pub parents: Vec<Option<usize>>,
    pub root: usize,
    /// o_j per joint (zero for the root).
    pub offsets: Vec<Vector3<f64>>,
    /// Per joint, the bones from the root down to it (its own last; empty for the root).
    pub chains: Vec<Vec<usize>>,
}

/// One frame: the root's position and each joint's bone rotation (identity for the root).
#[derive(Debug, Clone, PartialEq)]
pub struct RigPose {
    pub root: Vector3<f64>,
    pub rotations: Vec<UnitQuaternion<f64>>,
}

impl BoneRig {
    /// Fits the rig to per-frame positions (`frames[t][j]`); `None` when the skeleton has no
    /// single root or a bone has zero length throughout.
    pub fn fit(skeleton: &Skeleton, frames: &[Vec<Vector3<f64>>]) -> Option<(Self, Vec<RigPose>)> {
        let n = skeleton.len();
        let roots: Vec<usize> = (0..n).filter(|j| skeleton.parents[*j].is_none()).collect();
        let [root] = roots[..] else { return None };
        let mut chains = vec![Vec::new(); n];
        for j in 0..n {
            if let Some(p) = skeleton.parents[j] {
                let mut c = chains[p].clone();
                c.push(j);
                chains[j] = c;
            }
        }
        let bone = |t: usize, j: usize| skeleton.parents[j].map(|p| frames[t][j] - frames[t][p]).unwrap_or_else(Vector3::zeros);
        let mut offsets = vec![Vector3::zeros(); n];
        for j in 0..n {
            if j == root {
                continue;
            }
            let mut lengths: Vec<f64> = (0..frames.len()).map(|t| bone(t, j).norm()).collect();
            let length = crate::body::median(&mut lengths).unwrap_or(0.0);
            let dir = (0..frames.len()).map(|t| bone(t, j)).find(|b| b.norm() > 1e-9)?;
            if length <= 1e-9 {
                return None;
            }
            offsets[j] = dir.normalize() * length;
        }
        let rig = Self { parents: skeleton.parents.clone(), root, offsets, chains };
        let mut poses: Vec<RigPose> = Vec::with_capacity(frames.len());
        for t in 0..frames.len() {
            // each bone aims from its rebuilt parent at the observed joint, so a bone's length
            // error stays at its own joint instead of adding up down the chain
            let mut rotations = Vec::with_capacity(n);
            let mut rebuilt = vec![Vector3::zeros(); n];
            for j in 0..n {
                let prev = poses.last().map(|p: &RigPose| p.rotations[j]).unwrap_or_else(UnitQuaternion::identity);
                let Some(parent) = skeleton.parents[j] else {
                    rebuilt[j] = frames[t][j];
                    rotations.push(prev);
                    continue;
                };
                let aim = frames[t][j] - rebuilt[parent];
                let now = prev * rig.offsets[j];
                let r = if aim.norm() < 1e-9 { prev } else { UnitQuaternion::rotation_between(&now, &aim).map(|turn| turn * prev).unwrap_or(prev) };
                rebuilt[j] = rebuilt[parent] + r * rig.offsets[j];
                rotations.push(r);
            }
            poses.push(RigPose { root: frames[t][root], rotations });
        }
        Some((rig, poses))
    }

    /// World positions of every joint.
    pub fn positions(&self, pose: &RigPose) -> Vec<Vector3<f64>> {
        let n = self.parents.len();
        let mut p = vec![Vector3::zeros(); n];
        for j in 0..n {
            p[j] = match self.parents[j] {
                None => pose.root,
                Some(parent) => p[parent] + pose.rotations[j] * self.offsets[j],
            };
        }
        p
    }

    /// World bone vectors b_j = R_j·o_j (zero for the root): ∂p_i/∂δ_j = −[b_j]× for j in i's chain.
    pub fn bone_vectors(&self, pose: &RigPose) -> Vec<Vector3<f64>> {
        (0..self.parents.len()).map(|j| pose.rotations[j] * self.offsets[j]).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fitting_then_forward_reproduces_positions_with_fixed_bones() {
        let (skeleton, _) = crate::body::BodyJoint::skeleton();
        // a rigid body walking and turning: every bone keeps its length
        let frames: Vec<Vec<Vector3<f64>>> = (0..20)
            .map(|t| {
                let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.1 * t as f64);
                crate::body::test_pose(0.0, 0.4).iter().map(|p| turn * p + Vector3::new(0.03 * t as f64, 0.0, 0.0)).collect()
            })
            .collect();
        let (rig, poses) = BoneRig::fit(&skeleton, &frames).expect("fits");
        for (t, pose) in poses.iter().enumerate() {
            let p = rig.positions(pose);
            for j in 0..p.len() {
                assert!((p[j] - frames[t][j]).norm() < 1e-9, "frame {t} joint {j}: {} vs {}", p[j], frames[t][j]);
            }
        }
    }
}
