//! What `mimic validate` writes: report.json, report.html, the MCAP log, preview.mp4 and each
//! track's robot motion, into one folder, all or nothing.

mod html_report;
mod mcap_log;
mod output_folder;
mod preview_video;
mod run_report;
mod svg_plot;

pub use html_report::{esc, html_report};
pub use mcap_log::{McapError, TF_TOPIC, failed_frames, write_mcap};
pub use output_folder::{OutputOptions, ReportError, Written, write_outputs};
pub use preview_video::{MAX_FPS, PreviewError, PreviewInfo, write_preview};
pub use run_report::{CheckRow, RunInput, RunReport, RunTrack, StageTime, sha256_of};
pub use svg_plot::{Curve, contact_strip, line_chart, scatter_chart};
