//! Synthetic per-frame camera observations from world mocap, degraded the way real 3DB output
//! errs (FACTS §7): a shank 13 % short, a shared bone-scale wobble, a slow per-joint bias twice
//! as large along depth, white jitter, a slowly drifting root depth, isolated arm outliers.
//! Seeded: the same seed gives the same observations.

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

use crate::body::{BodyJoint, HumanMotion};
use crate::config::ReconSection;
use crate::perceive::{FrameObservation, Intrinsics, KeypointSet, Observations, PersonObservation};
use crate::track::PixelBox;

/// A static pinhole camera placed beside the motion.
#[derive(Debug, Clone, Copy)]
pub struct VirtualCamera {
    pub camera_from_world: Isometry3<f64>,
    pub intrinsics: Intrinsics,
    pub image_size_px: (usize, usize),
}

impl VirtualCamera {
    /// `distance_m` from the mean pelvis, across the main direction of travel, `height_m` up,
    /// looking at the mean pelvis; a 1280 × 720 image with f = √(W² + H²).
    pub fn beside(motion: &HumanMotion, cfg: &ReconSection) -> Self {
        let pelvis: Vec<Vector3<f64>> = (0..motion.n_frames).filter_map(|f| motion.canonical_position(f, BodyJoint::Pelvis)).collect();
        let mean = pelvis.iter().sum::<Vector3<f64>>() / pelvis.len().max(1) as f64;
        let travel = pelvis.last().copied().unwrap_or(mean) - pelvis.first().copied().unwrap_or(mean);
        let travel = Vector3::new(travel.x, travel.y, 0.0).try_normalize(1e-6).unwrap_or_else(Vector3::x);
        let side = Vector3::z().cross(&travel);
        let floor = motion.positions.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        let eye = Vector3::new(mean.x, mean.y, floor) + side * cfg.camera_distance_m + Vector3::z() * cfg.camera_height_m;
        let fwd = (mean - eye).normalize();
        let right = fwd.cross(&Vector3::z()).normalize();
        let down = fwd.cross(&right);
        let world_from_cam = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[right, down, fwd]));
        let world_from_camera = Isometry3::from_parts(Translation3::from(eye), UnitQuaternion::from_rotation_matrix(&world_from_cam));
        let (w, h) = (1280, 720);
        Self { camera_from_world: world_from_camera.inverse(), intrinsics: Intrinsics::from_frame_size(w, h), image_size_px: (w, h) }
    }
}

/// A discrete Ornstein–Uhlenbeck process: x ← a·x + √(1 − a²)·σ·n, a = e^(−dt/τ) (stationary σ).
struct Slow {
    a: f64,
    sigma: f64,
    x: f64,
}

impl Slow {
    fn new(dt_s: f64, tau_s: f64, sigma: f64, rng: &mut StdRng) -> Self {
        let n: f64 = StandardNormal.sample(rng);
        Self { a: (-dt_s / tau_s.max(1e-9)).exp(), sigma, x: sigma * n }
    }

    fn step(&mut self, rng: &mut StdRng) -> f64 {
        let n: f64 = StandardNormal.sample(rng);
        self.x = self.a * self.x + (1.0 - self.a * self.a).sqrt() * self.sigma * n;
        self.x
    }
}

/// Per-joint error size (m): slow bias across the ray and white jitter, by body part.
fn joint_sigmas(j: BodyJoint, cfg: &ReconSection) -> (f64, f64) {
    use BodyJoint::*;
    match j {
        LeftShoulder | RightShoulder | LeftElbow | RightElbow | LeftWrist | RightWrist => (cfg.arm_bias_m, cfg.arm_jitter_m),
        LeftHip | RightHip | LeftKnee | RightKnee | LeftAnkle | RightAnkle | LeftHeel | RightHeel | LeftToe | RightToe => (cfg.leg_bias_m, cfg.leg_jitter_m),
        _ => (cfg.trunk_bias_m, cfg.trunk_jitter_m),
    }
}

/// The motion's canonical joints seen by `camera`, degraded; one track (id 1).
pub fn observe(motion: &HumanMotion, camera: &VirtualCamera, cfg: &ReconSection, seed: u64) -> Observations {
    let mut rng = StdRng::seed_from_u64(seed);
    let dt = 1.0 / motion.fps;
    let joints = BodyJoint::ALL;
    // per joint and camera axis a slow bias (depth = camera z, twice as large)
    let mut bias: Vec<[Slow; 3]> = joints
        .iter()
        .map(|j| {
            let (s, _) = joint_sigmas(*j, cfg);
            [Slow::new(dt, cfg.bias_time_s, s, &mut rng), Slow::new(dt, cfg.bias_time_s, s, &mut rng), Slow::new(dt, cfg.bias_time_s, cfg.depth_factor * s, &mut rng)]
        })
        .collect();
    let mut scale = Slow::new(dt, cfg.scale_time_s, cfg.scale_sigma, &mut rng);
    let mut depth = Slow::new(dt, cfg.depth_drift_time_s, cfg.depth_drift_sigma, &mut rng);
    let k = camera.intrinsics;
    let frames = (0..motion.n_frames)
        .map(|f| {
            let world: Vec<Vector3<f64>> = joints.iter().map(|j| motion.canonical_position(f, *j).expect("canonical joints present")).collect();
            let mut cam: Vec<Vector3<f64>> = world.iter().map(|p| (camera.camera_from_world * Point3::from(*p)).coords).collect();
            // pose error: the shank short, the foot carried with the ankle
            for (knee, ankle, heel, toe) in [
                (BodyJoint::LeftKnee, BodyJoint::LeftAnkle, BodyJoint::LeftHeel, BodyJoint::LeftToe),
                (BodyJoint::RightKnee, BodyJoint::RightAnkle, BodyJoint::RightHeel, BodyJoint::RightToe),
            ] {
                let shift = (cam[knee.index()] - cam[ankle.index()]) * cfg.shank_shortening;
                for j in [ankle, heel, toe] {
                    cam[j.index()] += shift;
                }
            }
            let pelvis = cam[BodyJoint::Pelvis.index()];
            let s = 1.0 + scale.step(&mut rng);
            let white_depth: f64 = StandardNormal.sample(&mut rng);
            let e = depth.step(&mut rng) + cfg.depth_white_sigma * white_depth;
            for (i, p) in cam.iter_mut().enumerate() {
                let (_, white) = joint_sigmas(joints[i], cfg);
                let n = Vector3::new(StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng)) * white;
                let b = Vector3::new(bias[i][0].step(&mut rng), bias[i][1].step(&mut rng), bias[i][2].step(&mut rng));
                *p = pelvis + (*p - pelvis) * s + b + n + pelvis * e;
            }
            if rng.random::<f64>() < cfg.outlier_rate {
                let arm = [BodyJoint::LeftElbow, BodyJoint::RightElbow, BodyJoint::LeftWrist, BodyJoint::RightWrist][rng.random_range(0..4)];
                let dir = Vector3::new(StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng)).normalize();
                cam[arm.index()] += dir * rng.random_range(0.15..0.25);
            }
            let px: Vec<Vector2<f64>> = cam.iter().map(|p| k.project(p)).collect();
            let (x1, y1, x2, y2) = px.iter().fold((f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY), |(a, b, c, d), p| (a.min(p.x), b.min(p.y), c.max(p.x), d.max(p.y)));
            let person = PersonObservation {
                bbox: PixelBox { x1, y1, x2, y2 },
                score: 1.0,
                keypoints_px: px,
                keypoint_confidence: vec![1.0; joints.len()],
                keypoints_in_camera: cam,
                placement_rms_px: 0.0,
                track_id: Some(1),
            };
            FrameObservation { time_s: f as f64 * dt, people: vec![person] }
        })
        .collect();
    Observations {
        backend: "recon_degradation".into(),
        keypoint_set: KeypointSet::Canonical21,
        intrinsics: k,
        image_width_px: camera.image_size_px.0,
        image_height_px: camera.image_size_px.1,
        fps: motion.fps,
        frames,
    }
}
