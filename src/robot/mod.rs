//! The robot side: project robot configs (TOML) and URDF kinematics (FK, Jacobians, limits).

mod collision_mesh;
mod robot_config;
mod robot_error;
mod robot_model;
mod robot_motion;

pub use robot_config::{Correspondence, CorrespondenceKind, RetargetTable, FootConfig, LimitsSource, ModelFiles, MotorGroup, PhysicsConfig, RobotConfig, SoleSphere, SourcePackage};
pub use robot_motion::RobotMotion;
pub use collision_mesh::{CollisionMeshes, CollisionShape};
pub use robot_error::RobotError;
pub use robot_model::{ActuatedJoint, JointLimits, Link, LinkId, RobotModel};
