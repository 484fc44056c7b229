//! Detect–track: SORT on per-frame person boxes (`sort_tracker.rs`), a constant-velocity Kalman
//! filter per box (`kalman_box.rs`), tracklets joined across long occlusions (`tracklet_link.rs`), what the tracks cover
//! (`track_summary.rs`).

mod kalman_box;
mod sort_tracker;
mod track_summary;
mod tracklet_link;

pub use kalman_box::{KalmanBox, PixelBox};
pub use sort_tracker::{SortTracker, Tracks, associate, run};
pub use track_summary::{TrackSpan, TrackSummary};
pub use tracklet_link::link_tracklets;
