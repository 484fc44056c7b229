//! report.json, schema `mimic.report.v1` (docs/metrics.md): the input, one entry per track with
//! its metrics and verdict, the overall verdict, and how the engines were set up.

use std::path::Path;

use serde::Serialize;

use super::{Timing, TrackReport};
use crate::sim::JointGains;

pub const REPORT_SCHEMA: &str = "mimic.report.v1";

#[derive(Debug, Clone, Serialize)]
pub struct InputInfo {
    pub path: String,
    pub kind: String,
    pub fps: f64,
    pub frames: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct EngineInfo {
    pub robot: String,
    pub mujoco_physics_dt_s: f64,
    pub contact_tolerance_m: f64,
    pub pd_gains: Vec<JointGains>,
    pub self_collision_excluded_pairs: Vec<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub schema: &'static str,
    pub input: InputInfo,
    pub tracks: Vec<TrackReport>,
    /// "pass" when every track passes, else "fail".
    pub verdict: &'static str,
    pub engines: EngineInfo,
    /// Wall time per part, summed over tracks (s).
    pub timing_s: Timing,
}

impl Report {
    pub fn new(input: InputInfo, tracks: Vec<TrackReport>, engines: EngineInfo) -> Self {
        let timing = Timing::summed(tracks.iter().map(|t| &t.timing));
        let verdict = if tracks.iter().all(|t| t.verdict.pass) { "pass" } else { "fail" };
        Self { schema: REPORT_SCHEMA, input, tracks, verdict, engines, timing_s: timing }
    }

    pub fn passed(&self) -> bool {
        self.verdict == "pass"
    }

    /// Writes `dir/report.json` (temporary name, then renamed: never a partial file).
    pub fn write(&self, dir: &Path) -> std::io::Result<std::path::PathBuf> {
        std::fs::create_dir_all(dir)?;
        let path = dir.join("report.json");
        let tmp = dir.join(".report.json.partial");
        let text = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(&tmp, text + "\n")?;
        std::fs::rename(&tmp, &path)?;
        Ok(path)
    }
}
