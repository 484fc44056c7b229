//! Writes a finished run into its output folder, all or nothing: every file goes into a hidden
//! staging folder beside it, which replaces the folder only when the last file is written.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::{PreviewInfo, RunReport, html_report, write_mcap, write_preview};
use crate::config::Config;
use crate::io::g1_csv::{CsvLayout, write_robot_csv};
use crate::pipeline::{StageProgress, ValidateRun};
use crate::project::ProjectPaths;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{path}: {reason}")]
    Write { path: PathBuf, reason: String },
    #[error(transparent)]
    Mcap(#[from] super::McapError),
    #[error(transparent)]
    Preview(#[from] super::PreviewError),
    #[error(transparent)]
    Io(#[from] crate::io::IoError),
}

/// What to write besides the always-written files.
#[derive(Debug, Clone, Copy)]
pub struct OutputOptions {
    pub preview: bool,
}

/// The written folder and its report.
pub struct Written {
    pub dir: PathBuf,
    pub report: RunReport,
    pub preview: Option<PreviewInfo>,
}

/// Writes every output of `run` into `dir` (replacing an earlier run's folder).
pub fn write_outputs(run: &ValidateRun, config: &Config, paths: &ProjectPaths, dir: &Path, options: OutputOptions, progress: &mut dyn StageProgress) -> Result<Written, ReportError> {
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    let staging = dir.with_file_name(format!(".{name}.partial"));
    let result = write_into(run, config, paths, &staging, options, progress);
    let finish = result.and_then(|(report, preview)| {
        let fail = |e: std::io::Error| ReportError::Write { path: dir.to_path_buf(), reason: format!("replacing the folder: {e}") };
        if dir.exists() {
            std::fs::remove_dir_all(dir).map_err(fail)?;
        }
        std::fs::rename(&staging, dir).map_err(fail)?;
        Ok(Written { dir: dir.to_path_buf(), report, preview })
    });
    if finish.is_err() {
        let _ = std::fs::remove_dir_all(&staging);
    }
    finish
}

fn write_into(run: &ValidateRun, config: &Config, paths: &ProjectPaths, staging: &Path, options: OutputOptions, progress: &mut dyn StageProgress) -> Result<(RunReport, Option<PreviewInfo>), ReportError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |e: std::io::Error| ReportError::Write { path: path.clone(), reason: e.to_string() }
    };
    if staging.exists() {
        std::fs::remove_dir_all(staging).map_err(io(staging))?;
    }
    std::fs::create_dir_all(staging).map_err(io(staging))?;
    let mut stages = Vec::new();
    let mut files = Vec::new();

    // ---- per track: both CSV layouts and retarget.json
    let t0 = Instant::now();
    let mut track_files = BTreeMap::new();
    for t in &run.tracks {
        let sub = format!("track_{}", t.id);
        let d = staging.join(&sub);
        std::fs::create_dir_all(&d).map_err(io(&d))?;
        let mut these = BTreeMap::new();
        for (key, file, layout) in [("g1_motion_csv", "g1_motion.csv", CsvLayout::Mimic), ("g1_motion_unitree_csv", "g1_motion_unitree.csv", CsvLayout::Unitree)] {
            write_robot_csv(&d.join(file), &t.retarget.motion, &run.validator.robot.joints, layout)?;
            these.insert(key.to_string(), format!("{sub}/{file}"));
        }
        let text = serde_json::to_string_pretty(&t.retarget.stats).map_err(|e| ReportError::Write { path: d.join("retarget.json"), reason: e.to_string() })?;
        std::fs::write(d.join("retarget.json"), text + "\n").map_err(io(&d.join("retarget.json")))?;
        these.insert("retarget_json".to_string(), format!("{sub}/retarget.json"));
        crate::io::write_human_world(&d.join("human_world.npz"), &t.human, t.contact_probability.as_deref())?;
        these.insert("human_world_npz".to_string(), format!("{sub}/human_world.npz"));
        files.extend(these.values().cloned());
        track_files.insert(t.id, these);
    }
    // a video's observations, to re-run later stages without the pose backend (--backend dump)
    if run.kind == crate::pipeline::InputKind::Video
        && let Some(obs) = &run.observations
    {
        obs.write(&staging.join("observations.npz"))?;
        files.push("observations.npz".into());
    }
    stages.push(("write_motions", t0.elapsed().as_secs_f64()));

    // ---- the MCAP log
    let t0 = Instant::now();
    progress.start("mcap", 0);
    let stem = run.input.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "run".into());
    let mcap_name = format!("{stem}.mcap");
    write_mcap(run, &staging.join(&mcap_name))?;
    files.push(mcap_name);
    progress.finish("mcap");
    stages.push(("mcap", t0.elapsed().as_secs_f64()));

    // ---- the preview video
    let mut preview = None;
    if options.preview {
        let t0 = Instant::now();
        progress.start("preview", 0);
        preview = Some(write_preview(run, paths, &staging.join("preview.mp4"), &mut |d, n| progress.advance(d, n))?);
        progress.finish("preview");
        files.push("preview.mp4".into());
        stages.push(("preview", t0.elapsed().as_secs_f64()));
    }

    // ---- report.json and report.html
    let t0 = Instant::now();
    files.extend(["report.json".to_string(), "report.html".to_string()]);
    let versions = versions(run, paths);
    let mut report = RunReport::of(run, config, versions, &track_files, files).map_err(io(&run.input))?;
    for (s, t) in stages {
        report.add_stage(s, t);
    }
    let html = html_report(run, &report);
    std::fs::write(staging.join("report.html"), html).map_err(io(&staging.join("report.html")))?;
    report.add_stage("report", t0.elapsed().as_secs_f64());
    let text = serde_json::to_string_pretty(&report).map_err(|e| ReportError::Write { path: staging.join("report.json"), reason: e.to_string() })?;
    std::fs::write(staging.join("report.json"), text + "\n").map_err(io(&staging.join("report.json")))?;
    Ok((report, preview))
}

/// mimic's own version, the robot model's source, and the Python side's packages.
fn versions(run: &ValidateRun, paths: &ProjectPaths) -> BTreeMap<String, String> {
    let mut v = crate::sim::python_versions(paths).unwrap_or_default();
    v.insert("mimic".into(), env!("CARGO_PKG_VERSION").into());
    let src = &run.validator.robot.source;
    v.insert("robot_model".into(), format!("{} {} ({})", src.package, src.version, run.validator.robot.name));
    v.insert("pose_backend".into(), run.observations.as_ref().map(|o| o.backend.clone()).unwrap_or_else(|| "none (mocap)".into()));
    v
}
