//! The tool's configuration: TOML with documented defaults, any key overridable from the CLI.

mod config;

pub use config::{Config, ConfigError, GroundSection, ReconSection, SmoothSection, InputSection, RetargetSection, RobotSection, TrackSection, PerceiveSection, ValidateSection};
