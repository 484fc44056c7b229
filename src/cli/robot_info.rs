//! `mimic robot info`: the actuated joints in order with limits, the feet and the total mass.

use anyhow::Context;
use clap::{Args, Subcommand};

use mimic::config::Config;
use mimic::project::ProjectPaths;
use mimic::robot::{RobotConfig, RobotModel};

use super::Outcome;

#[derive(Debug, Args)]
pub struct RobotArgs {
    #[command(subcommand)]
    pub command: RobotCommand,
}

#[derive(Debug, Subcommand)]
pub enum RobotCommand {
    /// Print the actuated joints (MJCF order) with limits, the foot bodies and the total mass.
    Info {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(args: RobotArgs, config: &Config) -> anyhow::Result<Outcome> {
    let RobotCommand::Info { json } = args.command;
    let paths = ProjectPaths::discover()?;
    let robot = RobotConfig::load_named(&paths.robots_dir(), &config.robot.name)?;
    let model = RobotModel::load(&robot).with_context(|| format!("loading robot '{}'", robot.name))?;
    if json {
        let joints: Vec<_> = model
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| serde_json::json!({"index": i, "name": j.name, "limits": j.limits}))
            .collect();
        let feet: Vec<_> = robot.feet.iter().map(|f| serde_json::json!({"side": f.side, "body": f.body})).collect();
        let out = serde_json::json!({
            "robot": robot.name,
            "urdf": robot.urdf_path(),
            "mjcf": robot.mjcf_path(),
            "limits_source": robot.limits.source,
            "joints": joints,
            "feet": feet,
            "total_mass_kg": model.total_mass_kg(),
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(Outcome::Pass);
    }
    println!("robot: {} ({})", robot.name, robot.description);
    println!("model: {}", robot.urdf_path().display());
    println!("       {}", robot.mjcf_path().display());
    println!("source: {} {} (sha256 {})", robot.source.package, robot.source.version, robot.source.sha256);
    println!("limits: from the {:?} (official)", robot.limits.source);
    println!();
    println!("{:>3}  {:<28} {:>9} {:>9} {:>10} {:>9}", "#", "joint (MJCF order)", "lower rad", "upper rad", "vel rad/s", "effort Nm");
    for (i, j) in model.joints.iter().enumerate() {
        let l = j.limits;
        println!(
            "{:>3}  {:<28} {:>9.4} {:>9.4} {:>10.1} {:>9.1}",
            i, j.name, l.lower_rad, l.upper_rad, l.velocity_rad_per_s, l.effort_nm
        );
    }
    println!();
    for foot in &robot.feet {
        let lowest = foot
            .sole_spheres
            .iter()
            .map(|s| s.center_in_foot[2] - s.radius_m)
            .fold(f64::INFINITY, f64::min);
        println!(
            "foot {:<5}  body {:<24} sole: mesh + {} spheres, lowest point z = {:.3} m in the foot frame",
            foot.side,
            foot.body,
            foot.sole_spheres.len(),
            lowest
        );
    }
    println!();
    println!("total mass: {:.3} kg ({} links)", model.total_mass_kg(), model.links.len());
    Ok(Outcome::Pass)
}
