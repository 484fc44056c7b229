//! The canonical body-joint set every source maps onto, and how a source provides each joint.

use serde::Serialize;

/// The body joints used downstream (retargeting, contacts, metrics), independent of the source rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BodyJoint {
    Pelvis,
    Spine,
    Chest,
    Neck,
    Head,
    LeftHip,
    RightHip,
    LeftKnee,
    RightKnee,
    LeftAnkle,
    RightAnkle,
    LeftHeel,
    RightHeel,
    LeftToe,
    RightToe,
    LeftShoulder,
    RightShoulder,
    LeftElbow,
    RightElbow,
    LeftWrist,
    RightWrist,
}

impl BodyJoint {
    pub const ALL: [BodyJoint; 21] = [
        BodyJoint::Pelvis,
        BodyJoint::Spine,
        BodyJoint::Chest,
        BodyJoint::Neck,
        BodyJoint::Head,
        BodyJoint::LeftHip,
        BodyJoint::RightHip,
        BodyJoint::LeftKnee,
        BodyJoint::RightKnee,
        BodyJoint::LeftAnkle,
        BodyJoint::RightAnkle,
        BodyJoint::LeftHeel,
        BodyJoint::RightHeel,
        BodyJoint::LeftToe,
        BodyJoint::RightToe,
        BodyJoint::LeftShoulder,
        BodyJoint::RightShoulder,
        BodyJoint::LeftElbow,
        BodyJoint::RightElbow,
        BodyJoint::LeftWrist,
        BodyJoint::RightWrist,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    pub fn name(self) -> &'static str {
        match self {
            BodyJoint::Pelvis => "pelvis",
            BodyJoint::Spine => "spine",
            BodyJoint::Chest => "chest",
            BodyJoint::Neck => "neck",
            BodyJoint::Head => "head",
            BodyJoint::LeftHip => "left_hip",
            BodyJoint::RightHip => "right_hip",
            BodyJoint::LeftKnee => "left_knee",
            BodyJoint::RightKnee => "right_knee",
            BodyJoint::LeftAnkle => "left_ankle",
            BodyJoint::RightAnkle => "right_ankle",
            BodyJoint::LeftHeel => "left_heel",
            BodyJoint::RightHeel => "right_heel",
            BodyJoint::LeftToe => "left_toe",
            BodyJoint::RightToe => "right_toe",
            BodyJoint::LeftShoulder => "left_shoulder",
            BodyJoint::RightShoulder => "right_shoulder",
            BodyJoint::LeftElbow => "left_elbow",
            BodyJoint::RightElbow => "right_elbow",
            BodyJoint::LeftWrist => "left_wrist",
            BodyJoint::RightWrist => "right_wrist",
        }
    }
}

impl BodyJoint {
    /// The canonical tree's parent (pelvis is the root).
    pub fn parent(self) -> Option<BodyJoint> {
        use BodyJoint::*;
        Some(match self {
            Pelvis => return None,
            Spine | LeftHip | RightHip => Pelvis,
            Chest => Spine,
            Neck | LeftShoulder | RightShoulder => Chest,
            Head => Neck,
            LeftKnee => LeftHip,
            RightKnee => RightHip,
            LeftAnkle => LeftKnee,
            RightAnkle => RightKnee,
            LeftHeel | LeftToe => LeftAnkle,
            RightHeel | RightToe => RightAnkle,
            LeftElbow => LeftShoulder,
            RightElbow => RightShoulder,
            LeftWrist => LeftElbow,
            RightWrist => RightElbow,
        })
    }

    /// A skeleton of exactly the canonical joints (in `ALL` order) and its identity map: the
    /// rig of sources that give only canonical joints (video pose backends).
    pub fn skeleton() -> (super::Skeleton, CanonicalMap) {
        let names = Self::ALL.iter().map(|j| j.name().to_string()).collect();
        let parents = Self::ALL.iter().map(|j| j.parent().map(BodyJoint::index)).collect();
        let skeleton = super::Skeleton::new(names, parents).expect("the canonical tree is parent-first");
        let pairs: Vec<(BodyJoint, &str)> = Self::ALL.iter().map(|j| (*j, j.name())).collect();
        let map = CanonicalMap::from_names(&skeleton, &pairs).expect("every canonical name exists");
        (skeleton, map)
    }
}

/// Where a source gets one canonical joint from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointSource {
    /// A joint of the source skeleton.
    Joint(usize),
    /// Sources without a heel joint: the ankle dropped along the world vertical to the toe's
    /// height (exact for a flat foot; a documented approximation otherwise).
    HeelBelowAnkle { ankle: usize, toe: usize },
}

/// For each [`BodyJoint`] (by index), its source in the skeleton, if the source has it.
#[derive(Debug, Clone, PartialEq)]
pub struct CanonicalMap {
    pub sources: [Option<JointSource>; 21],
}

impl CanonicalMap {
    /// Builds a map from (canonical joint, source joint name) pairs; names must exist in `skeleton`.
    /// Heels not listed are derived from ankle and toe.
    pub fn from_names(
        skeleton: &super::Skeleton,
        pairs: &[(BodyJoint, &str)],
    ) -> Result<Self, super::BodyError> {
        let mut sources = [None; 21];
        for (joint, name) in pairs {
            sources[joint.index()] = Some(JointSource::Joint(skeleton.require(name)?));
        }
        for (heel, ankle, toe) in [
            (BodyJoint::LeftHeel, BodyJoint::LeftAnkle, BodyJoint::LeftToe),
            (BodyJoint::RightHeel, BodyJoint::RightAnkle, BodyJoint::RightToe),
        ] {
            if sources[heel.index()].is_none() {
                if let (Some(JointSource::Joint(a)), Some(JointSource::Joint(t))) =
                    (sources[ankle.index()], sources[toe.index()])
                {
                    sources[heel.index()] = Some(JointSource::HeelBelowAnkle { ankle: a, toe: t });
                }
            }
        }
        Ok(Self { sources })
    }

    pub fn get(&self, joint: BodyJoint) -> Option<JointSource> {
        self.sources[joint.index()]
    }
}

/// A test body (world, Z up, canonical order) standing at `x` on the floor, its left leg swung
/// forward by `swing` (−1…1) and the right one back, the arms the other way.
#[cfg(test)]
pub(crate) fn test_pose(x: f64, swing: f64) -> Vec<nalgebra::Vector3<f64>> {
    use BodyJoint::*;
    BodyJoint::ALL
        .iter()
        .map(|j| {
            let left = j.name().starts_with("left");
            let side = if left { 0.1 } else if j.name().starts_with("right") { -0.1 } else { 0.0 };
            let s = if left { swing } else { -swing };
            let (dx, z) = match j {
                Pelvis => (0.0, 0.95),
                Spine => (0.0, 1.1),
                Chest => (0.0, 1.3),
                Neck => (0.0, 1.5),
                Head => (0.0, 1.65),
                LeftHip | RightHip => (0.0, 0.92),
                LeftKnee | RightKnee => (0.02 + 0.1 * s, 0.5),
                LeftAnkle | RightAnkle => (0.2 * s, 0.08),
                LeftHeel | RightHeel => (0.2 * s - 0.05, 0.0),
                LeftToe | RightToe => (0.2 * s + 0.15, 0.0),
                LeftShoulder | RightShoulder => (0.0, 1.45),
                LeftElbow | RightElbow => (-0.1 * s, 1.15),
                LeftWrist | RightWrist => (-0.15 * s, 0.9),
            };
            let wide = if matches!(j, LeftShoulder | RightShoulder | LeftElbow | RightElbow | LeftWrist | RightWrist) { 1.8 } else { 1.0 };
            nalgebra::Vector3::new(x + dx, side * wide, z)
        })
        .collect()
}
