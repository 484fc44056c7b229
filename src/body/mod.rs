//! The human rig: named joint trees, world-space motion, FK from local rotations and offsets,
//! the canonical body-joint set, and per-track bone locking.

mod body_error;
mod body_joint;
mod human_motion;
pub mod mhr;
pub mod rig;
mod skeleton;
mod track_lock;

pub use body_error::BodyError;
pub use body_joint::{BodyJoint, CanonicalMap, JointSource};
#[cfg(test)]
pub(crate) use body_joint::test_pose;
pub use human_motion::{HumanMotion, gaussian_smoothed, median, smootherstep, unwrapped, wrap_pi};
pub use skeleton::Skeleton;
pub use track_lock::{LockReport, bone_lengths, lock_bones};
