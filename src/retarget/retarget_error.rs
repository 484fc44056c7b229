//! Errors of the retargeting stage.

#[derive(Debug, thiserror::Error)]
pub enum RetargetError {
    #[error(transparent)]
    Robot(#[from] crate::robot::RobotError),
    #[error("the human motion has no '{joint}' joint, which retargeting needs; the source's canonical map is in docs/formats.md")]
    MissingJoint { joint: &'static str },
    #[error("cannot retarget: {reason}")]
    Input { reason: String },
}
