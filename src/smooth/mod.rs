//! Smoothing a per-frame motion in the rig's pose space: a bone rig fitted to the positions,
//! then overlapping windows solved for tangent-space corrections under a Charbonnier energy.

mod banded_cholesky;
mod bone_rig;
mod so3;
mod window_smoother;

pub use banded_cholesky::BandedSpd;
pub use bone_rig::{BoneRig, RigPose};
pub use so3::{exp, hat, left_jacobian_inv, log, right_jacobian_inv};
pub use window_smoother::{SmoothError, SmoothOutput, joint_weight, run};
