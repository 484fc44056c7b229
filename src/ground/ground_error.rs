//! Errors of the world-coordinate stage; each names the input and the fix.

#[derive(Debug, thiserror::Error)]
pub enum GroundError {
    #[error("{source_name}: no track has {min_frames} frames or more (longest {longest}); fix: track a longer clip, or lower --set ground.min_track_frames")]
    NoUsableTrack { source_name: String, min_frames: usize, longest: usize },
    #[error("{source_name}: the ground plane cannot be found: {reason}; fix: the feet must be visible in some frames")]
    NoGround { source_name: String, reason: String },
    #[error("{source_name}: track {track}, frame {frame}: {reason}")]
    Track { source_name: String, track: usize, frame: usize, reason: String },
    #[error("{source_name}: the root optimisation's normal equations are singular ({reason})")]
    Solve { source_name: String, reason: String },
    #[error(transparent)]
    Body(#[from] crate::body::BodyError),
}
