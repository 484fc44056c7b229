//! The reconstruction benchmark (`mimic bench recon`): mocap seen by a virtual camera with a
//! documented degradation (`degradation.rs`), back through the world stage, measured against
//! the mocap (`world_metrics.rs`) per ablation stage (`recon_bench.rs`).

mod degradation;
mod degradation_profile;
mod recon_bench;
mod world_metrics;

pub use degradation::{VirtualCamera, observe};
pub use degradation_profile::{DegradationProfile, profile};
pub use recon_bench::{ReconRow, STAGES, run};
pub use world_metrics::{ReconMetrics, measure, rigid_align};
