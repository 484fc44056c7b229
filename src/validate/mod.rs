//! Physics validation of a robot trajectory: MuJoCo replay and rollouts, the rapier contact
//! cross-check, the metrics of docs/metrics.md and the verdict.

mod rapier_contact;
mod report;
mod track_metrics;
mod validate_error;
mod validator;

pub use rapier_contact::RapierFoot;
pub use report::{EngineInfo, InputInfo, REPORT_SCHEMA, Report};
pub use track_metrics::*;
pub use validate_error::ValidateError;
pub use validator::{FailedCheck, Timing, TrackReport, Validator, Verdict, checks, standing_motion, verdict};
