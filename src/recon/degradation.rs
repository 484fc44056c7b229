//! Synthetic per-frame camera observations from world mocap, degraded the way real 3DB output
//! errs (FACTS §7), in pose space: a shank 13 % short, a shared bone-scale wobble, each bone
//! turned by a slow error twice as large along depth and a fast one (rigid parts as one), a
//! slowly drifting root depth, isolated arm outliers. degradation_profile.rs measures the result.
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

/// A smooth random process of stationary σ: white noise through three first-order low passes,
/// each of time constant τ/2. Smooth, unlike a plain Ornstein–Uhlenbeck process, whose increments
/// are white: 3DB's slow bias is a smooth drift, and an OU bias alone made the raw jitter 15× the
/// truth's.
struct Slow {
    a: f64,
    gain: f64,
    x: [f64; 3],
}

impl Slow {
    fn new(dt_s: f64, tau_s: f64, sigma: f64, rng: &mut StdRng) -> Self {
        let a = (-dt_s / (0.5 * tau_s).max(1e-9)).exp();
        // the unit-input cascade's stationary variance from its impulse response
        let mut h = [1.0 - a, 0.0, 0.0];
        let mut var = 0.0;
        let steps = ((20.0 * tau_s / dt_s).ceil() as usize).clamp(10, 100_000);
        for _ in 0..steps {
            var += h[2] * h[2];
            h = [a * h[0], a * h[1] + (1.0 - a) * h[0], a * h[2] + (1.0 - a) * h[1]];
        }
        let mut slow = Self { a, gain: sigma / var.sqrt().max(1e-300), x: [0.0; 3] };
        // start in the stationary state
        for _ in 0..steps.min(2000) {
            slow.step(rng);
        }
        slow
    }

    fn step(&mut self, rng: &mut StdRng) -> f64 {
        let n: f64 = StandardNormal.sample(rng);
        let a = self.a;
        self.x[2] = a * self.x[2] + (1.0 - a) * self.x[1];
        self.x[1] = a * self.x[1] + (1.0 - a) * self.x[0];
        self.x[0] = a * self.x[0] + (1.0 - a) * n;
        self.gain * self.x[2]
    }
}

/// Per-bone error size (m): the slow displacement across the ray and the fast one, by body part.
fn bone_sigmas(j: BodyJoint, cfg: &ReconSection) -> (f64, f64) {
    match super::degradation_profile::part(j) {
        2 => (cfg.arm_bias_m, cfg.arm_jitter_m),
        1 => (cfg.leg_bias_m, cfg.leg_jitter_m),
        _ => (cfg.trunk_bias_m, cfg.trunk_jitter_m),
    }
}

/// The bones of these joints' children move as one rigid body (the pelvis, the thorax, each
/// foot): they share one error rotation, so a hip never drifts from the other hip.
const RIGID_PARENTS: [BodyJoint; 4] = [BodyJoint::Pelvis, BodyJoint::Chest, BodyJoint::LeftAnkle, BodyJoint::RightAnkle];

/// The joint on the other side (itself on the midline): left and right bones keep equal lengths.
fn mirror(j: BodyJoint) -> BodyJoint {
    let name = j.name();
    let other = if let Some(r) = name.strip_prefix("left_") { format!("right_{r}") } else if let Some(l) = name.strip_prefix("right_") { format!("left_{l}") } else { name.to_string() };
    BodyJoint::ALL.into_iter().find(|b| b.name() == other).unwrap_or(j)
}

/// R minimising Σ|R·a_k − b_k|² (Kabsch, proper rotation).
fn kabsch(pairs: &[(Vector3<f64>, Vector3<f64>)]) -> nalgebra::Matrix3<f64> {
    let h: nalgebra::Matrix3<f64> = pairs.iter().map(|(a, b)| b * a.transpose()).sum();
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u.expect("u"), svd.v_t.expect("v_t"));
    let d = (u * v_t).determinant().signum();
    u * nalgebra::Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t
}

/// One slow and one fast displacement process per camera axis (the slow one twice as large along depth).
struct Displacement {
    slow: [Slow; 3],
    fast: [Slow; 3],
}

impl Displacement {
    fn new(dt: f64, (slow, fast): (f64, f64), cfg: &ReconSection, rng: &mut StdRng) -> Self {
        let depth = [1.0, 1.0, cfg.depth_factor];
        Self { slow: depth.map(|k| Slow::new(dt, cfg.bias_time_s, k * slow, rng)), fast: [0; 3].map(|_| Slow::new(dt, cfg.fast_time_s, fast, rng)) }
    }

    fn step(&mut self, rng: &mut StdRng) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.slow[i].step(rng) + self.fast[i].step(rng))
    }
}

/// The motion's canonical joints seen by `camera`, degraded in pose space the way 3DB errs (a
/// body model's output: bones keep their lengths up to a small wobble, rigid parts stay rigid):
/// each bone turned toward a slowly and a quickly varying displacement of its end, the rigid
/// parts by the one rotation that best fits their bones' turns, the skeleton rebuilt from the
/// root; then the root depth drift and the arm outliers. One track (id 1).
pub fn observe(motion: &HumanMotion, camera: &VirtualCamera, cfg: &ReconSection, seed: u64) -> Observations {
    let mut rng = StdRng::seed_from_u64(seed);
    let dt = 1.0 / motion.fps;
    let joints = BodyJoint::ALL;
    // per bone (by its end joint; the root's is the root's own error) a displacement process
    let mut displacement: Vec<Displacement> = joints.iter().map(|j| Displacement::new(dt, bone_sigmas(*j, cfg), cfg, &mut rng)).collect();
    // per left/right pair of bones one length wobble
    let mut length: Vec<Slow> = joints.iter().map(|_| Slow::new(dt, cfg.scale_time_s, cfg.bone_length_sigma, &mut rng)).collect();
    let mut scale = Slow::new(dt, cfg.scale_time_s, cfg.scale_sigma, &mut rng);
    let mut depth = Slow::new(dt, cfg.depth_drift_time_s, cfg.depth_drift_sigma, &mut rng);
    let mut depth_fast = Slow::new(dt, cfg.fast_time_s, cfg.depth_white_sigma, &mut rng);
    let k = camera.intrinsics;
    // each bone's left/right pair (its length wobble) and each rigid part's bones
    let pair: Vec<usize> = joints.iter().map(|j| j.index().min(mirror(*j).index())).collect();
    let rigid: Vec<Vec<BodyJoint>> = RIGID_PARENTS.iter().map(|g| joints.into_iter().filter(|j| j.parent() == Some(*g)).collect()).collect();
    let frames = (0..motion.n_frames)
        .map(|f| {
            let world: Vec<Vector3<f64>> = joints.iter().map(|j| motion.canonical_position(f, *j).expect("canonical joints present")).collect();
            let mut truth: Vec<Vector3<f64>> = world.iter().map(|p| (camera.camera_from_world * Point3::from(*p)).coords).collect();
            // pose error: the shank short, the foot carried with the ankle
            for (knee, ankle, heel, toe) in [
                (BodyJoint::LeftKnee, BodyJoint::LeftAnkle, BodyJoint::LeftHeel, BodyJoint::LeftToe),
                (BodyJoint::RightKnee, BodyJoint::RightAnkle, BodyJoint::RightHeel, BodyJoint::RightToe),
            ] {
                let shift = (truth[knee.index()] - truth[ankle.index()]) * cfg.shank_shortening;
                for j in [ankle, heel, toe] {
                    truth[j.index()] += shift;
                }
            }
            let d: Vec<Vector3<f64>> = displacement.iter_mut().map(|p| p.step(&mut rng)).collect();
            let wobble: Vec<f64> = length.iter_mut().map(|l| l.step(&mut rng)).collect();
            let s = 1.0 + scale.step(&mut rng);
            // each bone turned toward its displaced end, its length kept
            let bone = |j: BodyJoint| truth[j.index()] - truth[j.parent().expect("not the root").index()];
            let mut turned: Vec<Vector3<f64>> = joints.iter().map(|j| if j.parent().is_some() { (bone(*j) + d[j.index()]).try_normalize(1e-12).map_or(bone(*j), |u| u * bone(*j).norm()) } else { Vector3::zeros() }).collect();
            for children in &rigid {
                let r = kabsch(&children.iter().map(|c| (bone(*c), turned[c.index()])).collect::<Vec<_>>());
                for c in children {
                    turned[c.index()] = r * bone(*c);
                }
            }
            // the skeleton rebuilt from the root (ALL is parent-first)
            let root = BodyJoint::Pelvis.index();
            let mut cam = vec![Vector3::zeros(); joints.len()];
            cam[root] = truth[root] + d[root];
            for j in joints.into_iter().filter(|j| j.parent().is_some()) {
                cam[j.index()] = cam[j.parent().expect("checked").index()] + turned[j.index()] * s * (1.0 + wobble[pair[j.index()]]);
            }
            let e = depth.step(&mut rng) + depth_fast.step(&mut rng);
            let pelvis = cam[root];
            for p in cam.iter_mut() {
                *p += pelvis * e;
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
