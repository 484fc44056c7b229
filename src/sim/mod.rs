//! The MuJoCo bridge: embedded Python (pyo3) running the project's `sim/mimic_sim` package.

mod motion_renderer;
mod mujoco_bridge;
mod physics_validator;
mod sim_error;

pub use motion_renderer::{MotionRenderer, python_versions};
pub use mujoco_bridge::{MjJointInfo, MjModelInfo, MujocoBridge};
pub(crate) use mujoco_bridge::prepare_python;
pub use physics_validator::{Contact, FootGeom, FootShape, JointGains, MujocoValidator, Replay, Rollout};
pub use sim_error::SimError;
