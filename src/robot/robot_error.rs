//! Errors of the robot module: model files, URDF content, names.

use std::path::PathBuf;

/// Everything that can go wrong while loading or querying the robot model.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error("robot model folder {path} is missing; fix: run `bash scripts/setup` (it fetches the G1 model)")]
    ModelFolderMissing { path: PathBuf },
    #[error("robot config {path} could not be read: {reason}")]
    ConfigUnreadable { path: PathBuf, reason: String },
    #[error("robot config {path} is invalid: {reason}")]
    ConfigInvalid { path: PathBuf, reason: String },
    #[error("URDF {path} could not be parsed: {reason}; fix: re-run `bash scripts/setup` to restore the fetched model")]
    UrdfParse { path: PathBuf, reason: String },
    #[error("URDF {path} is not a valid kinematic tree: {reason}")]
    UrdfStructure { path: PathBuf, reason: String },
    #[error("unknown robot '{name}'; valid robots: {valid}")]
    UnknownRobot { name: String, valid: String },
    #[error("unknown link '{name}'; valid links: {valid}")]
    UnknownLink { name: String, valid: String },
    #[error("unknown joint '{name}'; valid joints: {valid}")]
    UnknownJoint { name: String, valid: String },
    #[error("robot.toml [retarget.joint_range_rad] {joint}: {reason}")]
    RetargetRange { joint: String, reason: String },
    #[error("configuration has {got} joint values, the model has {expected} actuated joints")]
    JointCount { expected: usize, got: usize },
}
