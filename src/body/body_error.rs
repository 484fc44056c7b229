//! Errors of the human-rig module.

#[derive(Debug, thiserror::Error)]
pub enum BodyError {
    #[error("invalid skeleton: {reason}")]
    Skeleton { reason: String },
    #[error("unknown joint '{name}'; valid joints: {valid}")]
    UnknownJoint { name: String, valid: String },
    #[error("motion has no frames")]
    Empty,
    #[error("frame {frame}: {reason}")]
    Frame { frame: usize, reason: String },
    #[error("cannot resample to {fps} fps: the rate must be positive and finite")]
    BadFps { fps: f64 },
}
