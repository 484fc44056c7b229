//! The keypoint sets a pose backend emits, their names, and how each maps onto the canonical
//! body joints (`body::BodyJoint`).

use nalgebra::Vector3;

use crate::body::BodyJoint;

/// A backend's native keypoints. Stored in observation files by `code()`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum KeypointSet {
    /// mediapipe Pose's 33 landmarks (BlazePose topology).
    Mediapipe33,
    /// SAM 3D Body's MHR70 keypoints.
    Mhr70,
    /// The 21 canonical joints themselves (`BodyJoint::ALL` order): synthetic observations
    /// made from mocap (`mimic bench recon`).
    Canonical21,
}

/// mediapipe Pose landmark names in index order.
pub const MEDIAPIPE33_NAMES: [&str; 33] = [
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye", "right_eye_outer",
    "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder", "right_shoulder", "left_elbow",
    "right_elbow", "left_wrist", "right_wrist", "left_pinky", "right_pinky", "left_index", "right_index",
    "left_thumb", "right_thumb", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
    "left_heel", "right_heel", "left_foot_index", "right_foot_index",
];

/// Bones drawn in overlays (mediapipe indices).
pub const MEDIAPIPE33_BONES: [(usize, usize); 18] = [
    (11, 12), (11, 13), (13, 15), (12, 14), (14, 16), (11, 23), (12, 24), (23, 24), (23, 25), (25, 27),
    (27, 29), (29, 31), (27, 31), (24, 26), (26, 28), (28, 30), (30, 32), (28, 32),
];

/// Bones drawn in overlays (MHR70 indices: body only).
pub const MHR70_BONES: [(usize, usize); 18] = [
    (5, 6), (5, 7), (7, 62), (6, 8), (8, 41), (5, 9), (6, 10), (9, 10), (9, 11), (11, 13), (13, 17),
    (13, 15), (17, 15), (10, 12), (12, 14), (14, 20), (14, 18), (20, 18),
];

/// Bones drawn in overlays (canonical indices: the canonical tree).
pub const CANONICAL21_BONES: [(usize, usize); 20] =
    [(0, 1), (1, 2), (2, 3), (3, 4), (0, 5), (0, 6), (5, 7), (6, 8), (7, 9), (8, 10), (9, 11), (10, 12), (9, 13), (10, 14), (2, 15), (2, 16), (15, 17), (16, 18), (17, 19), (18, 20)];
/// Identity indices (each canonical joint is its own keypoint).
const CANONICAL21_INDEX: [usize; 21] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20];

/// How a canonical joint is made from native keypoints: the mean of `Mean`, or a point on the
/// segment a→b at fraction t (for spine and chest, which neither set has).
enum Source {
    Mean(&'static [usize]),
    Between { a: &'static [usize], b: &'static [usize], t: f64 },
}

impl KeypointSet {
    pub const ALL: [KeypointSet; 3] = [KeypointSet::Mediapipe33, KeypointSet::Mhr70, KeypointSet::Canonical21];

    pub fn code(self) -> i64 {
        match self {
            KeypointSet::Mediapipe33 => 1,
            KeypointSet::Mhr70 => 2,
            KeypointSet::Canonical21 => 3,
        }
    }

    pub fn from_code(code: i64) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.code() == code)
    }

    pub fn name(self) -> &'static str {
        match self {
            KeypointSet::Mediapipe33 => "mediapipe33",
            KeypointSet::Mhr70 => "mhr70",
            KeypointSet::Canonical21 => "canonical21",
        }
    }

    pub fn count(self) -> usize {
        match self {
            KeypointSet::Mediapipe33 => 33,
            KeypointSet::Mhr70 => 70,
            KeypointSet::Canonical21 => BodyJoint::ALL.len(),
        }
    }

    pub fn bones(self) -> &'static [(usize, usize)] {
        match self {
            KeypointSet::Mediapipe33 => &MEDIAPIPE33_BONES,
            KeypointSet::Mhr70 => &MHR70_BONES,
            KeypointSet::Canonical21 => &CANONICAL21_BONES,
        }
    }

    /// Canonical joints (in `BodyJoint::ALL` order) from one person's native keypoints.
    /// Pelvis = mid-hips, neck = mid-shoulders, head = mid-ears; spine and chest at 1/3 and 2/3
    /// of the pelvis→neck segment; heels and toes as the sets name them (mediapipe's toe is
    /// `foot_index`, MHR70's the mean of the big and small toe tips).
    pub fn canonical(self, keypoints: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
        BodyJoint::ALL
            .iter()
            .map(|&j| match self.source(j) {
                Source::Mean(ix) => mean(keypoints, ix),
                Source::Between { a, b, t } => {
                    let (pa, pb) = (mean(keypoints, a), mean(keypoints, b));
                    pa + (pb - pa) * t
                }
            })
            .collect()
    }

    fn source(self, joint: BodyJoint) -> Source {
        use BodyJoint::*;
        use Source::*;
        match self {
            KeypointSet::Mediapipe33 => match joint {
                Pelvis => Mean(&[23, 24]),
                Spine => Between { a: &[23, 24], b: &[11, 12], t: 1.0 / 3.0 },
                Chest => Between { a: &[23, 24], b: &[11, 12], t: 2.0 / 3.0 },
                Neck => Mean(&[11, 12]),
                Head => Mean(&[7, 8]),
                LeftHip => Mean(&[23]),
                RightHip => Mean(&[24]),
                LeftKnee => Mean(&[25]),
                RightKnee => Mean(&[26]),
                LeftAnkle => Mean(&[27]),
                RightAnkle => Mean(&[28]),
                LeftHeel => Mean(&[29]),
                RightHeel => Mean(&[30]),
                LeftToe => Mean(&[31]),
                RightToe => Mean(&[32]),
                LeftShoulder => Mean(&[11]),
                RightShoulder => Mean(&[12]),
                LeftElbow => Mean(&[13]),
                RightElbow => Mean(&[14]),
                LeftWrist => Mean(&[15]),
                RightWrist => Mean(&[16]),
            },
            KeypointSet::Canonical21 => Mean(&CANONICAL21_INDEX[joint as usize..joint as usize + 1]),
            KeypointSet::Mhr70 => match joint {
                Pelvis => Mean(&[9, 10]),
                Spine => Between { a: &[9, 10], b: &[69], t: 1.0 / 3.0 },
                Chest => Between { a: &[9, 10], b: &[69], t: 2.0 / 3.0 },
                Neck => Mean(&[69]),
                Head => Mean(&[3, 4]),
                LeftHip => Mean(&[9]),
                RightHip => Mean(&[10]),
                LeftKnee => Mean(&[11]),
                RightKnee => Mean(&[12]),
                LeftAnkle => Mean(&[13]),
                RightAnkle => Mean(&[14]),
                LeftHeel => Mean(&[17]),
                RightHeel => Mean(&[20]),
                LeftToe => Mean(&[15, 16]),
                RightToe => Mean(&[18, 19]),
                LeftShoulder => Mean(&[5]),
                RightShoulder => Mean(&[6]),
                LeftElbow => Mean(&[7]),
                RightElbow => Mean(&[8]),
                LeftWrist => Mean(&[62]),
                RightWrist => Mean(&[41]),
            },
        }
    }
}

fn mean(points: &[Vector3<f64>], ix: &[usize]) -> Vector3<f64> {
    ix.iter().map(|&i| points[i]).sum::<Vector3<f64>>() / ix.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_canonical_joint_comes_from_named_keypoints_of_the_same_side() {
        let names = MEDIAPIPE33_NAMES;
        for set in KeypointSet::ALL {
            // each keypoint at x = its index: a joint's x tells which keypoints made it
            let points: Vec<Vector3<f64>> = (0..set.count()).map(|i| Vector3::new(i as f64, 0.0, 0.0)).collect();
            let joints = set.canonical(&points);
            assert_eq!(joints.len(), BodyJoint::ALL.len());
            if set == KeypointSet::Mediapipe33 {
                for (j, p) in BodyJoint::ALL.iter().zip(&joints) {
                    if let Source::Mean(&[i]) = set.source(*j) {
                        assert_eq!(names[i], j.name().replace("toe", "foot_index"), "{j:?}");
                        assert_eq!(p.x, i as f64);
                    }
                }
            }
        }
    }
}
