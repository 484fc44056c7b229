//! `mimic validate <INPUT> [--out DIR] [--backend …] [--no-preview]`: every stage on a video, an
//! observation / 3DB sequence file, or a mocap file; writes report.json, report.html,
//! `<stem>.mcap`, preview.mp4 and `track_<id>/` (both CSV layouts, retarget.json), all or
//! nothing. Exit 0 every track passes, 1 a threshold failed, 2 could not run.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use mimic::config::Config;
use mimic::pipeline::StageProgress;
use mimic::project::ProjectPaths;
use mimic::report::{OutputOptions, RunReport, write_outputs};

use super::Outcome;

#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// A video (mp4, mov, mkv, webm, avi), `mimic track`'s observations.npz, a 3DB sequence .npz,
    /// or mocap (.bvh, .amc, OMOMO .pt, joint .npy).
    pub input: PathBuf,
    /// Output folder (default reports/out/<input stem>); replaced when the run succeeds.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Pose backend for a video: mediapipe (default), sam3d, dump (same as --set perceive.backend=…).
    #[arg(long)]
    pub backend: Option<String>,
    /// Skip preview.mp4 (the slowest output: MuJoCo renders on the CPU).
    #[arg(long)]
    pub no_preview: bool,
}

/// Per-stage progress on stderr: a bar on a terminal, plain lines otherwise.
struct Progress {
    terminal: bool,
    bar: Option<ProgressBar>,
    started: Instant,
    last_line: Instant,
    stage: String,
}

impl Progress {
    fn new() -> Self {
        Self { terminal: std::io::stderr().is_terminal(), bar: None, started: Instant::now(), last_line: Instant::now(), stage: String::new() }
    }
}

impl StageProgress for Progress {
    fn start(&mut self, stage: &str, total: usize) {
        self.stage = stage.to_string();
        self.started = Instant::now();
        self.last_line = Instant::now();
        if self.terminal {
            let bar = ProgressBar::new(total as u64);
            bar.set_style(ProgressStyle::with_template("{prefix:>9} [{bar:30}] {pos}/{len}  {per_sec}  ETA {eta}").expect("valid template").progress_chars("=> "));
            bar.set_prefix(stage.to_string());
            self.bar = Some(bar);
        } else {
            eprintln!("[{stage}] started");
        }
    }

    fn advance(&mut self, done: usize, total: usize) {
        if let Some(bar) = &self.bar {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        } else if self.last_line.elapsed().as_secs_f64() >= 5.0 || (done == total && total > 0) {
            let rate = done as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
            let eta = if rate > 0.0 { total.saturating_sub(done) as f64 / rate } else { 0.0 };
            eprintln!("[{}] {done}/{total}  {rate:.1}/s  ETA {eta:.0} s", self.stage);
            self.last_line = Instant::now();
        }
    }

    fn finish(&mut self, stage: &str) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
        eprintln!("[{stage}] done in {:.1} s", self.started.elapsed().as_secs_f64());
    }
}

pub fn run(args: ValidateArgs, config: &Config) -> anyhow::Result<Outcome> {
    let mut config = config.clone();
    if let Some(b) = &args.backend {
        config.perceive.backend = b.clone();
    }
    let paths = ProjectPaths::discover()?;
    let stem = args.input.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "validate".into());
    let dir = args.out.clone().unwrap_or_else(|| paths.root.join("reports/out").join(&stem));
    let mut progress = Progress::new();
    let run = mimic::pipeline::run(&args.input, &config, &paths, &mut progress)?;
    let written = write_outputs(&run, &config, &paths, &dir, OutputOptions { preview: !args.no_preview }, &mut progress).with_context(|| format!("writing the outputs of {}", args.input.display()))?;
    print_summary(&written.report);
    if let Some(p) = &written.preview {
        println!("preview: {} frames at {:.1} fps (every {} input frame{}), {}×{} px", p.frames, p.fps, p.every_nth_frame, if p.every_nth_frame == 1 { "" } else { "s" }, p.width_px, p.height_px);
    }
    println!("wrote {} (report.html first)", written.dir.display());
    Ok(if written.report.passed() { Outcome::Pass } else { Outcome::ThresholdsFailed })
}

/// One row per track, then its failed checks with their frames, then the stage times.
fn print_summary(r: &RunReport) {
    println!("{}: {} frames at {:.2} fps ({:?}); verdict {}", r.input.path, r.input.frames, r.input.fps, r.input.kind, r.verdict.to_uppercase());
    println!("{:>5} {:>11} {:>7} {:>9} {:>8} {:>6} {:>6} {:>8} {:>8} {:>7} {:>8}  verdict", "track", "frames", "slide95", "pen_max", "gap_med", "limits", "coll", "pelv_g", "assist", "track", "jumps");
    println!("{:>5} {:>11} {:>7} {:>9} {:>8} {:>6} {:>6} {:>8} {:>8} {:>7} {:>8}", "", "", "mm/f", "mm", "mm", "", "frames", "max", "max mg", "mm", "");
    for t in &r.tracks {
        let m = &t.metrics;
        println!(
            "{:>5} {:>11} {:>7.2} {:>9.2} {:>8} {:>6} {:>6} {:>8.1} {:>8.2} {:>7.1} {:>8}  {}",
            t.id,
            format!("{}–{}", t.first_frame, t.first_frame + t.frames.saturating_sub(1)),
            m.foot_sliding_mm_per_frame.p95,
            m.penetration_mm.max,
            m.stance_ground_gap_mm.median.map(|g| format!("{g:.1}")).unwrap_or_else(|| "–".into()),
            m.joint_limit_violations.count,
            m.self_collision_frames,
            m.pelvis_acceleration_g.max,
            m.assist_force_fraction_of_weight.max,
            m.tracking_error_mm.mean,
            t.fidelity.root_jumps.frames.len(),
            if t.verdict.pass { "PASS" } else { "FAIL" }
        );
        for f in &t.verdict.failed {
            let frames = if f.frames.is_empty() {
                String::new()
            } else {
                let shown: Vec<String> = f.frames.iter().take(8).map(|x| (x + t.first_frame).to_string()).collect();
                format!(" at input frames {}{}", shown.join(", "), if f.frames.len() > 8 { format!(" (+{} more)", f.frames.len() - 8) } else { String::new() })
            };
            println!("      failed: {} = {:.3} > {:.3}{frames}", f.metric, f.value, f.limit);
        }
    }
    let times: Vec<String> = r.stages_s.iter().map(|s| format!("{} {:.1}", s.stage, s.seconds)).collect();
    println!("time (s): {}", times.join(", "));
}
