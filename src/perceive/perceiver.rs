//! The perception stage: decode a video frame by frame, hand each frame to the pose backend,
//! collect every frame's people. Frames are streamed (one held at a time).

use std::path::Path;
use std::time::Instant;

use super::{DumpPose, Intrinsics, MediapipePose, Observations, PerceiveError, PoseBackend, Sam3dPose, BACKENDS, FrameObservation};
use crate::config::PerceiveSection;
use crate::io::{Sam3dSequence, VideoInfo, VideoReader};
use crate::project::ProjectPaths;

/// What perception produced, and where its time went.
pub struct Perceived {
    pub info: VideoInfo,
    pub observations: Observations,
    /// The sam3d backend's raw 3DB outputs (the real schema), for `sam3d_sequence.npz`.
    pub sam3d_sequence: Option<Sam3dSequence>,
    /// Wall time waiting for decoded frames and inside the backend (s).
    pub decode_s: f64,
    pub backend_s: f64,
}

/// The intrinsics a run uses: `focal_px` when set, else f = √(W² + H²); principal point centred.
pub fn intrinsics_for(info: &VideoInfo, cfg: &PerceiveSection) -> Intrinsics {
    let mut k = Intrinsics::from_frame_size(info.width, info.height);
    if cfg.focal_px > 0.0 {
        k.focal_px = cfg.focal_px;
    }
    k
}

enum Backend {
    Mediapipe(MediapipePose),
    Sam3d(Sam3dPose),
    Dump(DumpPose),
}

impl Backend {
    fn as_dyn(&mut self) -> &mut dyn PoseBackend {
        match self {
            Backend::Mediapipe(b) => b,
            Backend::Sam3d(b) => b,
            Backend::Dump(b) => b,
        }
    }
}

fn open_backend(paths: &ProjectPaths, cfg: &PerceiveSection, info: &VideoInfo, k: Intrinsics) -> Result<Backend, PerceiveError> {
    match cfg.backend.as_str() {
        "mediapipe" => Ok(Backend::Mediapipe(MediapipePose::open(paths, cfg, k, info.path.clone())?)),
        "sam3d" => Ok(Backend::Sam3d(Sam3dPose::open(paths, cfg, info.path.clone())?)),
        "dump" => {
            if cfg.observations.is_empty() {
                return Err(PerceiveError::DumpMissing);
            }
            let dump = DumpPose::open(Path::new(&cfg.observations))?;
            dump.check_frames(info.frame_count())?;
            Ok(Backend::Dump(dump))
        }
        other => Err(PerceiveError::UnknownBackend { name: other.to_string(), valid: BACKENDS.join(", ") }),
    }
}

/// Runs the backend on every frame of `video`; `progress(done, total)` after each frame.
pub fn run(video: &Path, cfg: &PerceiveSection, paths: &ProjectPaths, progress: &mut dyn FnMut(usize, usize)) -> Result<Perceived, PerceiveError> {
    let mut reader = VideoReader::open(video)?;
    let info = reader.info.clone();
    let k = intrinsics_for(&info, cfg);
    let mut backend = open_backend(paths, cfg, &info, k)?;
    let total = info.frame_count();
    let (mut decode_s, mut backend_s) = (0.0, 0.0);
    let mut frames = Vec::with_capacity(total);
    loop {
        let t0 = Instant::now();
        let Some(frame) = reader.next_frame()? else { break };
        let t1 = Instant::now();
        let people = backend.as_dyn().observe(&frame)?;
        backend_s += t1.elapsed().as_secs_f64();
        decode_s += (t1 - t0).as_secs_f64();
        frames.push(FrameObservation { time_s: frame.time_s, people });
        progress(frames.len(), total);
    }
    if frames.len() < total {
        return Err(PerceiveError::Video(crate::io::IoError::Frame {
            path: video.to_path_buf(),
            frame: frames.len(),
            reason: format!("the video ends after {} of the {total} frames its index lists; it may be truncated; fix: re-encode or re-download it", frames.len()),
        }));
    }
    let keypoint_set = backend.as_dyn().keypoint_set();
    let backend_name = backend.as_dyn().name().to_string();
    let (intrinsics, sam3d_sequence) = match backend {
        Backend::Dump(d) => (d.observations.intrinsics, None),
        Backend::Sam3d(s) => {
            let seq = Sam3dSequence { fps: info.fps, n_frames: frames.len(), image_width_px: info.width, image_height_px: info.height, detections: s.detections };
            (k, Some(seq))
        }
        Backend::Mediapipe(_) => (k, None),
    };
    let observations = Observations { backend: backend_name, keypoint_set, intrinsics, image_width_px: info.width, image_height_px: info.height, fps: info.fps, frames };
    Ok(Perceived { info, observations, sam3d_sequence, decode_s, backend_s })
}
