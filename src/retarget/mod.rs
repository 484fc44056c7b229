//! Retargeting onto the robot: the whole-body IK core (tasks + hard limits). The correspondences,
//! alignment, scaling and the two-stage per-frame solve build on it (issue 5, in progress).

mod ik_solver;

pub use ik_solver::{IkOutcome, IkSolver, IkState, IkTask};
