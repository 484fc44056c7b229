//! How a degradation errs, measured the way FACTS §7 measured real 3DB output against Vicon:
//! per body part the slow (< 2 Hz) and fast RMS of each joint's 3D error relative to the root,
//! its constant offset removed; the bone-length coefficient of variation (against the true
//! length); jitter over the truth's.

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use super::VirtualCamera;
use crate::body::{BodyJoint, HumanMotion};
use crate::perceive::Observations;

/// The error profile of observations against the motion they were made from.
#[derive(Debug, Clone, Default, Serialize)]
pub struct DegradationProfile {
    /// Slow (< 2 Hz: a centred 0.5 s mean) RMS of the root-relative error, trunk / legs / arms (mm).
    pub slow_rms_mm: [f64; 3],
    /// What is left above it, the same parts (mm).
    pub fast_rms_mm: [f64; 3],
    /// Mean over bones of std/mean of the bone's length over its true length (fraction).
    pub bone_length_cv: f64,
    /// Mean jitter of the observed joints over the truth's (both in the camera frame).
    pub jitter_ratio: f64,
}

/// Part of a joint: 0 trunk, 1 legs, 2 arms (FACTS §7's rows).
pub fn part(j: BodyJoint) -> usize {
    use BodyJoint::*;
    match j {
        LeftShoulder | RightShoulder | LeftElbow | RightElbow | LeftWrist | RightWrist => 2,
        LeftHip | RightHip | LeftKnee | RightKnee | LeftAnkle | RightAnkle | LeftHeel | RightHeel | LeftToe | RightToe => 1,
        _ => 0,
    }
}

/// Measures `obs` (one person per frame) against `motion` seen by `camera`.
pub fn profile(motion: &HumanMotion, camera: &VirtualCamera, obs: &Observations) -> DegradationProfile {
    let n = motion.n_frames.min(obs.frames.len());
    let joints = BodyJoint::ALL;
    let truth: Vec<Vec<Vector3<f64>>> = (0..n)
        .map(|f| joints.iter().map(|j| (camera.camera_from_world * Point3::from(motion.canonical_position(f, *j).unwrap_or_default())).coords).collect())
        .collect();
    let seen: Vec<&[Vector3<f64>]> = (0..n).map(|f| obs.frames[f].people[0].keypoints_in_camera.as_slice()).collect();
    if n < 4 {
        return DegradationProfile::default();
    }
    let root = BodyJoint::Pelvis.index();
    let half = ((0.25 * obs.fps).round() as usize).max(1);
    let (mut slow, mut fast, mut count) = ([0.0; 3], [0.0; 3], [0usize; 3]);
    for (i, j) in joints.iter().enumerate().filter(|(i, _)| *i != root) {
        // root-relative error, its constant offset removed
        let e: Vec<Vector3<f64>> = (0..n).map(|f| (seen[f][i] - seen[f][root]) - (truth[f][i] - truth[f][root])).collect();
        let mean = e.iter().sum::<Vector3<f64>>() / n as f64;
        let e: Vec<Vector3<f64>> = e.iter().map(|v| v - mean).collect();
        for f in 0..n {
            let (a, b) = (f.saturating_sub(half), (f + half).min(n - 1));
            let low = e[a..=b].iter().sum::<Vector3<f64>>() / (b - a + 1) as f64;
            slow[part(*j)] += low.norm_squared();
            fast[part(*j)] += (e[f] - low).norm_squared();
            count[part(*j)] += 1;
        }
    }
    let rms = |s: [f64; 3]| [0, 1, 2].map(|p| 1000.0 * (s[p] / count[p].max(1) as f64).sqrt());
    let mut cv = Vec::new();
    for j in joints {
        let Some(p) = j.parent() else { continue };
        // against the truth's own length (mocap feet and derived joints vary a little)
        let l: Vec<f64> = (0..n).map(|f| (seen[f][j.index()] - seen[f][p.index()]).norm() / (truth[f][j.index()] - truth[f][p.index()]).norm().max(1e-9)).collect();
        let m = l.iter().sum::<f64>() / n as f64;
        cv.push((l.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n as f64).sqrt() / m.max(1e-9));
    }
    let jitter = |p: &dyn Fn(usize, usize) -> Vector3<f64>| {
        let mut s = 0.0;
        for f in 3..n {
            for i in 0..joints.len() {
                s += (p(f, i) - 3.0 * p(f - 1, i) + 3.0 * p(f - 2, i) - p(f - 3, i)).norm();
            }
        }
        s
    };
    let truth_jitter = jitter(&|f, i| truth[f][i]);
    DegradationProfile {
        slow_rms_mm: rms(slow),
        fast_rms_mm: rms(fast),
        bone_length_cv: cv.iter().sum::<f64>() / cv.len().max(1) as f64,
        jitter_ratio: jitter(&|f, i| seen[f][i]) / truth_jitter.max(1e-12),
    }
}
