//! mimic's integration tests: one binary, one module per area.

mod common;
mod robot_errors;
mod robot_jacobian;
mod robot_vs_mujoco;
mod cli_robot;
mod human_in;
mod human_in_errors;
mod holosoma_in;
mod validate_known;
mod check_cli;
mod retarget_ik;
mod retarget_real;
mod retarget_continuity;
mod video_in;
mod track_video;
mod world_video;
mod validate_cli;
mod regress_cli;
mod tune_cli;
