//! The reconstruction benchmark on real mocap: a clip is seen by a virtual camera, degraded
//! (degradation.rs), put back in the world by the ground stage, and measured against itself
//! (world_metrics.rs) as an ablation: raw, + bone locking, + smoothing, + root optimisation,
//! + foot locking.

use serde::Serialize;

use super::{DegradationProfile, ReconMetrics, VirtualCamera, measure, observe, profile};
use crate::body::HumanMotion;
use crate::config::{GroundSection, ReconSection, SmoothSection};
use crate::ground::GroundError;

/// One clip's figures per stage of the ablation.
#[derive(Debug, Clone, Serialize)]
pub struct ReconRow {
    pub clip: String,
    pub frames: usize,
    /// (stage name, figures): raw, locked, root-optimised.
    pub stages: Vec<(String, ReconMetrics)>,
    /// Wall time of the full world stage (s).
    pub world_s: f64,
    /// Wall time of the world stage at each ablation stage, in `STAGES` order (s).
    pub stage_s: Vec<f64>,
    /// How the degraded observations err against the clip (FACTS §7's measures).
    pub degradation: DegradationProfile,
    /// The camera the full world stage recovered from the ground, beside the virtual one.
    pub camera: CameraRecovery,
}

/// The camera's height above the ground and its pitch, recovered and true. Both heights are
/// above the ground the feet stand on: the estimate's plane through its feet, and for the
/// truth the clip's lowest joint.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CameraRecovery {
    pub height_m: f64,
    pub truth_height_m: f64,
    /// How far the camera looks down from the horizontal (degrees).
    pub pitch_down_deg: f64,
    pub truth_pitch_down_deg: f64,
}

impl CameraRecovery {
    fn of(camera: &VirtualCamera, truth: &HumanMotion, plane: &crate::ground::GroundPlane) -> Self {
        let world_from_camera = camera.camera_from_world.inverse();
        let floor = truth.positions.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        let forward = world_from_camera.rotation * nalgebra::Vector3::z();
        Self {
            height_m: plane.camera_height_m,
            truth_height_m: world_from_camera.translation.vector.z - floor,
            pitch_down_deg: plane.camera_pitch_down_rad.to_degrees(),
            truth_pitch_down_deg: (-forward.z).clamp(-1.0, 1.0).asin().to_degrees(),
        }
    }
}

/// The ablation's stages: (name, lock bones, smooth, optimise the root, lock the feet).
pub const STAGES: [(&str, bool, bool, bool, bool); 5] =
    [("raw", false, false, false, false), ("+locking", true, false, false, false), ("+smoothing", true, true, false, false), ("+root opt", true, true, true, false), ("+foot lock", true, true, true, true)];

/// Runs the benchmark on one ground-truth motion (world, Z up).
pub fn run(clip: &str, truth: &HumanMotion, ground: &GroundSection, smooth: &SmoothSection, cfg: &ReconSection, seed: u64) -> Result<ReconRow, GroundError> {
    let camera = VirtualCamera::beside(truth, cfg);
    let obs = observe(truth, &camera, cfg, seed);
    let mut stages = Vec::new();
    let mut world_s = 0.0;
    let mut stage_s = Vec::new();
    let mut recovered = None;
    for (name, lock, smoothing, opt, feet) in STAGES {
        let g = GroundSection { lock_bones: lock, smooth: smoothing, optimise_root: opt, foot_lock: feet && ground.foot_lock, ..ground.clone() };
        let t0 = std::time::Instant::now();
        let world = crate::ground::run(&obs, &g, smooth, clip)?;
        let secs = t0.elapsed().as_secs_f64();
        stage_s.push(secs);
        if lock && smoothing && opt && feet {
            world_s = secs;
            recovered = Some(CameraRecovery::of(&camera, truth, &world.plane));
        }
        let person = world.people.first().ok_or_else(|| GroundError::NoUsableTrack { source_name: clip.into(), min_frames: g.min_track_frames, longest: 0 })?;
        stages.push((name.to_string(), measure(truth, &person.motion)));
    }
    let camera_recovery = recovered.expect("STAGES ends with the full world stage");
    Ok(ReconRow { clip: clip.to_string(), frames: truth.n_frames, stages, world_s, stage_s, degradation: profile(truth, &camera, &obs), camera: camera_recovery })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::BodyJoint;

    /// A walker (canonical skeleton) stepping forward 1.2 m/s for 2 s, legs swinging.
    fn walker() -> HumanMotion {
        let (skeleton, canonical) = BodyJoint::skeleton();
        let fps = 30.0;
        let n = 60;
        let mut positions = Vec::new();
        for f in 0..n {
            let t = f as f64 / fps;
            let x = 1.2 * t;
            let phase = (2.0 * std::f64::consts::PI * t).sin();
            positions.extend(crate::body::test_pose(x, phase));
        }
        HumanMotion { skeleton, fps, n_frames: n, positions, rotations: None, canonical, kind: "test".into() }
    }

    fn clean() -> ReconSection {
        ReconSection {
            trunk_bias_m: 0.0,
            leg_bias_m: 0.0,
            arm_bias_m: 0.0,
            trunk_jitter_m: 0.0,
            leg_jitter_m: 0.0,
            arm_jitter_m: 0.0,
            depth_drift_sigma: 0.0,
            depth_white_sigma: 0.0,
            scale_sigma: 0.0,
            bone_length_sigma: 0.0,
            shank_shortening: 0.0,
            outlier_rate: 0.0,
            ..ReconSection::default()
        }
    }

    #[test]
    fn without_degradation_the_raw_reconstruction_is_the_mocap() {
        let row = run("walker", &walker(), &GroundSection::default(), &SmoothSection::default(), &clean(), 7).unwrap();
        let raw = &row.stages[0].1;
        assert!(raw.w_mpjpe100_mm < 0.5 && raw.rte_percent < 0.05, "{raw:?}");
        assert!((raw.jitter_10m_s3 - raw.truth_jitter_10m_s3).abs() < 0.01 * raw.truth_jitter_10m_s3.max(1.0), "{raw:?}");
        // the clean walker's ground gives back the virtual camera: its configured height above
        // the floor and the pitch of a look from there at the mean pelvis 4 m away
        let (c, cfg) = (&row.camera, clean());
        assert!((c.truth_height_m - cfg.camera_height_m).abs() < 1e-9, "{c:?}");
        assert!((c.height_m - c.truth_height_m).abs() < 0.02 && (c.pitch_down_deg - c.truth_pitch_down_deg).abs() < 0.5, "{c:?}");
        let pelvis_z = (0..60).map(|f| walker().canonical_position(f, BodyJoint::Pelvis).unwrap().z).sum::<f64>() / 60.0;
        let floor = walker().positions.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        let expected = ((floor + cfg.camera_height_m - pelvis_z) / cfg.camera_distance_m).atan().to_degrees();
        assert!((c.truth_pitch_down_deg - expected).abs() < 0.01, "{c:?} against {expected}");
    }

    #[test]
    fn the_degradation_is_seeded_and_the_root_optimisation_puts_the_feet_on_the_ground() {
        let (truth, cfg, ground) = (walker(), ReconSection::default(), GroundSection::default());
        let a = run("walker", &truth, &ground, &SmoothSection::default(), &cfg, 3).unwrap();
        let b = run("walker", &truth, &ground, &SmoothSection::default(), &cfg, 3).unwrap();
        let c = run("walker", &truth, &ground, &SmoothSection::default(), &cfg, 4).unwrap();
        assert_eq!(serde_json::to_string(&a.stages).unwrap(), serde_json::to_string(&b.stages).unwrap());
        assert_ne!(serde_json::to_string(&a.stages).unwrap(), serde_json::to_string(&c.stages).unwrap());
        // degraded: errors of the size FACTS §7 describes, and the penetration term works
        let (raw, opt) = (&a.stages[0].1, &a.stages.last().expect("stages").1);
        assert!(raw.wa_mpjpe100_mm > 20.0 && raw.jitter_10m_s3 > 5.0 * raw.truth_jitter_10m_s3, "{raw:?}");
        assert!(opt.penetration_mean_mm < 0.5 * raw.penetration_mean_mm && opt.penetration_mean_mm < 5.0, "{raw:?} → {opt:?}");
    }

    #[test]
    fn the_degradation_keeps_rigid_parts_rigid_and_bones_within_a_few_percent_of_their_length() {
        // FACTS §7: 3DB's bone lengths vary by 1.6–3.0 % (a body model's output), left and right equal
        let (truth, cfg) = (walker(), ReconSection::default());
        let camera = VirtualCamera::beside(&truth, &cfg);
        let obs = observe(&truth, &camera, &cfg, 5);
        let p = crate::recon::profile(&truth, &camera, &obs);
        assert!(p.bone_length_cv > 0.005 && p.bone_length_cv < 0.04, "{p:?}");
        let width = |f: usize, a: BodyJoint, b: BodyJoint| {
            let k = &obs.frames[f].people[0].keypoints_in_camera;
            (k[a.index()] - k[b.index()]).norm() / (truth.canonical_position(f, a).unwrap() - truth.canonical_position(f, b).unwrap()).norm()
        };
        for (a, b) in [(BodyJoint::LeftHip, BodyJoint::RightHip), (BodyJoint::LeftShoulder, BodyJoint::RightShoulder)] {
            // the two sides of the pelvis and of the thorax move as one body: their distance changes
            // only with the bone-scale wobbles (a few %), never by the bias's centimetres
            let r: Vec<f64> = (0..truth.n_frames).map(|f| width(f, a, b)).collect();
            assert!(r.iter().all(|x| (x - 1.0).abs() < 0.08), "{a:?}–{b:?} width over the truth's: {r:?}");
        }
        assert!(p.slow_rms_mm.iter().all(|e| *e > 5.0), "a degradation that errs: {p:?}");
    }

    #[test]
    fn a_person_bending_over_on_still_feet_keeps_the_ground_level_by_the_balance_axis() {
        // feet still (the plane has only the prior about them), the upper body bending 0 → 80° → 0
        // forward about the hips: the pelvis-to-neck axis leans tens of degrees on average, the
        // trunk's centroid over the ankles a few
        let (skeleton, canonical) = BodyJoint::skeleton();
        let (fps, n) = (30.0, 60);
        let upper = [BodyJoint::Spine, BodyJoint::Chest, BodyJoint::Neck, BodyJoint::Head, BodyJoint::LeftShoulder, BodyJoint::RightShoulder, BodyJoint::LeftElbow, BodyJoint::RightElbow, BodyJoint::LeftWrist, BodyJoint::RightWrist];
        let mut positions = Vec::new();
        for f in 0..n {
            let bend = 80f64.to_radians() * (std::f64::consts::PI * f as f64 / (n - 1) as f64).sin().powi(2);
            let turn = nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::y_axis(), bend);
            let mut pose = crate::body::test_pose(0.0, 0.0);
            let pelvis = pose[BodyJoint::Pelvis.index()];
            for j in upper {
                pose[j.index()] = pelvis + turn * (pose[j.index()] - pelvis);
            }
            positions.extend(pose);
        }
        let truth = HumanMotion { skeleton, fps, n_frames: n, positions, rotations: None, canonical, kind: "test".into() };
        let mean_lean = |top: &dyn Fn(&[nalgebra::Vector3<f64>]) -> nalgebra::Vector3<f64>, bottom: &dyn Fn(&[nalgebra::Vector3<f64>]) -> nalgebra::Vector3<f64>| {
            let u: nalgebra::Vector3<f64> = (0..n).map(|f| (top(truth.frame_positions(f)) - bottom(truth.frame_positions(f))).normalize()).sum();
            u.normalize().z.acos().to_degrees()
        };
        let p = |j: BodyJoint| move |x: &[nalgebra::Vector3<f64>]| x[j.index()];
        let balance = mean_lean(&|x| (x[0] + x[1] + x[2]) / 3.0, &|x| (x[BodyJoint::LeftAnkle.index()] + x[BodyJoint::RightAnkle.index()]) / 2.0);
        let neck = mean_lean(&p(BodyJoint::Neck), &p(BodyJoint::Pelvis));
        assert!(neck > 30.0 && balance < 12.0, "neck axis {neck:.1}°, balance axis {balance:.1}°");
        let cfg = clean();
        let camera = VirtualCamera::beside(&truth, &cfg);
        let world = crate::ground::run(&observe(&truth, &camera, &cfg, 1), &GroundSection::default(), &SmoothSection::default(), "bend").unwrap();
        let up_in_camera = camera.camera_from_world.rotation * nalgebra::Vector3::z();
        let tilt = world.plane.up().angle(&up_in_camera).to_degrees();
        assert!((tilt - balance).abs() < 1.0 && tilt < 12.0, "ground tilted {tilt:.1}° (balance axis {balance:.1}°)");
    }
}
