//! mimic: humanoid-robot motion from video and motion capture.
//!
//! Pipeline stages live in their own modules and data flows one way (see ARCHITECTURE.md):
//! `robot` (URDF kinematics), `sim` (the MuJoCo bridge), `config` (TOML config with overrides),
//! `project` (where the project's folders are).

pub mod body;
pub mod config;
pub mod ground;
pub mod io;
pub mod perceive;
pub mod pipeline;
pub mod project;
pub mod recon;
pub mod regress;
pub mod report;
pub mod retarget;
pub mod smooth;
pub mod robot;
pub mod sim;
pub mod track;
pub mod tune;
pub mod validate;
