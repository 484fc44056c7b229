//! `mimic validate`'s report.json, schema `mimic.report.v1` (docs/metrics.md) extended with what
//! a run needs to be reproduced: per-stage wall times, the full config, the versions of every
//! tool and model, the thresholds, and per track its verdict, every check and the retargeting
//! fidelity.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

use serde::Serialize;
use sha2::{Digest, Sha256};

use crate::config::{Config, ValidateSection};
use crate::ground::GroundPlane;
use crate::pipeline::{InputKind, Placement, ValidateRun};
use crate::retarget::Fidelity;
use crate::validate::{EngineInfo, FailedCheck, REPORT_SCHEMA, Timing, TrackMetrics, Verdict, checks};

#[derive(Debug, Clone, Serialize)]
pub struct RunInput {
    pub path: String,
    pub kind: InputKind,
    pub sha256: String,
    pub fps: f64,
    pub frames: usize,
    /// For a video: codec and displayed size.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub video: Option<VideoFacts>,
}

#[derive(Debug, Clone, Serialize)]
pub struct VideoFacts {
    pub codec: String,
    pub width_px: usize,
    pub height_px: usize,
    pub rotation_deg: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct StageTime {
    pub stage: String,
    pub seconds: f64,
}

/// One check of the verdict: the value against its limit, and where it fails.
#[derive(Debug, Clone, Serialize)]
pub struct CheckRow {
    pub metric: String,
    pub value: f64,
    pub limit: f64,
    pub pass: bool,
    /// Frames over the limit (per-frame checks only), in the track's own frame numbers.
    pub frames: Vec<usize>,
}

#[derive(Debug, Clone, Serialize)]
pub struct RunTrack {
    pub id: usize,
    /// The input frame of the track's first frame.
    pub first_frame: usize,
    pub frames: usize,
    pub verdict: Verdict,
    pub checks: Vec<CheckRow>,
    pub metrics: TrackMetrics,
    /// The robot motion against the human it came from (docs/metrics.md, "Retargeting fidelity").
    pub fidelity: Fidelity,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placement: Option<Placement>,
    /// Files of this track, relative to the output folder.
    pub files: BTreeMap<String, String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    pub schema: &'static str,
    pub input: RunInput,
    /// "pass" when every track passes, else "fail".
    pub verdict: &'static str,
    pub tracks: Vec<RunTrack>,
    pub thresholds: ValidateSection,
    pub stages_s: Vec<StageTime>,
    /// The validator's parts, summed over tracks (s).
    pub timing_s: Timing,
    pub engines: EngineInfo,
    pub versions: BTreeMap<String, String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ground: Option<GroundPlane>,
    /// Every file written, relative to the output folder.
    pub files: Vec<String>,
    pub config: Config,
}

impl RunReport {
    /// The report of a finished run; `files` lists what the folder will hold.
    pub fn of(run: &ValidateRun, config: &Config, versions: BTreeMap<String, String>, track_files: &BTreeMap<usize, BTreeMap<String, String>>, files: Vec<String>) -> std::io::Result<Self> {
        let video = run.video.as_ref().map(|v| VideoFacts { codec: v.codec.clone(), width_px: v.width, height_px: v.height, rotation_deg: v.rotation_deg });
        let input = RunInput { path: run.input.display().to_string(), kind: run.kind, sha256: sha256_of(&run.input)?, fps: run.fps, frames: run.frames, video };
        let tracks: Vec<RunTrack> = run
            .tracks
            .iter()
            .map(|t| RunTrack {
                id: t.id,
                first_frame: t.first_frame,
                frames: t.report.frames,
                verdict: t.report.verdict.clone(),
                checks: checks(&t.report.metrics, &config.validate).into_iter().map(check_row).collect(),
                metrics: t.report.metrics.clone(),
                fidelity: t.retarget.stats.fidelity.clone(),
                placement: t.placement.clone(),
                files: track_files.get(&t.id).cloned().unwrap_or_default(),
            })
            .collect();
        let timing = Timing::summed(run.tracks.iter().map(|t| &t.report.timing));
        Ok(Self {
            schema: REPORT_SCHEMA,
            input,
            verdict: if tracks.iter().all(|t| t.verdict.pass) { "pass" } else { "fail" },
            tracks,
            thresholds: config.validate.clone(),
            stages_s: run.stages_s.iter().map(|(s, t)| StageTime { stage: s.clone(), seconds: *t }).collect(),
            timing_s: timing,
            engines: run.engines.clone(),
            versions,
            ground: run.ground,
            files,
            config: config.clone(),
        })
    }

    pub fn passed(&self) -> bool {
        self.verdict == "pass"
    }

    /// Adds a stage's wall time (the writing stages, timed after the pipeline).
    pub fn add_stage(&mut self, stage: &str, seconds: f64) {
        self.stages_s.push(StageTime { stage: stage.into(), seconds });
    }
}

fn check_row(c: FailedCheck) -> CheckRow {
    CheckRow { pass: c.value <= c.limit, metric: c.metric, value: c.value, limit: c.limit, frames: c.frames }
}

/// Hex sha256 of a file, streamed.
pub fn sha256_of(path: &Path) -> std::io::Result<String> {
    let mut f = std::fs::File::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}
