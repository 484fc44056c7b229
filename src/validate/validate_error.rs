//! Errors of the validation stage.

#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    #[error(transparent)]
    Robot(#[from] crate::robot::RobotError),
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error("foot geometry: {reason}")]
    Geometry { reason: String },
    #[error("invalid robot motion: {reason}")]
    Input { reason: String },
}
