//! Detect–track: SORT on per-frame person boxes (`sort_tracker.rs`), a constant-velocity Kalman
//! filter per box (`kalman_box.rs`).

mod kalman_box;
mod sort_tracker;

pub use kalman_box::{KalmanBox, PixelBox};
pub use sort_tracker::{SortTracker, Tracks, associate, run};
