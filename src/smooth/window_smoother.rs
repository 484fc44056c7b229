//! The sliding-window smoother: `run(motion, &SmoothSection) → SmoothOutput`. A position-only
//! motion is fitted with a bone rig (bone_rig.rs); each window of frames is then solved for
//! tangent-space corrections (R = Exp(δ)·R̂ per bone, r per frame for the root) minimising
//!
//!   E = λ_root Σ |r_t − r⁰_t|² + w_root [λ_v Σ ρ(v_t) + λ_a Σ ρ(a_t)]               (root path)
//!     + Σ_bones ( λ_lat Σ |Log(R_t R⁰_tᵀ)|² + w_j [λ_ω Σ ρ(ω_t) + λ_α Σ ρ(α_t)] )   (each bone)
//!     + λ_bound Σ_overlap (|r − r_prev|² + Σ_bones |Log(R R_prevᵀ)|²)                (stitching)
//!
//! v, a: the root's velocity and acceleration by finite differences (m/s, m/s²); ω =
//! Log(R_t+1 R_tᵀ)·fps, α = (ω_t+1 − ω_t)·fps per bone; ρ(x) = sqrt(β|x|² + s²), the
//! generalised Charbonnier; w_j per joint (trunk stiff, hands light). E separates into the root
//! and one part per bone; each part is Gauss–Newton with the ρ terms reweighted every iteration
//! (IRLS: its gradient is E's exact gradient), one banded Cholesky per iteration, and a
//! backtracking step on E. Windows overlap: a window's last frames are solved again by the next.

use nalgebra::{DVector, Matrix3, Vector3};

use super::banded_cholesky::BandedSpd;
use super::bone_rig::{BoneRig, RigPose};
use super::so3::{exp, left_jacobian_inv, log, right_jacobian_inv};
use crate::body::{BodyJoint, HumanMotion, JointSource};
use crate::config::SmoothSection;

#[derive(Debug, thiserror::Error)]
pub enum SmoothError {
    #[error("{reason}; fix: smoothing needs a skeleton with one root and bones of non-zero length (or --set ground.smooth=false)")]
    Rig { reason: String },
    #[error("the smoother's normal equations are singular in frames {first}–{last}")]
    Singular { first: usize, last: usize },
    #[error("frame {frame}: non-finite input position")]
    NonFinite { frame: usize },
}

/// The smoothed motion and what the solver did.
pub struct SmoothOutput {
    pub motion: HumanMotion,
    pub windows: usize,
    /// Mean relative energy decrease per window (E_end / E_start).
    pub energy_ratio: f64,
    /// Largest move of any joint from the input (m).
    pub max_change_m: f64,
    /// The input's bone-direction noise σ̂ and the λ_lat it set (`direction_noise`).
    pub direction_noise: Option<f64>,
    pub latent_weight: f64,
}

/// Stiffness of each joint's smoothness terms (trunk and root stiff, hands light).
pub fn joint_weight(j: BodyJoint) -> f64 {
    use BodyJoint::*;
    match j {
        Pelvis | Spine | Chest | Neck | Head => 1.0,
        LeftHip | RightHip | LeftKnee | RightKnee => 0.7,
        LeftAnkle | RightAnkle | LeftHeel | RightHeel | LeftToe | RightToe => 0.5,
        LeftShoulder | RightShoulder => 0.5,
        LeftElbow | RightElbow => 0.3,
        LeftWrist | RightWrist => 0.15,
    }
}

/// Smooths `motion` (positions only are read; the output is position-only too).
pub fn run(motion: &HumanMotion, cfg: &SmoothSection) -> Result<SmoothOutput, SmoothError> {
    let n = motion.n_frames;
    let frames: Vec<Vec<Vector3<f64>>> = (0..n).map(|t| motion.frame_positions(t).to_vec()).collect();
    if let Some(t) = frames.iter().position(|f| f.iter().any(|p| !p.iter().all(|x| x.is_finite()))) {
        return Err(SmoothError::NonFinite { frame: t });
    }
    if n < 3 {
        // nothing to difference: the input is its own smoothest fit (documented fallback)
        return Ok(SmoothOutput { motion: motion.clone(), windows: 0, energy_ratio: 1.0, max_change_m: 0.0, direction_noise: None, latent_weight: cfg.latent_weight });
    }
    let (rig, estimate) = BoneRig::fit(&motion.skeleton, &frames).ok_or_else(|| SmoothError::Rig { reason: "the motion's skeleton cannot be rigged".into() })?;
    let weights = joint_weights(motion);
    let noise = direction_noise(&motion.skeleton.parents, &frames);
    let adapted = SmoothSection { latent_weight: adapted_latent_weight(cfg, noise), ..cfg.clone() };
    let cfg = &adapted;
    let problem = Problem { rig: &rig, estimate: &estimate, weights: &weights, fps: motion.fps, cfg };
    let (solved, windows, ratio) = problem.solve_windows()?;
    let mut out = motion.clone();
    out.rotations = None;
    let nj = motion.n_joints();
    let mut max_change = 0.0f64;
    for (t, pose) in solved.iter().enumerate() {
        let p = rig.positions(pose);
        for j in 0..nj {
            max_change = max_change.max((p[j] - frames[t][j]).norm());
            out.positions[t * nj + j] = p[j];
        }
    }
    Ok(SmoothOutput { motion: out, windows, energy_ratio: ratio, max_change_m: max_change, direction_noise: noise, latent_weight: cfg.latent_weight })
}

/// σ̂: the median over bones and frames of |Δ⁴d(t)| = |d(t−2) − 4d(t−1) + 6d(t) − 4d(t+1) + d(t+2)|,
/// d a bone's unit direction. A sinusoid of ω rad/frame passes a k-th difference with gain
/// (2 sin(ω/2))^k, white noise with √C(2k, k): at a run's 1.4 Hz leg swing (30 fps) the fourth
/// difference keeps 0.7 % of the motion against a second difference's 8.6 %, so fast motion does
/// not read as noise (the dash read 2× the bow's noise by the second difference, 1.2× by this).
/// `None` under 5 frames.
pub fn direction_noise(parents: &[Option<usize>], frames: &[Vec<Vector3<f64>>]) -> Option<f64> {
    let dir = |t: usize, j: usize, p: usize| (frames[t][j] - frames[t][p]).try_normalize(1e-9);
    let mut v = Vec::new();
    for (j, p) in parents.iter().enumerate() {
        let Some(p) = *p else { continue };
        for t in 2..frames.len().saturating_sub(2) {
            if let (Some(a), Some(b), Some(c), Some(d), Some(e)) = (dir(t - 2, j, p), dir(t - 1, j, p), dir(t, j, p), dir(t + 1, j, p), dir(t + 2, j, p)) {
                v.push((a - 4.0 * b + 6.0 * c - 4.0 * d + e).norm());
            }
        }
    }
    crate::body::median(&mut v)
}

/// λ_lat scaled by the input's noise, λ·(ref/σ̂)² within [λ/100, 100·λ] (docs/config.md).
fn adapted_latent_weight(cfg: &SmoothSection, noise: Option<f64>) -> f64 {
    match noise {
        Some(s) if cfg.latent_noise_ref > 0.0 && s > 0.0 => (cfg.latent_weight * (cfg.latent_noise_ref / s).powi(2)).clamp(cfg.latent_weight / 100.0, cfg.latent_weight * 100.0),
        _ => cfg.latent_weight,
    }
}

fn joint_weights(motion: &HumanMotion) -> Vec<f64> {
    let mut w = vec![0.5; motion.n_joints()];
    for j in BodyJoint::ALL {
        if let Some(JointSource::Joint(i)) = motion.canonical.get(j) {
            w[i] = joint_weight(j);
        }
    }
    w
}

/// One solve's inputs.
pub(crate) struct Problem<'a> {
    pub rig: &'a BoneRig,
    /// The per-frame rig fit (the latent prior's anchor).
    pub estimate: &'a [RigPose],
    pub weights: &'a [f64],
    pub fps: f64,
    pub cfg: &'a SmoothSection,
}

/// A window: frames `first..first + len`, its first `bound.len()` frames tied to `bound`.
pub(crate) struct Window<'a> {
    pub first: usize,
    pub len: usize,
    pub bound: &'a [RigPose],
}

/// The energy separates into independent parts: the root's path, and each bone's rotations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Group {
    Root,
    Bone(usize),
}

/// Normal equations H Δ = −g of ½ Σ w |r|² (3 columns per frame of one group; H couples
/// frames at most two apart).
struct Normal {
    n: usize,
    h: BandedSpd,
    g: DVector<f64>,
}

/// H's bandwidth: 3 columns a frame, terms spanning three frames.
const BANDWIDTH: usize = 8;

impl Normal {
    /// Adds one weighted 3-vector residual r with Jacobian blocks (first column, 3×3 block).
    fn add(&mut self, w: f64, r: &Vector3<f64>, blocks: &[(usize, Matrix3<f64>)]) {
        for (ci, ji) in blocks {
            let gi = w * ji.transpose() * r;
            for k in 0..3 {
                self.g[ci + k] += gi[k];
            }
            for (cj, jj) in blocks.iter().filter(|(cj, _)| cj <= ci) {
                let hij = w * ji.transpose() * jj;
                for a in 0..3 {
                    for b in 0..3 {
                        // each (ci, cj) pair with ci > cj stands for its mirror too
                        if ci != cj || a >= b {
                            self.h.add(ci + a, cj + b, hij[(a, b)]);
                        }
                    }
                }
            }
        }
    }
}

impl Problem<'_> {
    fn groups(&self) -> Vec<Group> {
        let root = self.rig.root;
        std::iter::once(Group::Root).chain((0..self.rig.parents.len()).filter(|j| *j != root).map(Group::Bone)).collect()
    }

    /// Every window in order. A window's last `overlap` frames are provisional (one-sided
    /// there) and solved again by the next window, whose first `overlap` frames are the previous
    /// window's final ones, tied to it by the bound term.
    fn solve_windows(&self) -> Result<(Vec<RigPose>, usize, f64), SmoothError> {
        let n = self.estimate.len();
        let len = self.cfg.window_frames.max(4).min(n);
        let overlap = self.cfg.overlap_frames.min((len - 1) / 3);
        let mut out: Vec<RigPose> = Vec::with_capacity(n);
        let mut ratios = Vec::new();
        let mut start = 0usize;
        loop {
            let end = (start + len).min(n);
            let start_now = end.saturating_sub(len).min(start);
            let bound: Vec<RigPose> = out[start_now..].to_vec();
            let (poses, ratio) = self.solve_window(&Window { first: start_now, len: end - start_now, bound: &bound })?;
            ratios.push(ratio);
            let keep_until = if end >= n { n } else { end - overlap };
            out.truncate(start_now);
            out.extend(poses.into_iter().take(keep_until - start_now));
            if end >= n {
                break;
            }
            start = keep_until - overlap;
        }
        Ok((out, ratios.len(), ratios.iter().sum::<f64>() / ratios.len() as f64))
    }

    /// Each group's Gauss–Newton (IRLS for ρ) on one window, from the estimate; the ratio of the
    /// window's energy after to before.
    pub(crate) fn solve_window(&self, w: &Window) -> Result<(Vec<RigPose>, f64), SmoothError> {
        let mut poses: Vec<RigPose> = self.estimate[w.first..w.first + w.len].to_vec();
        let (mut before, mut after) = (0.0, 0.0);
        for group in self.groups() {
            let e0 = self.energy(w, group, &poses);
            let mut e = e0;
            for _ in 0..self.cfg.iterations {
                let normal = self.normal(w, group, &poses);
                let step = solve_normal(normal).ok_or(SmoothError::Singular { first: w.first, last: w.first + w.len - 1 })?;
                // backtracking on E: the IRLS model may overshoot where ρ bends
                let mut alpha = 1.0;
                let mut accepted = false;
                for _ in 0..6 {
                    let trial = self.apply(&poses, group, &step, alpha);
                    let et = self.energy(w, group, &trial);
                    if et < e {
                        (poses, e, accepted) = (trial, et, true);
                        break;
                    }
                    alpha *= 0.5;
                }
                if !accepted || (e0 - e) < 1e-12 * e0.max(1e-300) {
                    break;
                }
            }
            before += e0;
            after += e;
        }
        Ok((poses, if before > 0.0 { after / before } else { 1.0 }))
    }

    /// Moves `group` by −α·step (root: r − α·Δ; bone: Exp(−α·Δ)·R).
    fn apply(&self, poses: &[RigPose], group: Group, step: &DVector<f64>, alpha: f64) -> Vec<RigPose> {
        let mut out = poses.to_vec();
        for (t, p) in out.iter_mut().enumerate() {
            let d = Vector3::new(step[3 * t], step[3 * t + 1], step[3 * t + 2]) * alpha;
            match group {
                Group::Root => p.root -= d,
                Group::Bone(j) => p.rotations[j] = exp(&-d) * p.rotations[j],
            }
        }
        out
    }

    /// Charbonnier ρ and its IRLS weight β/ρ for a residual of the given scale.
    fn rho(&self, r: &Vector3<f64>, scale: f64) -> (f64, f64) {
        let beta = self.cfg.charbonnier_beta;
        let rho = (beta * r.norm_squared() + scale * scale).sqrt();
        (rho, beta / rho)
    }

    /// The group's part of E at `poses` (the module doc's energy).
    pub(crate) fn energy(&self, w: &Window, group: Group, poses: &[RigPose]) -> f64 {
        let mut e = 0.0;
        self.terms(w, group, poses, false, &mut |kind, r, _| {
            e += match kind {
                Term::Quadratic(lambda) => lambda * r.norm_squared(),
                Term::Robust(lambda, scale) => lambda * self.rho(r, scale).0,
            };
        });
        e
    }

    /// The group's normal equations at `poses` (δ = 0 there); g is the exact gradient of E.
    fn normal(&self, w: &Window, group: Group, poses: &[RigPose]) -> Normal {
        let n = 3 * w.len;
        let mut normal = Normal { n, h: BandedSpd::zeros(n, BANDWIDTH), g: DVector::zeros(n) };
        self.terms(w, group, poses, true, &mut |kind, r, blocks| {
            let weight = match kind {
                Term::Quadratic(lambda) => 2.0 * lambda,
                Term::Robust(lambda, scale) => lambda * self.rho(r, scale).1,
            };
            normal.add(weight, r, blocks);
        });
        normal
    }

    /// Visits every residual of `group` with its kind and, when `jacobians`, its Jacobian blocks
    /// (at δ = 0 about `poses`; columns 3t.. for window frame t; else the blocks are empty).
    fn terms(&self, w: &Window, group: Group, poses: &[RigPose], jacobians: bool, visit: &mut dyn FnMut(Term, &Vector3<f64>, &[(usize, Matrix3<f64>)])) {
        let (cfg, fps, f2) = (self.cfg, self.fps, self.fps * self.fps);
        let jl = |phi: &Vector3<f64>| if jacobians { left_jacobian_inv(phi) } else { Matrix3::zeros() };
        let jr = |phi: &Vector3<f64>| if jacobians { right_jacobian_inv(phi) } else { Matrix3::zeros() };
        let id = Matrix3::identity();
        match group {
            Group::Root => {
                let wr = self.weights[self.rig.root];
                for t in 0..w.len {
                    visit(Term::Quadratic(cfg.root_latent_weight), &(poses[t].root - self.estimate[w.first + t].root), &[(3 * t, id)]);
                    if let Some(b) = w.bound.get(t) {
                        visit(Term::Quadratic(cfg.bound_weight), &(poses[t].root - b.root), &[(3 * t, id)]);
                    }
                    if t + 1 < w.len {
                        let v = (poses[t + 1].root - poses[t].root) * fps;
                        visit(Term::Robust(wr * cfg.velocity_weight, cfg.velocity_scale_m_per_s), &v, &[(3 * (t + 1), id * fps), (3 * t, -id * fps)]);
                    }
                    if t >= 1 && t + 1 < w.len {
                        let a = (poses[t + 1].root - 2.0 * poses[t].root + poses[t - 1].root) * f2;
                        visit(Term::Robust(wr * cfg.acceleration_weight, cfg.acceleration_scale_m_per_s2), &a, &[(3 * (t + 1), id * f2), (3 * t, -2.0 * id * f2), (3 * (t - 1), id * f2)]);
                    }
                }
            }
            Group::Bone(j) => {
                let wj = self.weights[j];
                let rot = |t: usize| poses[t].rotations[j];
                // ω_t = Log(R_t+1 R_tᵀ) = Log(Exp(δ₁)·M·Exp(−δ₀)): δ₁ enters on the left, δ₀ on the right
                let omega = |t: usize| log(&(rot(t + 1) * rot(t).inverse()));
                for t in 0..w.len {
                    let phi = log(&(rot(t) * self.estimate[w.first + t].rotations[j].inverse()));
                    visit(Term::Quadratic(cfg.latent_weight), &phi, &[(3 * t, jl(&phi))]);
                    if let Some(b) = w.bound.get(t) {
                        let phi = log(&(rot(t) * b.rotations[j].inverse()));
                        visit(Term::Quadratic(cfg.bound_weight), &phi, &[(3 * t, jl(&phi))]);
                    }
                    if t + 1 < w.len {
                        let o = omega(t);
                        visit(Term::Robust(wj * cfg.angular_velocity_weight, cfg.angular_velocity_scale_rad_s), &(o * fps), &[(3 * (t + 1), jl(&o) * fps), (3 * t, -jr(&o) * fps)]);
                    }
                    if t >= 1 && t + 1 < w.len {
                        let (o1, o0) = (omega(t), omega(t - 1));
                        let blocks = [
                            (3 * (t + 1), jl(&o1) * f2),
                            (3 * t, (-jr(&o1) - jl(&o0)) * f2),
                            (3 * (t - 1), jr(&o0) * f2),
                        ];
                        visit(Term::Robust(wj * cfg.angular_acceleration_weight, cfg.angular_acceleration_scale_rad_s2), &((o1 - o0) * f2), &blocks);
                    }
                }
            }
        }
    }
}

/// x = H⁻¹g by banded Cholesky.
fn solve_normal(normal: Normal) -> Option<DVector<f64>> {
    let mut h = normal.h;
    // a tiny ridge keeps H positive definite where a term vanishes (e.g. a zero weight)
    for i in 0..normal.n {
        h.add(i, i, 1e-9);
    }
    let x = h.solve(normal.g.as_slice())?;
    x.iter().all(|v| v.is_finite()).then(|| DVector::from_vec(x))
}

/// A residual's penalty: λ|r|², or λ·ρ(r) with ρ's scale.
#[derive(Clone, Copy)]
enum Term {
    Quadratic(f64),
    Robust(f64, f64),
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::test_pose;
    use rand::{Rng, SeedableRng, rngs::StdRng};

    fn motion_of(frames: &[Vec<Vector3<f64>>]) -> HumanMotion {
        let (skeleton, canonical) = BodyJoint::skeleton();
        HumanMotion { skeleton, fps: 30.0, n_frames: frames.len(), positions: frames.concat(), rotations: None, canonical, kind: "test".into() }
    }

    /// A rigid body walking at 1 m/s with its arms and legs swinging at 1 Hz (bones of fixed length).
    fn walking(n: usize) -> Vec<Vec<Vector3<f64>>> {
        let (skeleton, _) = BodyJoint::skeleton();
        let rest = test_pose(0.0, 0.0);
        (0..n)
            .map(|t| {
                let s = t as f64 / 30.0;
                let mut p = rest.clone();
                // swing each limb about its parent by a smooth angle
                for j in 0..p.len() {
                    if let Some(parent) = skeleton.parents[j] {
                        let a = 0.3 * (std::f64::consts::TAU * s).sin() * if j % 2 == 0 { 1.0 } else { -1.0 };
                        let turn = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::y_axis(), a * 0.3);
                        let bone = rest[j] - rest[parent];
                        p[j] = p[parent] + turn * bone;
                    }
                }
                p.iter().map(|x| x + Vector3::new(s, 0.0, 0.0)).collect()
            })
            .collect()
    }

    fn noisy(frames: &[Vec<Vector3<f64>>], sigma: f64, seed: u64) -> Vec<Vec<Vector3<f64>>> {
        let mut rng = StdRng::seed_from_u64(seed);
        frames.iter().map(|f| f.iter().map(|p| p + Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)) * sigma).collect()).collect()
    }

    #[test]
    fn the_gradient_matches_finite_differences_of_the_energy() {
        let frames = noisy(&walking(8), 0.03, 3);
        let motion = motion_of(&frames);
        let (rig, estimate) = BoneRig::fit(&motion.skeleton, &frames).unwrap();
        let weights = joint_weights(&motion);
        // weights large enough that every term matters at this size
        let cfg = SmoothSection { velocity_weight: 0.01, angular_velocity_weight: 0.01, ..SmoothSection::default() };
        assert_eq!(rig.root, BodyJoint::Pelvis.index());
        let p = Problem { rig: &rig, estimate: &estimate, weights: &weights, fps: 30.0, cfg: &cfg };
        // away from the estimate (the latent and bound terms are non-zero), with a bound on 2 frames
        let mut rng = StdRng::seed_from_u64(9);
        let poses: Vec<RigPose> = estimate
            .iter()
            .map(|q| RigPose { root: q.root + Vector3::new(0.01, -0.02, 0.005), rotations: q.rotations.iter().map(|r| exp(&Vector3::new(rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1))) * r).collect() })
            .collect();
        let bound = estimate[..2].to_vec();
        let w = Window { first: 0, len: 8, bound: &bound };
        let h = 1e-6;
        let mut worst = 0.0f64;
        for group in [Group::Root, Group::Bone(3), Group::Bone(12), Group::Bone(20)] {
            let normal = p.normal(&w, group, &poses);
            for c in 0..normal.n {
                let mut step = DVector::zeros(normal.n);
                step[c] = h;
                // apply() moves by −α·step: E(−h) and E(+h)
                let e_minus = p.energy(&w, group, &p.apply(&poses, group, &step, 1.0));
                let e_plus = p.energy(&w, group, &p.apply(&poses, group, &step, -1.0));
                let fd = (e_plus - e_minus) / (2.0 * h);
                worst = worst.max((fd - normal.g[c]).abs() / normal.g.amax().max(1e-3));
            }
        }
        assert!(worst < 1e-6, "largest gradient error {worst} (relative to the largest entry)");
    }

    #[test]
    fn a_noisy_motionless_sequence_moves_toward_its_mean_pose() {
        let still = vec![test_pose(0.0, 0.0); 60];
        let input = noisy(&still, 0.03, 1);
        let out = run(&motion_of(&input), &SmoothSection::default()).unwrap();
        let rms = |m: &[Vec<Vector3<f64>>]| (m.iter().flatten().zip(still.iter().flatten()).map(|(a, b)| (a - b).norm_squared()).sum::<f64>() / (60.0 * 21.0)).sqrt();
        let smoothed: Vec<Vec<Vector3<f64>>> = (0..60).map(|t| out.motion.frame_positions(t).to_vec()).collect();
        let (before, after) = (rms(&input), rms(&smoothed));
        eprintln!("rms to the true pose: input {before:.4} m, smoothed {after:.4} m");
        assert!(after < 0.6 * before, "input {before:.4} m, smoothed {after:.4} m");
    }

    /// Bound: a 1 Hz walk's joints move 4 mm on average and at most 25 mm (the feet at the clip's
    /// two ends, where each acceleration term has one side; 12 mm inside), against the toes' 17 cm swing.
    #[test]
    fn a_clean_smooth_motion_is_left_almost_unchanged() {
        let clean = walking(90);
        let out = run(&motion_of(&clean), &SmoothSection::default()).unwrap();
        let changes: Vec<f64> = (0..90).flat_map(|t| (0..21).map(move |j| (t, j))).map(|(t, j)| (out.motion.frame_positions(t)[j] - clean[t][j]).norm()).collect();
        let mean = changes.iter().sum::<f64>() / changes.len() as f64;
        let inner = (3..87).flat_map(|t| (0..21).map(move |j| t * 21 + j)).map(|i| changes[i]).fold(0.0, f64::max);
        assert!(mean < 0.004 && out.max_change_m < 0.025 && inner < 0.015, "mean {:.1} mm, max {:.1} mm, inside {:.1} mm", 1000.0 * mean, 1000.0 * out.max_change_m, 1000.0 * inner);
    }

    #[test]
    fn twice_the_noise_reads_twice_the_direction_noise_and_a_quarter_of_the_latent_pull() {
        let still = vec![test_pose(0.0, 0.0); 200];
        let (skeleton, _) = BodyJoint::skeleton();
        let (a, b) = (noisy(&still, 0.004, 3), noisy(&still, 0.008, 3));
        let (na, nb) = (direction_noise(&skeleton.parents, &a).unwrap(), direction_noise(&skeleton.parents, &b).unwrap());
        // small perturbations: the statistic is linear in the noise's size
        assert!((nb / na - 2.0).abs() < 0.1, "{na} → {nb}");
        assert!(direction_noise(&skeleton.parents, &still).unwrap() < 1e-12, "a motionless input reads no noise");
        let cfg = SmoothSection { latent_noise_ref: na, ..SmoothSection::default() };
        assert!((adapted_latent_weight(&cfg, Some(na)) - cfg.latent_weight).abs() < 1e-12);
        assert!((adapted_latent_weight(&cfg, Some(nb)) / cfg.latent_weight - (na / nb).powi(2)).abs() < 1e-12);
        // clean input keeps the weight as set, and the clamp holds
        assert_eq!(adapted_latent_weight(&cfg, Some(0.0)), cfg.latent_weight);
        assert_eq!(adapted_latent_weight(&cfg, Some(1000.0 * na)), cfg.latent_weight / 100.0);
        assert_eq!(adapted_latent_weight(&SmoothSection { latent_noise_ref: 0.0, ..cfg.clone() }, Some(nb)), cfg.latent_weight);
        // the noisier input is smoothed harder
        let out = |m: &[Vec<Vector3<f64>>]| run(&motion_of(m), &SmoothSection::default()).unwrap();
        assert!(out(&b).latent_weight < out(&a).latent_weight);
    }

    /// Every limb swinging ±`amp_rad` at `hz` about its parent (a run's legs: ±0.6 rad at 1.4 Hz).
    fn swinging(n: usize, amp_rad: f64, hz: f64) -> Vec<Vec<Vector3<f64>>> {
        let (skeleton, _) = BodyJoint::skeleton();
        let rest = test_pose(0.0, 0.0);
        (0..n)
            .map(|t| {
                let mut p = rest.clone();
                for j in 0..p.len() {
                    if let Some(parent) = skeleton.parents[j] {
                        let a = amp_rad * (std::f64::consts::TAU * hz * t as f64 / 30.0 + j as f64).sin();
                        p[j] = p[parent] + nalgebra::UnitQuaternion::from_axis_angle(&Vector3::y_axis(), a) * (rest[j] - rest[parent]);
                    }
                }
                p
            })
            .collect()
    }

    /// A run's 1.4 Hz swing passes the fourth difference with gain (2 sin(ω/2))⁴ = 0.007 (the
    /// second difference: 0.086, as large as the noise here), so the swing adds under 10 % to
    /// the noise read on a motionless sequence with the same noise.
    #[test]
    fn a_fast_swing_reads_as_no_more_noise_than_standing_still() {
        let (skeleton, _) = BodyJoint::skeleton();
        let still = vec![test_pose(0.0, 0.0); 120];
        let swing = swinging(120, 0.6, 1.4);
        let noise = |m: &[Vec<Vector3<f64>>]| direction_noise(&skeleton.parents, &noisy(m, 0.004, 5)).unwrap();
        let (at_rest, moving) = (noise(&still), noise(&swing));
        let clean = direction_noise(&skeleton.parents, &swing).unwrap();
        eprintln!("σ̂ standing {at_rest:.4}, swinging {moving:.4}, the clean swing alone {clean:.4}");
        assert!(clean < 0.1 * at_rest, "the swing alone reads {clean} against the noise's {at_rest}");
        assert!((moving / at_rest - 1.0).abs() < 0.1, "{at_rest} standing → {moving} swinging");
    }

    #[test]
    fn degenerate_inputs_give_an_error_or_the_input_back() {
        let one = motion_of(&[test_pose(0.0, 0.0)]);
        assert_eq!(run(&one, &SmoothSection::default()).unwrap().motion.positions, one.positions);
        let mut bad = walking(10);
        bad[4][7].x = f64::NAN;
        assert!(matches!(run(&motion_of(&bad), &SmoothSection::default()), Err(SmoothError::NonFinite { frame: 4 })));
    }
}
