//! The MuJoCo bridge: embedded Python (pyo3) running the project's `sim/mimic_sim` package.

mod mujoco_bridge;
mod sim_error;

pub use mujoco_bridge::{MjJointInfo, MjModelInfo, MujocoBridge};
pub use sim_error::SimError;
