//! Retargeting human motion onto the robot: human frames and contacts (`human_targets.rs`), the
//! whole-body IK core with hard limits (`ik_solver.rs`), and the two-stage per-frame solve
//! (`retargeter.rs`).

mod collision_proxy;
mod human_targets;
mod ik_solver;
mod retarget_error;
mod retargeter;

pub use collision_proxy::LinkCapsule;
pub use human_targets::{HumanFoot, HumanTargets};
pub use ik_solver::{IkOutcome, IkSolver, IkState, IkTask};
pub use retarget_error::RetargetError;
pub use retargeter::{RetargetOutput, RetargetStats, run};
