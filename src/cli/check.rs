//! `mimic check <g1_motion.csv> --out DIR [--fps 30]`: validates any G1 trajectory (either CSV
//! layout) in MuJoCo and rapier and writes DIR/report.json (schema mimic.report.v1).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use mimic::config::Config;
use mimic::io::g1_csv::{CsvLayout, read_robot_csv};
use mimic::project::ProjectPaths;
use mimic::validate::{InputInfo, Report, Validator};

use super::Outcome;

#[derive(Debug, Args)]
pub struct CheckArgs {
    /// A robot trajectory CSV: mimic layout (header, quaternion wxyz) or unitree layout
    /// (no header, quaternion xyzw).
    pub motion: PathBuf,
    /// Output folder for report.json (default reports/out/<file stem>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Frame rate of a unitree-layout file, which stores no time (Hz; the mimic layout's time_s wins).
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
}

pub fn run(args: CheckArgs, config: &Config) -> anyhow::Result<Outcome> {
    let paths = ProjectPaths::discover()?;
    let robot = mimic::robot::RobotConfig::load_named(&paths.robots_dir(), &config.robot.name)?;
    let (motion, layout) = read_robot_csv(&args.motion, &robot.joints, args.fps)?;
    let validator = Validator::open(&paths, config)?;
    let track = validator
        .run(&motion, &config.validate, 0)
        .with_context(|| format!("validating {}", args.motion.display()))?;
    let out = args.out.unwrap_or_else(|| {
        paths.root.join("reports/out").join(args.motion.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "check".into()))
    });
    let engines = validator.engine_info(&config.validate, track.physics_dt_s);
    let kind = match layout {
        CsvLayout::Mimic => "g1_csv_mimic",
        CsvLayout::Unitree => "g1_csv_unitree",
    };
    let input = InputInfo { path: args.motion.display().to_string(), kind: kind.into(), fps: motion.fps, frames: motion.n_frames() };
    let report = Report::new(input, vec![track], engines);
    let path = report.write(&out).with_context(|| format!("writing the report into {}", out.display()))?;
    print_summary(&report);
    println!("report: {}", path.display());
    Ok(if report.passed() { Outcome::Pass } else { Outcome::ThresholdsFailed })
}

fn print_summary(r: &Report) {
    for t in &r.tracks {
        let m = &t.metrics;
        println!("track {} ({} frames): {}", t.id, t.frames, if t.verdict.pass { "PASS" } else { "FAIL" });
        println!("  foot sliding        mean {:.2} p95 {:.2} mm/frame ({:.1}% > threshold, {} contact foot-frames)", m.foot_sliding_mm_per_frame.mean, m.foot_sliding_mm_per_frame.p95, 100.0 * m.foot_sliding_fraction, m.foot_contact_frames);
        println!("  penetration         max {:.2} mean {:.2} mm ({:.1}% of frames > threshold)", m.penetration_mm.max, m.penetration_mm.mean, 100.0 * m.penetration_fraction);
        match m.stance_ground_gap_mm.median {
            Some(g) => println!("  stance ground gap   median {g:.2} mm over {} foot-frames", m.stance_ground_gap_mm.samples),
            None => println!("  stance ground gap   no weight-bearing foot found"),
        }
        println!("  joint limits        {} violations, max {:.4} rad ({})", m.joint_limit_violations.count, m.joint_limit_violations.max_rad, m.joint_limit_violations.limits);
        println!("  joint speed         {} over velocity limits, {} frames over the cap, max {:.2} rad/s", m.joint_velocity_violations.count, m.joint_speed_over_cap_frames, m.max_joint_speed_rad_s);
        println!("  self-collision      {} frames (max depth {:.1} mm)", m.self_collision_frames, m.self_collision_max_depth_mm);
        println!("  jitter              {:.1} m/s³", m.jitter_m_per_s3);
        let (pa, la) = (&m.pelvis_acceleration_g, &m.link_acceleration_g);
        println!("  acceleration        pelvis max {:.1} g (frame {}), any link max {:.1} g ({}, frame {})", pa.max, pa.frame, la.max, la.link, la.frame);
        println!("  tracking (assisted) mean {:.1} max {:.1} mm; assist force mean {:.3} max {:.3} of m·g", m.tracking_error_mm.mean, m.tracking_error_mm.max, m.assist_force_fraction_of_weight.mean, m.assist_force_fraction_of_weight.max);
        println!("  free rollout        {:.2} s{}; PHC {} BeyondMimic {}", m.free_rollout_s, if m.free_rollout_fell { " until a fall" } else { ", no fall" }, m.tracking_success.phc, m.tracking_success.beyondmimic);
        println!("  rapier agreement    {:.2}% of foot-frames, max depth difference {:.3} mm", 100.0 * m.rapier_contact_agreement, m.rapier_depth_diff_mm.max);
        for f in &t.verdict.failed {
            println!("  failed: {} = {:.3} > {:.3}{}", f.metric, f.value, f.limit, frame_list(&f.frames));
        }
    }
    let tm = &r.timing_s;
    println!("time: load {:.2} s, replay {:.2} s, assisted {:.2} s, free {:.2} s, rapier {:.3} s, metrics {:.3} s", tm.load_s, tm.replay_s, tm.assisted_rollout_s, tm.free_rollout_s, tm.rapier_s, tm.metrics_s);
}

/// " in frames 3, 4, 9 (+12 more)" for a per-frame check, "" for a clip-wide one.
fn frame_list(frames: &[usize]) -> String {
    if frames.is_empty() {
        return String::new();
    }
    let shown: Vec<String> = frames.iter().take(10).map(|f| f.to_string()).collect();
    let more = if frames.len() > 10 { format!(" (+{} more)", frames.len() - 10) } else { String::new() };
    format!(" in frame{} {}{more}", if frames.len() == 1 { "" } else { "s" }, shown.join(", "))
}
