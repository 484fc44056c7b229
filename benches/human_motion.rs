//! Parsing plus bone locking of a 10-minute, 30 fps BVH track (the Bandai walk repeated to
//! 18 000 frames), beside a baseline in the same run: reading the file and parsing every number
//! with no hierarchy, FK or locking (the least any reader must do).
//! Run: `cargo bench --bench human_motion` (needs ../shared/data).

use std::hint::black_box;
use std::time::Instant;

use mimic::body::lock_bones;
use mimic::io::bvh;

fn main() {
    let shared = mimic::project::ProjectPaths::discover().ok().and_then(|p| p.shared_data()).expect("shared data (set MIMIC_SHARED_DATA)");
    let src = shared.join("mocap/bandai_namco/dataset-1_walk_normal_001.bvh");
    let text = std::fs::read_to_string(&src).expect("shared Bandai walk BVH");
    let (head, motion) = text.split_at(text.find("MOTION").unwrap());
    let rows: Vec<&str> = motion.lines().skip(3).filter(|l| !l.trim().is_empty()).collect();
    let frames = 18_000;
    let mut big = String::with_capacity(frames * rows[0].len() + head.len() + 64);
    big.push_str(head);
    big.push_str(&format!("MOTION\nFrames: {frames}\nFrame Time: 0.0333333\n"));
    for k in 0..frames {
        big.push_str(rows[k % rows.len()]);
        big.push('\n');
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ten_minutes.bvh");
    std::fs::write(&path, &big).unwrap();

    let median = |runs: usize, f: &mut dyn FnMut()| {
        let mut v: Vec<f64> = (0..runs).map(|_| { let t = Instant::now(); f(); t.elapsed().as_secs_f64() }).collect();
        v.sort_by(f64::total_cmp);
        v[runs / 2]
    };
    let baseline = median(5, &mut || {
        let t = std::fs::read_to_string(&path).unwrap();
        let s: f64 = t.split_whitespace().filter_map(|w| w.parse::<f64>().ok()).sum();
        black_box(s);
    });
    let parse = median(5, &mut || { black_box(bvh::read_bvh(&path, None).unwrap()); });
    let m = bvh::read_bvh(&path, None).unwrap();
    let lock = median(5, &mut || { black_box(lock_bones(&m).unwrap()); });
    println!("10-minute 30 fps BVH track ({frames} frames, {} joints):", m.n_joints());
    println!("  baseline read + parse numbers: {:7.3} s", baseline);
    println!("  mimic parse (hierarchy, FK):   {:7.3} s  ({:.2}x baseline)", parse, parse / baseline);
    println!("  bone locking:                  {:7.3} s", lock);
    println!("  parse + lock:                  {:7.3} s  ({:.2}x baseline; target < 1 s)", parse + lock, (parse + lock) / baseline);
}
