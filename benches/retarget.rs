//! Retargeting speed, one thread: frames per second of the per-frame loop (two IK stages, the
//! second under the self-collision and floor constraints) on real mocap, beside a baseline in the same run: one FK and the 14 task Jacobians
//! per frame (a single linearisation, the least any Jacobian-based IK must do per frame).
//! Run: `cargo bench --bench retarget [-- CLIP...]` (clips relative to ../shared/data; default:
//! the short, fast clips that are slowest per frame, then the long ones); `MIMIC_BENCH_REPEATS`
//! sets the runs per clip (default 5, median quoted).

use std::time::Instant;

use mimic::config::Config;
use mimic::io::{MotionInput, read_input};
use mimic::robot::{RobotConfig, RobotModel};
use nalgebra::{Isometry3, Vector3};

fn main() {
    let paths = mimic::project::ProjectPaths::discover().expect("project root");
    let shared = paths.shared_data().expect("shared data (set MIMIC_SHARED_DATA)");
    let robot = RobotConfig::load_named(&paths.robots_dir(), "unitree_g1").unwrap();
    let model = RobotModel::load(&robot).unwrap();
    let config = Config::default();
    let named: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let default = ["mocap/cmu/02_01.amc", "mocap/cmu/02_03.amc", "mocap/bandai_namco/dataset-1_dash_normal_001.bvh", "mocap/cmu/02_06.amc", "mocap/cmu/02_05.amc", "mocap/bandai_namco/dataset-1_walk_normal_001.bvh", "mocap/bandai_namco/dataset-1_slash_normal_001.bvh"];
    let clips: Vec<String> = if named.is_empty() { default.iter().map(|c| c.to_string()).collect() } else { named };
    let repeats: usize = std::env::var("MIMIC_BENCH_REPEATS").ok().and_then(|v| v.parse().ok()).unwrap_or(5).max(1);
    for clip in &clips {
        let MotionInput::Mocap(human) = read_input(&[shared.join(clip)], &config.input).unwrap() else { panic!() };
        let mut loops = Vec::new();
        // the loop without its first frame (solved three times from the standing pose: the
        // issue's speed line may leave it out)
        let mut after_first = Vec::new();
        let mut last = None;
        for _ in 0..repeats {
            let out = mimic::retarget::run(&human, &robot, &model, &config.retarget).unwrap();
            loops.push(out.stats.per_frame_loop_s);
            after_first.push(out.stats.per_frame_loop_s - out.stats.first_frame_s);
            last = Some(out);
        }
        loops.sort_by(f64::total_cmp);
        after_first.sort_by(f64::total_cmp);
        let out = last.unwrap();
        let n = out.stats.frames;
        // baseline: FK + 14 point Jacobians per frame at the retargeted poses
        let links: Vec<usize> = robot.retarget.correspondences.iter().map(|c| model.link_id(&c.link).unwrap()).collect();
        let mut poses = vec![Isometry3::identity(); model.links.len()];
        let t = Instant::now();
        let mut sink = 0.0;
        for f in 0..n {
            let root = out.motion.world_from_root(f);
            model.forward_kinematics_into(&root, &out.motion.q[f], &mut poses).unwrap();
            for l in &links {
                sink += model.point_jacobian(&poses, &root, *l, &Vector3::zeros())[(0, 0)];
            }
        }
        let base = t.elapsed().as_secs_f64();
        std::hint::black_box(sink);
        let loop_s = loops[loops.len() / 2];
        println!(
            "{clip}: {n} frames, loop {:.0} frames/s, {:.0} after the first frame (medians of {repeats}; {:.1} IK iterations/frame), setup {:.3} s once; baseline one linearisation/frame {:.0} frames/s; retargeting costs {:.0}× the baseline",
            n as f64 / loop_s,
            (n - 1) as f64 / after_first[after_first.len() / 2],
            out.stats.mean_iterations,
            out.stats.setup_s,
            n as f64 / base,
            loop_s / base
        );
    }
}
