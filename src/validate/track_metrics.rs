//! The per-clip metrics, exactly as docs/metrics.md defines them, computed from the replay
//! (MuJoCo contacts), the rapier distances, Rust FK and the two rollouts.

use std::collections::BTreeMap;

use serde::Serialize;

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MeanP95 {
    pub mean: f64,
    pub p95: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MaxMean {
    pub max: f64,
    pub mean: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MeanMax {
    pub mean: f64,
    pub max: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Median {
    /// `null` when no frame has a weight-bearing foot.
    pub median: Option<f64>,
    pub samples: usize,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LimitViolations {
    pub count: usize,
    pub max_rad: f64,
    /// Whose limits were checked, e.g. "urdf (g1_29dof.urdf)".
    pub limits: String,
    /// Violations per joint name (only joints with any).
    pub by_joint: BTreeMap<String, usize>,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Count {
    pub count: usize,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TrackingSuccess {
    pub phc: bool,
    pub beyondmimic: bool,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MinOnly {
    pub min: f64,
    /// The joint and frame where it occurs.
    pub joint: String,
    pub frame: usize,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MaxOnly {
    pub max: f64,
}

/// Peak acceleration of a link (g), from second differences of its origin × fps², and the
/// frames above the verdict's limit.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct AccelerationPeak {
    pub max: f64,
    pub link: String,
    pub frame: usize,
    pub frames_over_limit: Vec<usize>,
}

/// One MuJoCo/rapier contact-state disagreement.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Disagreement {
    pub frame: usize,
    pub foot: String,
    /// Signed distances (mm); `null` = farther than the contact tolerance.
    pub mujoco_mm: Option<f64>,
    pub rapier_mm: Option<f64>,
}

/// report.json `tracks[].metrics`. Units in the names; mm and mm/frame at the given fps.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TrackMetrics {
    pub foot_sliding_mm_per_frame: MeanP95,
    pub foot_sliding_fraction: f64,
    pub foot_contact_frames: usize,
    pub penetration_mm: MaxMean,
    pub penetration_fraction: f64,
    pub stance_ground_gap_mm: Median,
    pub joint_limit_violations: LimitViolations,
    /// Smallest distance of any joint to its nearest limit over the clip (rad; negative = beyond it).
    pub joint_limit_margin_rad: MinOnly,
    pub joint_velocity_violations: Count,
    pub joint_speed_over_cap_frames: usize,
    pub max_joint_speed_rad_s: f64,
    pub self_collision_frames: usize,
    pub self_collision_pairs: Vec<String>,
    pub self_collision_max_depth_mm: f64,
    pub jitter_m_per_s3: f64,
    /// Continuity (needs no human reference): the pelvis's peak acceleration, and any link's.
    pub pelvis_acceleration_g: AccelerationPeak,
    pub link_acceleration_g: AccelerationPeak,
    pub tracking_error_mm: MeanMax,
    pub joint_rmse_rad: BTreeMap<String, f64>,
    pub tracking_success: TrackingSuccess,
    pub free_tracking_error_mm: MeanMax,
    pub assist_force_fraction_of_weight: MeanMax,
    /// Frames where the assist force exceeds `max_assist_peak_fraction` of the weight.
    pub assist_force_frames_over_peak_limit: Vec<usize>,
    pub assist_torque_fraction_of_weight_m: MeanMax,
    pub free_rollout_s: f64,
    pub free_rollout_fell: bool,
    /// Sliding and foot penetration measured with rapier's contact states and depths.
    pub rapier_foot_sliding_mm_per_frame: MeanP95,
    pub rapier_foot_penetration_mm: MaxOnly,
    pub rapier_contact_agreement: f64,
    pub rapier_depth_diff_mm: MaxOnly,
    pub rapier_disagreements: Vec<Disagreement>,
}

/// The per-frame curves behind the metrics (not in report.json's metrics; plotted in report.html
/// and logged to the MCAP file). Per foot side where it says so; NaN where a value does not apply.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackSeries {
    pub fps: f64,
    /// Lowest sole point above the ground (m).
    pub foot_height_m: BTreeMap<String, Vec<f64>>,
    /// Sliding of the lowest sole point (mm/frame) on frames in contact with the previous one; NaN elsewhere.
    pub sliding_mm: BTreeMap<String, Vec<f64>>,
    /// Deepest robot–ground penetration (mm, 0 when none).
    pub penetration_mm: Vec<f64>,
    /// Distance to the nearest limit per joint (rad; negative = beyond it).
    pub joint_margin_rad: Vec<(String, Vec<f64>)>,
    pub pelvis_acceleration_g: Vec<f64>,
    /// Assisted rollout's assist force / weight.
    pub assist_force_fraction: Vec<f64>,
    /// Assisted rollout's mean body-position error (mm).
    pub tracking_error_mm: Vec<f64>,
    /// Foot in contact (within the tolerance) per engine.
    pub mujoco_contact: BTreeMap<String, Vec<bool>>,
    pub rapier_contact: BTreeMap<String, Vec<bool>>,
}

/// Mean of a slice (0 when empty).
pub fn mean(v: &[f64]) -> f64 {
    if v.is_empty() { 0.0 } else { v.iter().sum::<f64>() / v.len() as f64 }
}

/// Nearest-rank percentile (0 when empty): the smallest value with at least `p` % of samples ≤ it.
pub fn percentile(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let rank = ((p / 100.0) * s.len() as f64).ceil().max(1.0) as usize;
    s[rank.min(s.len()) - 1]
}

pub fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}
