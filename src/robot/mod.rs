//! The robot side: project robot configs (TOML) and URDF kinematics (FK, Jacobians, limits).

mod robot_config;
mod robot_error;
mod robot_model;
mod robot_motion;

pub use robot_config::{FootConfig, LimitsSource, ModelFiles, MotorGroup, PhysicsConfig, RobotConfig, SoleSphere, SourcePackage};
pub use robot_motion::RobotMotion;
pub use robot_error::RobotError;
pub use robot_model::{ActuatedJoint, JointLimits, Link, LinkId, RobotModel};
