//! Retargeting human motion onto the robot: human frames and contacts (`human_targets.rs`), the
//! targets and contact plan (`task_plan.rs`, `contact_plan.rs`), the whole-body IK core with
//! hard limits (`ik_solver.rs`, its normal matrix factored on the kinematic tree by
//! `tree_cholesky.rs`), the two-stage per-frame solve (`frame_solver.rs`), smoothing
//! (`motion_smoother.rs`), and the stage with its figures (`retargeter.rs`, `fidelity.rs`).

mod collision_proxy;
mod contact_plan;
mod fidelity;
mod frame_solver;
mod hull_cache;
mod human_targets;
mod ik_solver;
mod link_hull;
mod motion_smoother;
mod retarget_error;
mod retargeter;
mod robot_dims;
mod self_collision;
mod stage1_hold;
mod step_rows;
mod task_plan;
mod tree_cholesky;

pub use collision_proxy::LinkCapsule;
pub use contact_plan::{FootPlan, pivot_point};
pub use fidelity::{AccelerationPeak, ErrorStats, Fidelity, RootJumps, accelerations_g, path_scale, root_jumps};
pub use hull_cache::HullCache;
pub use human_targets::{HumanFoot, HumanTargets};
pub use ik_solver::{IkOutcome, IkSolver, IkState, IkTask, StepConstraints};
pub use retarget_error::RetargetError;
pub use retargeter::{RetargetOutput, RetargetStats, run, run_with_contacts};
pub use self_collision::{CollisionSummary, ProxyGap, SelfCollisionModel};
pub use stage1_hold::{HeldPoint, Stage1Hold};
pub use step_rows::StepRows;
pub use tree_cholesky::{NotATree, TreeCholesky};
