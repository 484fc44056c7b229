//! The Momentum Human Rig's 127-joint tree (data owned by the project in `mhr127.tsv`) and its
//! mapping onto the canonical body joints.

use super::{BodyError, BodyJoint, CanonicalMap, Skeleton};

const MHR127_TSV: &str = include_str!("mhr127.tsv");

/// The 127-joint MHR skeleton.
pub fn skeleton() -> Skeleton {
    let mut names = Vec::with_capacity(127);
    let mut parents = Vec::with_capacity(127);
    for line in MHR127_TSV.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()) {
        let cols: Vec<&str> = line.split('\t').collect();
        names.push(cols[1].to_string());
        let p: i64 = cols[2].parse().expect("mhr127.tsv parent index");
        parents.push(if p < 0 { None } else { Some(p as usize) });
    }
    Skeleton::new(names, parents).expect("mhr127.tsv is a valid tree")
}

/// MHR joint names for each canonical joint (heels derived from ankle and ball).
pub const CANONICAL_NAMES: [(BodyJoint, &str); 19] = [
    (BodyJoint::Pelvis, "root"),
    (BodyJoint::Spine, "c_spine1"),
    (BodyJoint::Chest, "c_spine3"),
    (BodyJoint::Neck, "c_neck"),
    (BodyJoint::Head, "c_head"),
    (BodyJoint::LeftHip, "l_upleg"),
    (BodyJoint::RightHip, "r_upleg"),
    (BodyJoint::LeftKnee, "l_lowleg"),
    (BodyJoint::RightKnee, "r_lowleg"),
    (BodyJoint::LeftAnkle, "l_foot"),
    (BodyJoint::RightAnkle, "r_foot"),
    (BodyJoint::LeftToe, "l_ball"),
    (BodyJoint::RightToe, "r_ball"),
    (BodyJoint::LeftShoulder, "l_uparm"),
    (BodyJoint::RightShoulder, "r_uparm"),
    (BodyJoint::LeftElbow, "l_lowarm"),
    (BodyJoint::RightElbow, "r_lowarm"),
    (BodyJoint::LeftWrist, "l_wrist"),
    (BodyJoint::RightWrist, "r_wrist"),
];

pub fn canonical_map(skeleton: &Skeleton) -> Result<CanonicalMap, BodyError> {
    CanonicalMap::from_names(skeleton, &CANONICAL_NAMES)
}

/// Joints whose 3DB rotations are trustworthy (FACTS §1: wrist and finger rotations are stale
/// in "full" mode): everything except the wrists and the hand subtrees below them.
pub fn is_body_joint(skeleton: &Skeleton, joint: usize) -> bool {
    let mut j = Some(joint);
    while let Some(i) = j {
        let n = skeleton.names[i].as_str();
        if n == "l_wrist" || n == "r_wrist" || n == "l_wrist_twist" || n == "r_wrist_twist" {
            return false;
        }
        j = skeleton.parents[i];
    }
    true
}
