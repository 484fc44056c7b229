//! Command-line front end: one file per subcommand. Raw flags become a plan before any work.

mod bench;
mod check;
mod inspect;
mod regress;
mod retarget;
mod robot_info;
mod track;
mod tune;
mod validate;

use std::path::PathBuf;

use clap::{Parser, Subcommand};

pub use bench::BenchArgs;
pub use check::CheckArgs;
pub use inspect::InspectArgs;
pub use regress::RegressArgs;
pub use retarget::RetargetArgs;
pub use robot_info::RobotArgs;
pub use track::TrackArgs;
pub use tune::TuneArgs;
pub use validate::ValidateArgs;

/// What a finished command reports to `main`, which turns it into the exit code.
pub enum Outcome {
    /// Everything ran and every threshold held (exit 0).
    Pass,
    /// Everything ran but a threshold failed (exit 1).
    ThresholdsFailed,
}

#[derive(Debug, Parser)]
#[command(name = "mimic", version, about = "Humanoid-robot motion from video and mocap, validated in physics")]
pub struct Cli {
    /// A TOML config file (defaults documented in docs/config.md).
    #[arg(long, global = true, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override any config key, e.g. `--set robot.name=unitree_g1` (repeatable).
    #[arg(long = "set", global = true, value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// The whole pipeline on a video, an observation/3DB file or mocap: report.html, report.json, MCAP, preview.mp4.
    Validate(ValidateArgs),
    /// Run scenario suites against a baseline (nightly physics regression); --merge joins shards.
    Regress(RegressArgs),
    /// Tune config weights on scenarios with Optuna (TPE, CMA-ES, NSGA-II): trials table, Pareto plot, best.toml.
    Tune(TuneArgs),
    /// Facts about the robot model: joints, limits, feet, mass.
    Robot(RobotArgs),
    /// What an input file holds: kind, fps, frames, people, joints, height, duration, distance.
    Inspect(InspectArgs),
    /// Validate a G1 trajectory CSV in MuJoCo and rapier; writes report.json.
    Check(CheckArgs),
    /// Retarget human motion to the robot; writes g1_motion.csv.
    Retarget(RetargetArgs),
    /// Benchmarks of whole stages (`mimic bench perceive VIDEO`).
    Bench(BenchArgs),
    /// Find and track every person in a video; writes observations.npz, tracks.json, overlay.mp4.
    Track(TrackArgs),
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<Outcome> {
    let config = mimic::config::Config::load(cli.config.as_deref(), &cli.overrides)?;
    match cli.command {
        Command::Validate(args) => validate::run(args, &config),
        Command::Regress(args) => regress::run(args, &config, &regress::Forwarded { config: cli.config.clone(), overrides: cli.overrides.clone() }),
        Command::Tune(args) => tune::run(args, &config),
        Command::Robot(args) => robot_info::run(args, &config),
        Command::Inspect(args) => inspect::run(args, &config),
        Command::Check(args) => check::run(args, &config),
        Command::Retarget(args) => retarget::run(args, &config),
        Command::Track(args) => track::run(args, &config),
        Command::Bench(args) => bench::run(args, &config),
    }
}
