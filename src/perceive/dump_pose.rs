//! The `dump` backend: people read from a file made earlier, a `mimic.observations` file (any
//! backend's) or a `mimic.sam3d_sequence` (3DB run elsewhere, e.g. by tools/sam3d_dump.py).

use std::path::{Path, PathBuf};

use super::sam3d_pose::observation_from_sam3d;
use super::{FrameObservation, Intrinsics, KeypointSet, Observations, PerceiveError, PersonObservation, PoseBackend, is_observations_file};
use crate::io::{Sam3dSequence, VideoFrame};

pub struct DumpPose {
    pub observations: Observations,
    path: PathBuf,
}

impl DumpPose {
    pub fn open(path: &Path) -> Result<Self, PerceiveError> {
        let observations = if is_observations_file(path) { Observations::read(path)? } else { from_sam3d_sequence(&Sam3dSequence::read(path)?) };
        Ok(Self { observations, path: path.to_path_buf() })
    }

    /// Checks the file covers a video of `frames` frames.
    pub fn check_frames(&self, frames: usize) -> Result<(), PerceiveError> {
        let held = self.observations.frames.len();
        if held != frames {
            return Err(PerceiveError::Dump {
                path: self.path.clone(),
                reason: format!("holds {held} frames, the video has {frames}; fix: pass the file made from this video"),
            });
        }
        Ok(())
    }
}

/// A 3DB sequence as observations (MHR70 keypoints). Frame times are index / fps, as the
/// sequence stores them; intrinsics are the file's focal length where given, else √(W² + H²).
pub fn from_sam3d_sequence(seq: &Sam3dSequence) -> Observations {
    let mut intrinsics = Intrinsics::from_frame_size(seq.image_width_px, seq.image_height_px);
    if let Some(f) = seq.detections.iter().find_map(|d| d.person.focal_length()) {
        intrinsics.focal_px = f;
    }
    let mut frames: Vec<FrameObservation> = (0..seq.n_frames).map(|i| FrameObservation { time_s: i as f64 / seq.fps, people: Vec::new() }).collect();
    for d in &seq.detections {
        let mut o = observation_from_sam3d(&d.person);
        o.track_id = d.track_id;
        frames[d.frame_index].people.push(o);
    }
    Observations {
        backend: "sam3d".into(),
        keypoint_set: KeypointSet::Mhr70,
        intrinsics,
        image_width_px: seq.image_width_px,
        image_height_px: seq.image_height_px,
        fps: seq.fps,
        frames,
    }
}

impl PoseBackend for DumpPose {
    fn name(&self) -> &'static str {
        "dump"
    }

    fn keypoint_set(&self) -> KeypointSet {
        self.observations.keypoint_set
    }

    fn observe(&mut self, frame: &VideoFrame) -> Result<Vec<PersonObservation>, PerceiveError> {
        let people = self.observations.frames.get(frame.index).map(|f| f.people.clone());
        people.ok_or_else(|| PerceiveError::Dump { path: self.path.clone(), reason: format!("has no frame {}", frame.index) })
    }
}
