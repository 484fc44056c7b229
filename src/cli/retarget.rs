//! `mimic retarget <input> --out DIR [--format mimic|unitree]`: human motion → G1 trajectory
//! (`g1_motion.csv`) plus the solver's own figures (`retarget.json`).

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;

use mimic::config::Config;
use mimic::io::g1_csv::{CsvLayout, write_robot_csv};
use mimic::io::{MotionInput, read_input};
use mimic::project::ProjectPaths;
use mimic::robot::{RobotConfig, RobotModel};

use super::Outcome;

#[derive(Debug, Args)]
pub struct RetargetArgs {
    /// Human motion: .bvh, .amc (+ .asf), OMOMO .pt, joint .npy.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Output folder (default reports/out/<input stem>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// CSV layout: mimic (header, quaternion wxyz) or unitree (no header, quaternion xyzw).
    #[arg(long, default_value = "mimic")]
    pub format: String,
    /// ASF skeleton for an .amc input (default: NN.asf beside NN_MM.amc).
    #[arg(long, value_name = "FILE")]
    pub asf: Option<PathBuf>,
}

pub fn run(args: RetargetArgs, config: &Config) -> anyhow::Result<Outcome> {
    let layout = CsvLayout::parse(&args.format).map_err(anyhow::Error::msg)?;
    let mut input = config.input.clone();
    if let Some(asf) = &args.asf {
        input.asf = asf.to_string_lossy().into_owned();
    }
    let first = &args.inputs[0];
    let human = match read_input(&args.inputs, &input)? {
        MotionInput::Mocap(m) => m,
        MotionInput::Sam3d(_) => bail!(
            "{}: SAM 3D Body outputs are camera-space per-frame estimates; they need the world-coordinate stage (tracking, smoothing, root optimisation), which is not built yet; fix: retarget a mocap file (.bvh, .amc, .pt, .npy)",
            first.display()
        ),
    };
    let paths = ProjectPaths::discover()?;
    let robot = RobotConfig::load_named(&paths.robots_dir(), &config.robot.name)?;
    let model = RobotModel::load(&robot)?;
    let out = mimic::retarget::run(&human, &robot, &model, &config.retarget).with_context(|| format!("retargeting {}", first.display()))?;
    let dir = args.out.unwrap_or_else(|| paths.root.join("reports/out").join(first.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "retarget".into())));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let csv = dir.join("g1_motion.csv");
    write_robot_csv(&csv, &out.motion, &robot.joints, layout)?;
    let stats_path = dir.join("retarget.json");
    let tmp = dir.join(".retarget.json.partial");
    std::fs::write(&tmp, serde_json::to_string_pretty(&out.stats)? + "\n").and_then(|_| std::fs::rename(&tmp, &stats_path))?;
    let s = &out.stats;
    println!(
        "retargeted {} frames at {} fps in {:.2} s ({:.0} frames/s): scale {:.3} (arms {:.3}), contacts L {} R {} frames, stage-1 drift max {:.2} mm, {} frames over velocity limits, {} over the speed cap ({} not demanded by the human)",
        s.frames, out.motion.fps, s.solve_s, s.frames as f64 / s.solve_s, s.scale, s.arm_scale, s.contact_frames[0], s.contact_frames[1], 1000.0 * s.stage1_drift_max_m, s.velocity_limit_frames.len(), s.speed_cap_frames.len(), s.speed_cap_frames_not_demanded.len()
    );
    match &s.deepest_proxy_collision {
        Some(c) => println!("self-collision proxies overlap in {} frames (deepest {:.1} mm, {} / {})", s.proxy_collision_frames.len(), -1000.0 * c.gap_m, c.link_a, c.link_b),
        None => println!("no self-collision proxy overlap ({} link pairs kept {:.0} mm apart)", s.collision_pairs_checked, 1000.0 * config.retarget.collision_margin_m),
    }
    let fi = &s.fidelity;
    let (pa, la) = (&fi.pelvis_acceleration, &fi.link_acceleration);
    println!(
        "fidelity: root {:.0} mm off the scaled pelvis (median; max {:.0} at frame {}), {} root jumps (worst {:.0} mm beyond the human), pelvis acceleration max {:.1} g (human {:.1}), any link {:.1} g (human {:.1}), jerk ratio {:.2}",
        fi.root_deviation_median_mm, fi.root_deviation_max_mm, fi.root_deviation_max_frame, fi.root_jumps.frames.len(), fi.root_jumps.worst_beyond_human_mm, pa.robot_max_g, pa.human_max_g, la.robot_max_g, la.human_max_g, fi.jerk_ratio
    );
    let worst = fi.position_error_mm.iter().max_by(|a, b| a.1.p95.total_cmp(&b.1.p95));
    if let Some((link, e)) = worst {
        println!("fidelity: largest position error vs the scaled human: {link} mean {:.0} p95 {:.0} max {:.0} mm (retarget.json has every correspondence)", e.mean, e.p95, e.max);
    }
    println!("wrote {} ({})", csv.display(), args.format);
    Ok(Outcome::Pass)
}
