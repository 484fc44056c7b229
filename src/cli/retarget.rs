//! `mimic retarget <input> --out DIR [--format mimic|unitree]`: human motion → G1 trajectory
//! (`g1_motion.csv`) plus the solver's own figures (`retarget.json`).

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;

use mimic::body::HumanMotion;
use mimic::config::Config;
use mimic::perceive::{Observations, assign_tracks, from_sam3d_sequence, is_observations_file};
use mimic::io::g1_csv::{CsvLayout, write_robot_csv};
use mimic::io::{MotionInput, read_input};
use mimic::project::ProjectPaths;
use mimic::robot::{RobotConfig, RobotModel};

use super::Outcome;

#[derive(Debug, Args)]
pub struct RetargetArgs {
    /// Human motion: .bvh, .amc (+ .asf), OMOMO .pt, joint .npy; or camera-frame observations
    /// (`mimic track`'s observations.npz, a 3DB sequence .npz): one G1 motion per person in track_<id>/.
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
    let paths = ProjectPaths::discover()?;
    let robot = RobotConfig::load_named(&paths.robots_dir(), &config.robot.name)?;
    let model = RobotModel::load(&robot)?;
    let dir = args.out.clone().unwrap_or_else(|| paths.root.join("reports/out").join(first.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "retarget".into())));
    // camera-frame observations (any backend's, or a 3DB sequence): one world motion per person
    let mut obs = if is_observations_file(first) {
        Observations::read(first)?
    } else {
        match read_input(&args.inputs, &input)? {
            MotionInput::Mocap(human) => {
                retarget_one(&human, None, &robot, &model, config, &dir, layout, &args.format, first)?;
                return Ok(Outcome::Pass);
            }
            MotionInput::Sam3d(seq) => from_sam3d_sequence(&seq),
        }
    };
    if obs.frames.iter().flat_map(|f| &f.people).all(|p| p.track_id.is_none()) {
        assign_tracks(&mut obs, &config.track);
    }
    let world = mimic::ground::run(&obs, &config.ground, &config.smooth, &first.display().to_string())?;
    let g = &world.plane;
    println!(
        "{}: ground from {} foot points (inlier RMS {:.0} mm): camera {:.2} m up, looking {:.1}° down, roll {:.1}°; {} people",
        first.display(), g.points, 1000.0 * g.inlier_rms_m, g.camera_height_m, g.camera_pitch_down_rad.to_degrees(), g.camera_roll_rad.to_degrees(), world.people.len()
    );
    let mut placements = Vec::new();
    for person in &world.people {
        let contact_frames = [0, 1].map(|f| person.contact.iter().filter(|c| c[f] > 0.5).count());
        let smoothed = match (person.smoothing_latent_weight, person.smoothing_noise) {
            (Some(w), Some(n)) => format!(", smoothed with latent weight {w:.2} (bone-direction noise {n:.3})"),
            (Some(w), None) => format!(", smoothed with latent weight {w:.2}"),
            _ => String::new(),
        };
        println!(
            "track {}: frames {}–{} ({} interpolated, {} dropped), moved {:+.0} % along its ray onto the ground, root offsets ≤ {:.0} mm, contact L {} R {} frames, leaning {:.1}° from the ground's normal on average{smoothed}",
            person.track_id, person.first_frame, person.first_frame + person.motion.n_frames - 1, person.interpolated_frames, person.dropped_frames,
            100.0 * person.depth_shift, 1000.0 * person.root_offset_max_m, contact_frames[0], contact_frames[1], person.mean_lean_deg
        );
        let track_dir = dir.join(format!("track_{}", person.track_id));
        retarget_one(&person.motion, Some(&person.contact), &robot, &model, config, &track_dir, layout, &args.format, first)?;
        // report.json's placement fields, with the track and its contacts
        let mut entry = serde_json::to_value(mimic::pipeline::Placement::of(person))?;
        entry.as_object_mut().expect("a struct serialises to an object").extend([
            ("track".to_string(), serde_json::json!(person.track_id)),
            ("first_frame".to_string(), serde_json::json!(person.first_frame)),
            ("frames".to_string(), serde_json::json!(person.motion.n_frames)),
            ("contact_probability".to_string(), serde_json::json!({ "left": person.contact.iter().map(|c| c[0]).collect::<Vec<_>>(), "right": person.contact.iter().map(|c| c[1]).collect::<Vec<_>>() })),
        ]);
        placements.push(entry);
    }
    let report = serde_json::json!({ "schema": "mimic.world.v1", "source": first.display().to_string(), "ground": world.plane, "people": placements });
    let tmp = dir.join(".world.json.partial");
    std::fs::write(&tmp, serde_json::to_string_pretty(&report)? + "\n").and_then(|_| std::fs::rename(&tmp, dir.join("world.json")))?;
    println!("wrote {}", dir.join("world.json").display());
    Ok(Outcome::Pass)
}

/// Retargets one world-frame motion (its contacts given, or detected) into `dir` (g1_motion.csv, retarget.json) and prints its figures.
#[allow(clippy::too_many_arguments)]
fn retarget_one(human: &HumanMotion, contacts: Option<&[[f64; 2]]>, robot: &RobotConfig, model: &RobotModel, config: &Config, dir: &Path, layout: CsvLayout, format: &str, first: &Path) -> anyhow::Result<()> {
    let out = mimic::retarget::run_with_contacts(human, contacts, robot, model, &config.retarget).with_context(|| format!("retargeting {}", first.display()))?;
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let csv = dir.join("g1_motion.csv");
    write_robot_csv(&csv, &out.motion, &robot.joints, layout)?;
    mimic::io::write_human_world(&dir.join("human_world.npz"), human, contacts)?;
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
        "fidelity: root {:.0} mm off the scaled pelvis (median; max {:.0} at frame {}), heading {:.0}° off (median; max {:.0} at frame {}), {} root jumps (worst {:.0} mm beyond the human), pelvis acceleration max {:.1} g (human {:.1}), any link {:.1} g (human {:.1}), jerk ratio {:.2} (a link-by-link copy of the human would read {:.2}; like against like {:.2})",
        fi.root_deviation_median_mm, fi.root_deviation_max_mm, fi.root_deviation_max_frame, fi.root_heading_deviation_median_deg, fi.root_heading_deviation_max_deg, fi.root_heading_deviation_max_frame, fi.root_jumps.frames.len(), fi.root_jumps.worst_beyond_human_mm, pa.robot_max_g, pa.human_max_g, la.robot_max_g, la.human_max_g, fi.jerk_ratio, fi.jerk_ratio_link_mix, fi.jerk_ratio_matched
    );
    let worst = fi.position_error_mm.iter().max_by(|a, b| a.1.p95.total_cmp(&b.1.p95));
    if let Some((link, e)) = worst {
        println!("fidelity: largest position error vs the scaled human: {link} mean {:.0} p95 {:.0} max {:.0} mm (retarget.json has every correspondence)", e.mean, e.p95, e.max);
    }
    println!("wrote {} ({format})", csv.display());
    Ok(())
}

