//! Tracking speed: box assignments per second of the SORT tracker (Kalman predict/update,
//! Hungarian on IoU, births and deaths) on synthetic crowds, beside a baseline in the same run:
//! the IoU matrix of every frame alone (the least any IoU tracker computes).
//! Run: `cargo bench --bench track`.

use std::time::Instant;

use mimic::config::TrackSection;
use mimic::track::{PixelBox, run};

/// `people` boxes walking with constant velocities (bouncing at the borders) for `frames`.
fn crowd(people: usize, frames: usize) -> Vec<Vec<PixelBox>> {
    let mut state: Vec<(f64, f64, f64, f64)> = (0..people).map(|k| {
        let a = k as f64 * 2.399;
        (100.0 + 1700.0 * (0.5 + 0.45 * a.sin()), 200.0 + 600.0 * (0.5 + 0.45 * a.cos()), 4.0 * a.cos(), 2.0 * (1.3 * a).sin())
    }).collect();
    (0..frames)
        .map(|_| {
            state
                .iter_mut()
                .map(|(x, y, vx, vy)| {
                    *x += *vx;
                    *y += *vy;
                    if !(0.0..1880.0).contains(x) { *vx = -*vx; }
                    if !(0.0..880.0).contains(y) { *vy = -*vy; }
                    PixelBox { x1: *x, y1: *y, x2: *x + 60.0, y2: *y + 180.0 }
                })
                .collect()
        })
        .collect()
}

fn main() {
    let cfg = TrackSection::default();
    for people in [1, 2, 5, 10, 20] {
        let frames = crowd(people, 20_000 / people.max(1) * 5);
        let boxes: usize = frames.iter().map(|f| f.len()).sum();
        let best = |f: &dyn Fn() -> f64| (0..5).map(|_| f()).fold(f64::INFINITY, f64::min);
        let track_s = best(&|| {
            let t = Instant::now();
            let tracks = run(&frames, &cfg);
            std::hint::black_box(&tracks);
            t.elapsed().as_secs_f64()
        });
        let iou_s = best(&|| {
            let t = Instant::now();
            let mut sink = 0.0;
            for w in frames.windows(2) {
                for a in &w[0] {
                    for b in &w[1] {
                        sink += a.iou(b);
                    }
                }
            }
            std::hint::black_box(sink);
            t.elapsed().as_secs_f64()
        });
        println!("{people:>2} people: {:>9.0} box assignments/s (tracker), IoU matrices alone {:>9.0} boxes/s, tracker/baseline time x{:.1}", boxes as f64 / track_s, boxes as f64 / iou_s, track_s / iou_s);
    }
}
