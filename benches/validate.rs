//! Validation of a 10 s, 30 fps G1 clip (replay + assisted and free rollouts at ≥ 500 Hz + rapier
//! + metrics), split per part, beside a baseline in the same run: the kinematic replay alone
//! (one mj_kinematics + mj_collision per frame, the least a physics check must do).
//! The clip: the standing pose with the pelvis swaying and bobbing and the arms swinging, so
//! contacts, PD and assist all work. Run: `cargo bench --bench validate`.

use std::time::Instant;

use mimic::config::Config;
use mimic::validate::{Validator, standing_motion};

fn main() {
    let paths = mimic::project::ProjectPaths::discover().expect("project root");
    let config = Config::default();
    let t = Instant::now();
    let v = Validator::open(&paths, &config).expect("validator (run scripts/setup)");
    let load_s = t.elapsed().as_secs_f64();
    let mut m = standing_motion(&v, 30.0, 300).unwrap();
    let sh = [v.model.joint_index("left_shoulder_pitch_joint").unwrap(), v.model.joint_index("right_shoulder_pitch_joint").unwrap()];
    for f in 0..m.n_frames() {
        let t = f as f64 / 30.0;
        m.root_in_world[f].y += 0.02 * (2.0 * t).sin();
        m.root_in_world[f].z -= 0.01 * (1.0 - (4.0 * t).cos());
        m.q[f][sh[0]] = 0.4 * (3.0 * t).sin();
        m.q[f][sh[1]] = -0.4 * (3.0 * t).sin();
    }
    let runs = 3;
    let mut totals = Vec::new();
    let mut last = None;
    for _ in 0..runs {
        let t = Instant::now();
        let r = v.run(&m, &config.validate, 0).unwrap();
        totals.push(t.elapsed().as_secs_f64());
        last = Some(r);
    }
    let mut base = Vec::new();
    for _ in 0..runs {
        let t = Instant::now();
        v.mujoco.replay(&m).unwrap();
        base.push(t.elapsed().as_secs_f64());
    }
    totals.sort_by(f64::total_cmp);
    base.sort_by(f64::total_cmp);
    let (total, baseline) = (totals[runs / 2], base[runs / 2]);
    let r = last.unwrap();
    let tm = &r.timing;
    println!("validate 10 s @ 30 fps (300 frames), median of {runs} runs; engine load once {load_s:.2} s");
    println!("  replay            {:.3} s", tm.replay_s);
    println!("  assisted rollout  {:.3} s  (physics dt {:.5} s)", tm.assisted_rollout_s, r.physics_dt_s);
    println!("  free rollout      {:.3} s", tm.free_rollout_s);
    println!("  rapier + FK       {:.3} s", tm.rapier_s);
    println!("  metrics           {:.3} s", tm.metrics_s);
    println!("  total             {total:.3} s  (target ≤ 5 s: {:.2}× of the budget; {:.2}× real time)", total / 5.0, total / 10.0);
    println!("  baseline (replay only) {baseline:.3} s; full validation = {:.1}× the baseline", total / baseline);
}
