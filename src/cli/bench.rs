//! `mimic bench perceive VIDEO... [--repeat N]`: decode + pose per frame against decode alone
//! on the same clip, in alternating runs (median of each, and their ratio), with the people
//! found per frame, so the speed and how it scales with people read from one command.

use std::path::PathBuf;
use std::time::Instant;

use clap::{Args, Subcommand};

use mimic::config::Config;
use mimic::io::VideoReader;
use mimic::project::ProjectPaths;

use super::Outcome;

#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub what: BenchWhat,
}

#[derive(Debug, Subcommand)]
pub enum BenchWhat {
    /// Frames per second of decode + the pose backend (perceive.*), beside decode alone.
    Perceive {
        /// Video(s) to time.
        #[arg(required = true)]
        videos: Vec<PathBuf>,
        /// Alternating runs of each (the median is quoted).
        #[arg(long, default_value_t = 3)]
        repeat: usize,
    },
    /// World-motion reconstruction on real mocap through a virtual camera and a degradation
    /// like real 3DB output: W-MPJPE100, WA-MPJPE100, RTE, jitter, foot sliding, penetration,
    /// per ablation stage (docs/metrics.md).
    Recon {
        /// Mocap clips (BVH, ASF/AMC; default every clip in the shared data's mocap folder).
        clips: Vec<PathBuf>,
        /// Seed of the degradation.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Also write the figures as JSON here.
        #[arg(long, value_name = "FILE")]
        json: Option<PathBuf>,
        /// Also write each clip's degraded observations here (`<clip>.observations.npz`, what
        /// `mimic validate` and `mimic retarget` take), to follow one through the pipeline.
        #[arg(long, value_name = "DIR")]
        observations: Option<PathBuf>,
    },
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

pub fn run(args: BenchArgs, config: &Config) -> anyhow::Result<Outcome> {
    match args.what {
        BenchWhat::Perceive { videos, repeat } => perceive(&videos, repeat, config),
        BenchWhat::Recon { clips, seed, json, observations } => recon(clips, seed, json, observations, config),
    }
}

/// The shared mocap clips (BVH, AMC), sorted.
fn shared_mocap(paths: &ProjectPaths) -> anyhow::Result<Vec<PathBuf>> {
    let root = paths.shared_data().ok_or_else(|| anyhow::anyhow!("the shared data folder is missing; fix: name clips, or set MIMIC_SHARED_DATA"))?.join("mocap");
    let mut clips = Vec::new();
    for dir in std::fs::read_dir(&root)?.flatten() {
        for f in std::fs::read_dir(dir.path())?.flatten() {
            let p = f.path();
            if matches!(p.extension().and_then(|e| e.to_str()), Some("bvh") | Some("amc")) {
                clips.push(p);
            }
        }
    }
    clips.sort();
    Ok(clips)
}

fn recon(clips: Vec<PathBuf>, seed: u64, json: Option<PathBuf>, observations: Option<PathBuf>, config: &Config) -> anyhow::Result<Outcome> {
    let paths = ProjectPaths::discover()?;
    let clips = if clips.is_empty() { shared_mocap(&paths)? } else { clips };
    println!("{:<28} {:>6} {:<10} {:>9} {:>9} {:>7} {:>13} {:>12} {:>8}", "clip", "frames", "stage", "W-MPJPE", "WA-MPJPE", "RTE %", "jitter/truth", "slide/truth", "pen mm");
    let mut rows = Vec::new();
    for clip in &clips {
        let truth = match mimic::io::read_input(std::slice::from_ref(clip), &config.input)? {
            mimic::io::MotionInput::Mocap(m) => m,
            mimic::io::MotionInput::Sam3d(_) => anyhow::bail!("{}: not a mocap clip; fix: name BVH or ASF/AMC files", clip.display()),
        };
        let name = clip.file_stem().map(|s| s.to_string_lossy().replace("dataset-1_", "").replace("_normal_001", "")).unwrap_or_default();
        let row = mimic::recon::run(&name, &truth, &config.ground, &config.smooth, &config.recon, seed)?;
        if let Some(dir) = &observations {
            std::fs::create_dir_all(dir)?;
            let camera = mimic::recon::VirtualCamera::beside(&truth, &config.recon);
            mimic::recon::observe(&truth, &camera, &config.recon, seed).write(&dir.join(format!("{name}.observations.npz")))?;
        }
        let dp = &row.degradation;
        let c = &row.camera;
        println!(
            "{name}: degradation slow RMS trunk/legs/arms {:.0}/{:.0}/{:.0} mm, fast {:.0}/{:.0}/{:.0} mm, bone-length CV {:.1} %, jitter {:.1}× the truth's; camera recovered {:.2} m up (truth {:.2}), looking {:.1}° down (truth {:.1}°)",
            dp.slow_rms_mm[0], dp.slow_rms_mm[1], dp.slow_rms_mm[2], dp.fast_rms_mm[0], dp.fast_rms_mm[1], dp.fast_rms_mm[2], 100.0 * dp.bone_length_cv, dp.jitter_ratio, c.height_m, c.truth_height_m, c.pitch_down_deg, c.truth_pitch_down_deg
        );
        for (stage, m) in &row.stages {
            println!(
                "{:<28} {:>6} {:<10} {:>9.1} {:>9.1} {:>7.2} {:>6.1}/{:<6.2} {:>6.2}/{:<5.2} {:>8.2}",
                name, row.frames, stage, m.w_mpjpe100_mm, m.wa_mpjpe100_mm, m.rte_percent, m.jitter_10m_s3, m.truth_jitter_10m_s3, m.foot_sliding_mm_per_frame, m.truth_foot_sliding_mm_per_frame, m.penetration_mean_mm
            );
        }
        rows.push(row);
    }
    // the mean, then the median: RTE divides by the path length, so a clip that stays in place
    // (a bow) reads tens of % and dominates the mean
    let median = |mut v: Vec<f64>| mimic::body::median(&mut v).unwrap_or(0.0);
    let mean = |v: Vec<f64>| v.iter().sum::<f64>() / v.len().max(1) as f64;
    for (name, summary) in [("mean", &mean as &dyn Fn(Vec<f64>) -> f64), ("median", &median)] {
        println!("{name} over {} clips:", rows.len());
        for (k, (stage, _, _, _, _)) in mimic::recon::STAGES.iter().enumerate() {
            let of = |f: &dyn Fn(&mimic::recon::ReconMetrics) -> f64| summary(rows.iter().map(|r| f(&r.stages[k].1)).collect());
            println!(
                "{:<28} {:>6} {:<10} {:>9.1} {:>9.1} {:>7.2} {:>6.1}/{:<6.2} {:>6.2}/{:<5.2} {:>8.2}",
                "", "", stage, of(&|m| m.w_mpjpe100_mm), of(&|m| m.wa_mpjpe100_mm), of(&|m| m.rte_percent), of(&|m| m.jitter_10m_s3), of(&|m| m.truth_jitter_10m_s3), of(&|m| m.foot_sliding_mm_per_frame), of(&|m| m.truth_foot_sliding_mm_per_frame), of(&|m| m.penetration_mean_mm)
            );
        }
    }
    let (dh, dp): (Vec<f64>, Vec<f64>) = rows.iter().map(|r| ((r.camera.height_m - r.camera.truth_height_m).abs(), (r.camera.pitch_down_deg - r.camera.truth_pitch_down_deg).abs())).unzip();
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let (dh_max, dp_max) = (max(&dh), max(&dp));
    println!("camera recovered from the ground: height error mean {:.0} mm (max {:.0}), pitch error mean {:.1}° (max {:.1}°)", 1000.0 * mean(dh), 1000.0 * dh_max, mean(dp), dp_max);
    let frames: usize = rows.iter().map(|r| r.frames).sum();
    let secs: f64 = rows.iter().map(|r| r.world_s).sum();
    println!("world stage (segments, ground, locking, smoothing, root optimisation, foot lock): {:.0} frames/s over {frames} frames (seed {seed})", frames as f64 / secs.max(1e-9));
    // each ablation row's own wall time, one thread: the baseline is the raw stage in the same run
    let per_stage: Vec<f64> = (0..mimic::recon::STAGES.len()).map(|k| rows.iter().map(|r| r.stage_s[k]).sum::<f64>()).collect();
    let fps: Vec<String> = mimic::recon::STAGES.iter().zip(&per_stage).map(|(s, t)| format!("{} {:.0}", s.0, frames as f64 / t.max(1e-9))).collect();
    let last = per_stage.len() - 1;
    let added = (per_stage[last] - per_stage[1]).max(1e-9);
    println!("frames/s per row: {}; smoothing + root optimisation + foot lock alone {:.0} frames/s (the full stage takes {:.2}× the raw one)", fps.join(", "), frames as f64 / added, per_stage[last] / per_stage[0].max(1e-9));
    if let Some(path) = json {
        std::fs::write(&path, serde_json::to_string_pretty(&serde_json::json!({ "schema": "mimic.recon.v1", "seed": seed, "clips": rows }))? + "\n")?;
    }
    Ok(Outcome::Pass)
}

fn perceive(videos: &[PathBuf], repeat: usize, config: &Config) -> anyhow::Result<Outcome> {
    let paths = ProjectPaths::discover()?;
    println!("{:<44} {:>6} {:>9} {:>7} {:>12} {:>12} {:>7}", "video", "frames", "size", "people", "decode fps", "+pose fps", "ratio");
    for video in videos {
        let (mut decode, mut full) = (Vec::new(), Vec::new());
        let mut people_per_frame = 0.0;
        let mut size = String::new();
        for _ in 0..repeat.max(1) {
            // decode alone: the frames as perception receives them
            let t = Instant::now();
            let mut reader = VideoReader::open(video)?;
            let mut n = 0usize;
            while reader.next_frame()?.is_some() {
                n += 1;
            }
            decode.push(n as f64 / t.elapsed().as_secs_f64());
            size = format!("{}x{}", reader.info.width, reader.info.height);
            // decode + pose: the per-frame loop (model loading excluded)
            let p = mimic::perceive::run(video, &config.perceive, &paths, &mut |_, _| {})?;
            let frames = p.observations.frames.len();
            full.push(frames as f64 / (p.decode_s + p.backend_s));
            people_per_frame = p.observations.people_count() as f64 / frames.max(1) as f64;
        }
        let (d, f) = (median(decode), median(full));
        let name = video.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let frames = VideoReader::open(video)?.info.frame_count();
        println!("{name:<44} {frames:>6} {size:>9} {people_per_frame:>7.2} {d:>12.1} {f:>12.1} {:>7.3}", f / d);
    }
    println!("(medians of {} alternating runs; +pose fps counts the per-frame loop, model loading excluded; backend {}, max_people {})", repeat.max(1), config.perceive.backend, config.perceive.max_people);
    Ok(Outcome::Pass)
}
