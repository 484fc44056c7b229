use std::path::PathBuf;

/// Why `mimic validate` could not run (exit 2): each names the file, the frame where it applies,
/// and the fix.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("{path}: no such file; fix: check the path")]
    Missing { path: PathBuf },
    #[error("{path}: no person found in any of its {frames} frames (backend {backend}); fix: check the clip shows a whole person, or lower --set perceive.min_detection_confidence")]
    NoPerson { path: PathBuf, frames: usize, backend: String },
    #[error("{path}: {frames} frame(s) is too short to smooth and validate (at least {min} needed); fix: give a longer clip")]
    TooShort { path: PathBuf, frames: usize, min: usize },
    #[error(transparent)]
    Io(#[from] crate::io::IoError),
    #[error(transparent)]
    Perceive(#[from] crate::perceive::PerceiveError),
    #[error(transparent)]
    Ground(#[from] crate::ground::GroundError),
    #[error("{path}: track {track}: {source}")]
    Retarget { path: PathBuf, track: usize, source: crate::retarget::RetargetError },
    #[error("{path}: track {track}: {source}")]
    Validate { path: PathBuf, track: usize, source: crate::validate::ValidateError },
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error(transparent)]
    Robot(#[from] crate::robot::RobotError),
}
