//! `mimic track <video> --out DIR [--backend mediapipe|sam3d|dump]`: every person in every frame
//! (the pose backend), SORT tracks, and `overlay.mp4` to look at. Writes `observations.npz`
//! (docs/formats.md), `tracks.json`, `overlay.mp4` (and `sam3d_sequence.npz` for sam3d); all
//! or nothing: a run that fails writes none of them.

use std::io::IsTerminal;
use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use mimic::config::Config;
use mimic::perceive::{TrackOverlay, assign_tracks};
use mimic::project::ProjectPaths;
use mimic::track::TrackSummary;

use super::Outcome;

#[derive(Debug, Args)]
pub struct TrackArgs {
    /// The video (anything ffmpeg reads: mp4, mov, mkv, webm, avi).
    pub video: PathBuf,
    /// Output folder (default reports/out/<video stem>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Pose backend: mediapipe (default, offline CPU), sam3d (SAM 3D Body, GPU), dump (a file).
    #[arg(long)]
    pub backend: Option<String>,
    /// Focal length in pixels (default √(W² + H²)).
    #[arg(long, value_name = "PX")]
    pub focal_px: Option<f64>,
    /// The dump backend's file: observations.npz or a 3DB sequence .npz.
    #[arg(long, value_name = "FILE")]
    pub observations: Option<PathBuf>,
    /// Skip overlay.mp4.
    #[arg(long)]
    pub no_overlay: bool,
}

/// A progress bar on stderr (frames, rate, ETA), hidden when stderr is not a terminal.
pub fn progress_bar(label: &str, total: usize) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total as u64);
    bar.set_style(
        ProgressStyle::with_template("{prefix:>9} [{bar:30}] {pos}/{len} frames  {per_sec}  ETA {eta}").expect("valid template").progress_chars("=> "),
    );
    bar.set_prefix(label.to_string());
    bar
}

pub fn run(args: TrackArgs, config: &Config) -> anyhow::Result<Outcome> {
    let mut cfg = config.perceive.clone();
    if let Some(b) = &args.backend {
        cfg.backend = b.clone();
    }
    if let Some(f) = args.focal_px {
        cfg.focal_px = f;
    }
    if let Some(o) = &args.observations {
        cfg.observations = o.to_string_lossy().into_owned();
    }
    let paths = ProjectPaths::discover()?;
    let video = &args.video;
    let dir = args.out.clone().unwrap_or_else(|| paths.root.join("reports/out").join(video.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "track".into())));

    // ---- perceive
    let overlay = if args.no_overlay { None } else { Some(TrackOverlay::new()?) };
    let bar = progress_bar("perceive", 0);
    let mut perceived = mimic::perceive::run(video, &cfg, &paths, &mut |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    let obs = &mut perceived.observations;
    let frames = obs.frames.len();
    if obs.people_count() == 0 {
        bail!("{}: no person found in any of its {frames} frames (backend {}); nothing written; fix: check the video shows people, or lower --set perceive.min_detection_confidence (now {})", video.display(), cfg.backend, cfg.min_detection_confidence);
    }

    // ---- track
    let tracks = assign_tracks(obs, &config.track);
    let summary = TrackSummary::of(&tracks, frames);

    // ---- write: overlay first (the slow part), then the small files; all or nothing
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let overlay_path = dir.join("overlay.mp4");
    if let Some(o) = &overlay {
        let bar = progress_bar("overlay", frames);
        o.render(video, obs, &overlay_path, &mut |done, _| bar.set_position(done as u64))?;
        bar.finish_and_clear();
    }
    let written = (|| -> anyhow::Result<()> {
        obs.write(&dir.join("observations.npz"))?;
        if let Some(seq) = &perceived.sam3d_sequence {
            seq.write(&dir.join("sam3d_sequence.npz"))?;
        }
        let report = serde_json::json!({
            "schema": "mimic.tracks.v1",
            "video": video.to_string_lossy(),
            "backend": obs.backend,
            "keypoint_set": obs.keypoint_set,
            "intrinsics": obs.intrinsics,
            "image_size": [obs.image_width_px, obs.image_height_px],
            "fps": obs.fps,
            "people_detected": obs.people_count(),
            "decode_s": perceived.decode_s,
            "backend_s": perceived.backend_s,
            "summary": summary,
        });
        let tmp = dir.join(".tracks.json.partial");
        std::fs::write(&tmp, serde_json::to_string_pretty(&report)? + "\n")?;
        std::fs::rename(&tmp, dir.join("tracks.json"))?;
        Ok(())
    })();
    if let Err(e) = written {
        for f in ["overlay.mp4", "observations.npz", "sam3d_sequence.npz", "tracks.json"] {
            let _ = std::fs::remove_file(dir.join(f));
        }
        return Err(e);
    }

    // ---- report
    let per_frame = frames as f64 / (perceived.decode_s + perceived.backend_s).max(1e-9);
    println!(
        "{}: {frames} frames, {} people detected ({}), {} tracks, frames with a tracked person {}/{frames}; {:.1} frames/s (decode {:.1} s, pose {:.1} s)",
        video.display(), obs.people_count(), obs.backend, summary.tracks.len(), summary.frames_covered, per_frame, perceived.decode_s, perceived.backend_s
    );
    for t in summary.tracks.iter().take(8) {
        println!("  track {:>3}: {:>5} frames ({:>5.1} %), frames {}–{}, {} missed inside", t.id, t.frames, 100.0 * t.coverage, t.first_frame, t.last_frame, t.gap_frames);
    }
    if summary.tracks.len() > 8 {
        println!("  … {} shorter tracks in tracks.json", summary.tracks.len() - 8);
    }
    println!("wrote {}", dir.display());
    Ok(Outcome::Pass)
}
