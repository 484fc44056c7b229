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
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

pub fn run(args: BenchArgs, config: &Config) -> anyhow::Result<Outcome> {
    let BenchWhat::Perceive { videos, repeat } = args.what;
    let paths = ProjectPaths::discover()?;
    println!("{:<44} {:>6} {:>9} {:>7} {:>12} {:>12} {:>7}", "video", "frames", "size", "people", "decode fps", "+pose fps", "ratio");
    for video in &videos {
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
