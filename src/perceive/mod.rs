//! Perception: per-frame people in the camera frame. `perceiver::run` streams a video through a
//! `PoseBackend` (mediapipe by default, sam3d, dump) into `Observations` (one type and one file
//! for every backend); `place_in_camera` puts metric landmarks in the camera by reprojection.

mod camera_placement;
mod dump_pose;
mod keypoint_set;
mod mediapipe_pose;
mod observations;
mod perceive_error;
mod perceiver;
mod pose_backend;
mod sam3d_pose;
mod track_overlay;

pub use camera_placement::{Intrinsics, Placement, place_in_camera};
pub use dump_pose::{DumpPose, from_sam3d_sequence};
pub use keypoint_set::{KeypointSet, MEDIAPIPE33_NAMES};
pub use mediapipe_pose::MediapipePose;
pub use observations::{FrameObservation, OBSERVATIONS_VERSION, Observations, PersonObservation, is_observations_file};
pub use perceive_error::PerceiveError;
pub use perceiver::{Perceived, intrinsics_for, run};
pub use pose_backend::{BACKENDS, PoseBackend};
pub use sam3d_pose::{Sam3dPose, observation_from_sam3d};
pub use track_overlay::{TrackOverlay, assign_tracks};
