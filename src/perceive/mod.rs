//! Perception: per-frame people in the camera frame. So far the placement of a person's metric
//! landmarks by reprojection (`camera_placement.rs`); the backends (mediapipe, 3DB) come next.

mod camera_placement;

pub use camera_placement::{Intrinsics, Placement, place_in_camera};
