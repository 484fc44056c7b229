//! Readers for the holosoma demo data: OMOMO clips (`torch.save` tensors whose columns 162:318
//! are 52 SMPL-H joint positions) and the climbing sequences (`.npy`, (T, 53, 3)). Both are
//! world joint positions, Z up, metres, without rotations and without a stored frame rate
//! (`input.omomo_fps`, `input.npy_fps`). The joint orders are holosoma's (its `data_type.py`);
//! the trees were checked on the files: every parent–child distance is constant to < 1e-7 m.

use std::path::Path;

use nalgebra::Vector3;

use super::IoError;
use super::np_array::NpArray;
use crate::body::{BodyJoint, CanonicalMap, HumanMotion, Skeleton};

/// First column of the joint positions in an OMOMO tensor row.
pub const OMOMO_JOINT_COLUMN: usize = 162;

const FINGERS_SMPLH: [&str; 5] = ["Index", "Middle", "Pinky", "Ring", "Thumb"];
const FINGERS_MOCAP: [&str; 5] = ["Thumb", "Index", "Middle", "Ring", "Pinky"];

fn push(names: &mut Vec<String>, parents: &mut Vec<Option<usize>>, name: String, parent: Option<usize>) -> usize {
    names.push(name);
    parents.push(parent);
    names.len() - 1
}

/// Three-joint chains for each finger, all children of `wrist`.
fn fingers(names: &mut Vec<String>, parents: &mut Vec<Option<usize>>, prefix: &str, order: &[&str; 5], wrist: usize) {
    for f in order {
        let mut parent = wrist;
        for k in 1..=3 {
            parent = push(names, parents, format!("{prefix}{f}{k}"), Some(parent));
        }
    }
}

/// The 52-joint SMPL-H skeleton in holosoma's demo order (legs first, then trunk, arms, fingers).
pub fn smplh_demo_skeleton() -> Skeleton {
    let (mut n, mut p) = (Vec::new(), Vec::new());
    let pelvis = push(&mut n, &mut p, "Pelvis".into(), None);
    for s in ["L", "R"] {
        let mut parent = pelvis;
        for j in ["Hip", "Knee", "Ankle", "Toe"] {
            parent = push(&mut n, &mut p, format!("{s}_{j}"), Some(parent));
        }
    }
    let torso = push(&mut n, &mut p, "Torso".into(), Some(pelvis));
    let spine = push(&mut n, &mut p, "Spine".into(), Some(torso));
    let chest = push(&mut n, &mut p, "Chest".into(), Some(spine));
    let neck = push(&mut n, &mut p, "Neck".into(), Some(chest));
    push(&mut n, &mut p, "Head".into(), Some(neck));
    for s in ["L", "R"] {
        let mut parent = chest;
        for j in ["Thorax", "Shoulder", "Elbow", "Wrist"] {
            parent = push(&mut n, &mut p, format!("{s}_{j}"), Some(parent));
        }
        fingers(&mut n, &mut p, &format!("{s}_"), &FINGERS_SMPLH, parent);
    }
    Skeleton::new(n, p).expect("static tree is parent-first")
}

/// The 53-joint skeleton of the climbing sequences (Mixamo-style names; `*FootMod` duplicates the foot).
pub fn climb_skeleton() -> Skeleton {
    let (mut n, mut p) = (Vec::new(), Vec::new());
    let hips = push(&mut n, &mut p, "Hips".into(), None);
    let spine = push(&mut n, &mut p, "Spine".into(), Some(hips));
    let spine1 = push(&mut n, &mut p, "Spine1".into(), Some(spine));
    let neck = push(&mut n, &mut p, "Neck".into(), Some(spine1));
    push(&mut n, &mut p, "Head".into(), Some(neck));
    for s in ["Left", "Right"] {
        let mut parent = spine1;
        for j in ["Shoulder", "Arm", "ForeArm", "Hand"] {
            parent = push(&mut n, &mut p, format!("{s}{j}"), Some(parent));
        }
        fingers(&mut n, &mut p, &format!("{s}Hand"), &FINGERS_MOCAP, parent);
    }
    let mut feet = Vec::new();
    for s in ["Left", "Right"] {
        let mut parent = hips;
        for j in ["UpLeg", "Leg", "Foot", "ToeBase"] {
            parent = push(&mut n, &mut p, format!("{s}{j}"), Some(parent));
            if j == "Foot" {
                feet.push(parent);
            }
        }
    }
    for (s, foot) in ["Left", "Right"].iter().zip(feet) {
        push(&mut n, &mut p, format!("{s}FootMod"), Some(foot));
    }
    Skeleton::new(n, p).expect("static tree is parent-first")
}

fn smplh_canonical(sk: &Skeleton) -> CanonicalMap {
    use BodyJoint::*;
    let pairs = [
        (Pelvis, "Pelvis"), (Spine, "Torso"), (Chest, "Chest"), (Neck, "Neck"), (Head, "Head"),
        (LeftHip, "L_Hip"), (RightHip, "R_Hip"), (LeftKnee, "L_Knee"), (RightKnee, "R_Knee"),
        (LeftAnkle, "L_Ankle"), (RightAnkle, "R_Ankle"), (LeftToe, "L_Toe"), (RightToe, "R_Toe"),
        (LeftShoulder, "L_Shoulder"), (RightShoulder, "R_Shoulder"), (LeftElbow, "L_Elbow"),
        (RightElbow, "R_Elbow"), (LeftWrist, "L_Wrist"), (RightWrist, "R_Wrist"),
    ];
    CanonicalMap::from_names(sk, &pairs).expect("static names exist")
}

fn climb_canonical(sk: &Skeleton) -> CanonicalMap {
    use BodyJoint::*;
    let pairs = [
        (Pelvis, "Hips"), (Spine, "Spine"), (Chest, "Spine1"), (Neck, "Neck"), (Head, "Head"),
        (LeftHip, "LeftUpLeg"), (RightHip, "RightUpLeg"), (LeftKnee, "LeftLeg"), (RightKnee, "RightLeg"),
        (LeftAnkle, "LeftFoot"), (RightAnkle, "RightFoot"), (LeftToe, "LeftToeBase"), (RightToe, "RightToeBase"),
        (LeftShoulder, "LeftArm"), (RightShoulder, "RightArm"), (LeftElbow, "LeftForeArm"),
        (RightElbow, "RightForeArm"), (LeftWrist, "LeftHand"), (RightWrist, "RightHand"),
    ];
    CanonicalMap::from_names(sk, &pairs).expect("static names exist")
}

fn motion(skeleton: Skeleton, canonical: CanonicalMap, fps: f64, n_frames: usize, positions: Vec<Vector3<f64>>, kind: &str) -> HumanMotion {
    HumanMotion { skeleton, fps, n_frames, positions, rotations: None, canonical, kind: kind.into() }
}

/// An OMOMO clip: a (T, ≥318) tensor; columns 162:318 are 52 SMPL-H joints × (x, y, z).
pub fn read_omomo_pt(path: &Path, fps: f64) -> Result<HumanMotion, IoError> {
    let t = super::torch_tensor::read_torch_tensor(path)?;
    let end = OMOMO_JOINT_COLUMN + 52 * 3;
    if t.shape.len() != 2 || t.shape[1] < end {
        return Err(IoError::Content {
            path: path.to_path_buf(),
            reason: format!("tensor of shape {:?} is not an OMOMO clip (expected (frames, ≥{end}) with joints in columns {OMOMO_JOINT_COLUMN}:{end})", t.shape),
        });
    }
    let (frames, cols) = (t.shape[0], t.shape[1]);
    let mut positions = Vec::with_capacity(frames * 52);
    for f in 0..frames {
        let row = &t.data[f * cols + OMOMO_JOINT_COLUMN..f * cols + end];
        positions.extend(row.chunks_exact(3).map(|c| Vector3::new(c[0], c[1], c[2])));
    }
    let sk = smplh_demo_skeleton();
    let canonical = smplh_canonical(&sk);
    Ok(motion(sk, canonical, fps, frames, positions, "omomo"))
}

/// A (T, 53, 3) climbing sequence or a (T, 52, 3) SMPL-H array in holosoma's demo order.
pub fn read_joint_npy(path: &Path, fps: f64) -> Result<HumanMotion, IoError> {
    let file = std::fs::File::open(path).map_err(|e| IoError::Unreadable { path: path.to_path_buf(), reason: e.to_string() })?;
    let npy = npyz::NpyFile::new(std::io::BufReader::new(file))
        .map_err(|e| IoError::Content { path: path.to_path_buf(), reason: format!("not a .npy file ({e})") })?;
    let NpArray { shape, data } = super::np_array::read_npy(npy, path, "array")?;
    let (sk, canonical, kind) = match shape.as_slice() {
        [_, 53, 3] => {
            let sk = climb_skeleton();
            let c = climb_canonical(&sk);
            (sk, c, "holosoma_climb")
        }
        [_, 52, 3] => {
            let sk = smplh_demo_skeleton();
            let c = smplh_canonical(&sk);
            (sk, c, "smplh_joints")
        }
        _ => {
            return Err(IoError::Content {
                path: path.to_path_buf(),
                reason: format!("array of shape {shape:?} is not joint positions; valid: (frames, 53, 3) holosoma climb, (frames, 52, 3) SMPL-H in holosoma's order"),
            })
        }
    };
    let frames = shape[0];
    let positions = data.chunks_exact(3).map(|c| Vector3::new(c[0], c[1], c[2])).collect();
    Ok(motion(sk, canonical, fps, frames, positions, kind))
}
