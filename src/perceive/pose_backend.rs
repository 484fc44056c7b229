//! The one interface every pose backend implements: decoded frame in, people out.

use super::{KeypointSet, PerceiveError, PersonObservation};
use crate::io::VideoFrame;

/// A per-frame person detector and 3D pose estimator. Implementations: `MediapipePose` (the
/// offline CPU default), `Sam3dPose` (SAM 3D Body where it is installed), `DumpPose` (a file).
pub trait PoseBackend {
    /// The name users pass to `--backend`.
    fn name(&self) -> &'static str;
    fn keypoint_set(&self) -> KeypointSet;
    /// Every person in one frame, keypoints placed in the camera frame (OpenCV axes, metres).
    fn observe(&mut self, frame: &VideoFrame) -> Result<Vec<PersonObservation>, PerceiveError>;
}

/// Valid `--backend` names.
pub const BACKENDS: [&str; 3] = ["mediapipe", "sam3d", "dump"];
