//! Rig kinematics on a [`Skeleton`]: local rotations and bone offsets recovered from observed
//! global rotations and positions, and forward kinematics back.
//!
//! Local rotation L_j = R_parentᵀ·R_j; bone offset o_j = R_parentᵀ·(p_j − p_parent);
//! FK: R_j = R_parent·L_j, p_j = p_parent + R_parent·o_j (roots keep their world pose).

use nalgebra::{UnitQuaternion, Vector3};

use super::Skeleton;

/// One frame of a rig in local form.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalPose {
    /// parent_from_joint rotation (world_from_joint for roots).
    pub local_rotations: Vec<UnitQuaternion<f64>>,
    /// Joint origin in the parent joint's frame (world position for roots).
    pub offsets: Vec<Vector3<f64>>,
}

/// Recovers local rotations and bone offsets from world positions and rotations of one frame.
pub fn local_pose(skeleton: &Skeleton, positions: &[Vector3<f64>], rotations: &[UnitQuaternion<f64>]) -> LocalPose {
    let n = skeleton.len();
    let mut local_rotations = Vec::with_capacity(n);
    let mut offsets = Vec::with_capacity(n);
    for j in 0..n {
        match skeleton.parents[j] {
            None => {
                local_rotations.push(rotations[j]);
                offsets.push(positions[j]);
            }
            Some(p) => {
                let inv = rotations[p].inverse();
                local_rotations.push(inv * rotations[j]);
                offsets.push(inv * (positions[j] - positions[p]));
            }
        }
    }
    LocalPose { local_rotations, offsets }
}

/// Forward kinematics: world positions and rotations from a local pose.
pub fn forward(skeleton: &Skeleton, pose: &LocalPose) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>) {
    let n = skeleton.len();
    let mut positions = Vec::with_capacity(n);
    let mut rotations: Vec<UnitQuaternion<f64>> = Vec::with_capacity(n);
    for j in 0..n {
        match skeleton.parents[j] {
            None => {
                positions.push(pose.offsets[j]);
                rotations.push(pose.local_rotations[j]);
            }
            Some(p) => {
                let rp = rotations[p];
                positions.push(positions[p] + rp * pose.offsets[j]);
                rotations.push(rp * pose.local_rotations[j]);
            }
        }
    }
    (positions, rotations)
}
