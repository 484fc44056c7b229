//! World-space human motion: joint positions (and, when the source has them, joint rotations)
//! per frame on a named skeleton, Z up, metres. Quaternions in memory are nalgebra's (w, i, j, k).

use nalgebra::{UnitQuaternion, Vector3};

use super::{BodyError, BodyJoint, CanonicalMap, JointSource, Skeleton};

/// Human motion in the world frame (Z up, metres, ground at z = 0 when the source says so).
#[derive(Debug, Clone)]
pub struct HumanMotion {
    pub skeleton: Skeleton,
    pub fps: f64,
    pub n_frames: usize,
    /// Frame-major joint positions: `positions[frame * n_joints + joint]`, world frame.
    pub positions: Vec<Vector3<f64>>,
    /// world_from_joint rotations in the same layout; `None` for position-only sources.
    pub rotations: Option<Vec<UnitQuaternion<f64>>>,
    pub canonical: CanonicalMap,
    /// What the motion came from, e.g. "bvh" or "asf/amc".
    pub kind: String,
}

impl HumanMotion {
    pub fn n_joints(&self) -> usize {
        self.skeleton.len()
    }

    pub fn duration_s(&self) -> f64 {
        if self.n_frames == 0 { 0.0 } else { (self.n_frames - 1) as f64 / self.fps }
    }

    /// Positions of one frame.
    pub fn frame_positions(&self, frame: usize) -> &[Vector3<f64>] {
        let n = self.n_joints();
        &self.positions[frame * n..(frame + 1) * n]
    }

    pub fn position(&self, frame: usize, joint: usize) -> Vector3<f64> {
        self.positions[frame * self.n_joints() + joint]
    }

    /// A canonical joint's position in a frame, if the source provides it.
    pub fn canonical_position(&self, frame: usize, joint: BodyJoint) -> Option<Vector3<f64>> {
        match self.canonical.get(joint)? {
            JointSource::Joint(j) => Some(self.position(frame, j)),
            JointSource::HeelBelowAnkle { ankle, toe } => {
                let a = self.position(frame, ankle);
                let t = self.position(frame, toe);
                Some(Vector3::new(a.x, a.y, a.z.min(t.z)))
            }
        }
    }

    /// Checks every value is finite, naming the first bad frame and joint.
    pub fn check_finite(&self) -> Result<(), BodyError> {
        let n = self.n_joints();
        for (i, p) in self.positions.iter().enumerate() {
            if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
                return Err(BodyError::Frame {
                    frame: i / n,
                    reason: format!("joint '{}' has a non-finite position", self.skeleton.names[i % n]),
                });
            }
        }
        Ok(())
    }

    /// Resamples to `fps`: with rotations, slerp of local rotations and FK (bones stay rigid);
    /// position-only sources, linear interpolation of positions
    /// (frame k of the output sits at t = k / fps; the last output frame is at or before the end).
    pub fn resampled(&self, fps: f64) -> Result<HumanMotion, BodyError> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(BodyError::BadFps { fps });
        }
        if self.n_frames == 0 {
            return Err(BodyError::Empty);
        }
        if (fps - self.fps).abs() < 1e-9 {
            return Ok(self.clone());
        }
        let n = self.n_joints();
        let out_frames = (self.duration_s() * fps + 1e-9).floor() as usize + 1;
        let mut positions = Vec::with_capacity(out_frames * n);
        let mut rotations = self.rotations.as_ref().map(|_| Vec::with_capacity(out_frames * n));
        for k in 0..out_frames {
            let src = k as f64 * self.fps / fps;
            let near = src.round();
            let src = if (src - near).abs() < 1e-9 { near } else { src };
            let i0 = (src.floor() as usize).min(self.n_frames - 1);
            let i1 = (i0 + 1).min(self.n_frames - 1);
            let a = src - i0 as f64;
            match (rotations.as_mut(), self.rotations.as_ref()) {
                (Some(out), Some(rot)) => {
                    // interpolate in the rig's local space so bones stay rigid:
                    // slerp local rotations, lerp offsets (equal for rigid rigs), then FK
                    let l0 = super::rig::local_pose(&self.skeleton, self.frame_positions(i0), &rot[i0 * n..(i0 + 1) * n]);
                    let l1 = super::rig::local_pose(&self.skeleton, self.frame_positions(i1), &rot[i1 * n..(i1 + 1) * n]);
                    let pose = super::rig::LocalPose {
                        local_rotations: l0.local_rotations.iter().zip(&l1.local_rotations).map(|(r0, r1)| r0.try_slerp(r1, a, 1e-12).unwrap_or(*r0)).collect(),
                        offsets: l0.offsets.iter().zip(&l1.offsets).map(|(o0, o1)| o0.lerp(o1, a)).collect(),
                    };
                    let (p, r) = super::rig::forward(&self.skeleton, &pose);
                    positions.extend(p);
                    out.extend(r);
                }
                _ => {
                    for j in 0..n {
                        positions.push(self.position(i0, j).lerp(&self.position(i1, j), a));
                    }
                }
            }
        }
        Ok(HumanMotion {
            skeleton: self.skeleton.clone(),
            fps,
            n_frames: out_frames,
            positions,
            rotations,
            canonical: self.canonical.clone(),
            kind: self.kind.clone(),
        })
    }

    /// Horizontal path length of the pelvis (m), summed frame to frame.
    pub fn distance_travelled_m(&self) -> f64 {
        let Some(JointSource::Joint(p)) = self.canonical.get(BodyJoint::Pelvis) else { return 0.0 };
        (1..self.n_frames)
            .map(|f| {
                let d = self.position(f, p) - self.position(f - 1, p);
                (d.x * d.x + d.y * d.y).sqrt()
            })
            .sum()
    }

    /// Floor-to-head-joint height standing straight (m): the chain floor → ankle → knee → hip →
    /// pelvis → spine → chest → neck → head, bone lengths as medians over frames (left/right
    /// averaged). The ankle height is the 5th percentile of the ankle's height above `floor_z`
    /// (world sources: the ground, z = 0) or, when `floor_z` is `None`, above the lowest foot joint.
    /// Mocap head joints sit near chin level, so this is below stature (see `stature_estimate_m`).
    pub fn head_joint_height_m(&self, floor_z: Option<f64>) -> Option<f64> {
        use BodyJoint::*;
        let bone = |a: BodyJoint, b: BodyJoint| -> Option<f64> {
            let mut v: Vec<f64> = (0..self.n_frames)
                .filter_map(|f| Some((self.canonical_position(f, a)? - self.canonical_position(f, b)?).norm()))
                .collect();
            median(&mut v)
        };
        let side = |a: BodyJoint, b: BodyJoint, c: BodyJoint, d: BodyJoint| Some((bone(a, b)? + bone(c, d)?) / 2.0);
        let shank = side(LeftAnkle, LeftKnee, RightAnkle, RightKnee)?;
        let thigh = side(LeftKnee, LeftHip, RightKnee, RightHip)?;
        // pelvis to hip-centre height: vertical component of the pelvis→hip vector, median over frames
        let mut hip_drop: Vec<f64> = (0..self.n_frames)
            .filter_map(|f| {
                let c = (self.canonical_position(f, LeftHip)? + self.canonical_position(f, RightHip)?) / 2.0;
                Some((self.canonical_position(f, Pelvis)? - c).norm())
            })
            .collect();
        let hip_drop = median(&mut hip_drop)?;
        let mut trunk = 0.0;
        let mut prev = Pelvis;
        for j in [Spine, Chest, Neck, Head] {
            if self.canonical.get(j).is_some() {
                trunk += bone(prev, j)?;
                prev = j;
            }
        }
        let mut ankle_height: Vec<f64> = (0..self.n_frames)
            .filter_map(|f| {
                let a = self.canonical_position(f, LeftAnkle)?;
                let floor = floor_z.unwrap_or_else(|| {
                    [LeftAnkle, LeftToe, LeftHeel]
                        .iter()
                        .filter_map(|&j| self.canonical_position(f, j).map(|p| p.z))
                        .fold(f64::INFINITY, f64::min)
                });
                Some(a.z - floor)
            })
            .collect();
        ankle_height.sort_by(f64::total_cmp);
        let ankle = ankle_height.get(ankle_height.len() / 20).copied().unwrap_or(0.0);
        Some(ankle + shank + thigh + hip_drop + trunk)
    }

    /// Stature estimate (m): head-joint height / the head joint's share of stature in standard
    /// anthropometric tables (Drillis & Contini): 0.87 (chin level) for mocap rigs, whose head
    /// joint sits at the top of the neck; 0.936 (eye level) for SMPL-family rigs, whose head
    /// joint sits mid-head between the ears.
    pub fn stature_estimate_m(&self, floor_z: Option<f64>) -> Option<f64> {
        self.head_joint_height_m(floor_z).map(|h| h / self.head_joint_stature_ratio())
    }

    /// See [`Self::stature_estimate_m`].
    pub fn head_joint_stature_ratio(&self) -> f64 {
        match self.kind.as_str() {
            "omomo" | "smplh_joints" => 0.936,
            _ => 0.87,
        }
    }
}

/// Median of a slice (sorted in place); `None` when empty.
pub fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

/// An angle wrapped into [−π, π).
pub fn wrap_pi(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// Headings unwrapped to a continuous sequence (rad).
pub fn unwrapped(headings: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(headings.len());
    for &y in headings {
        out.push(match out.last() {
            Some(prev) => prev + wrap_pi(y - prev),
            None => y,
        });
    }
    out
}

/// Gaussian-weighted average of each sample and its neighbours within 3σ (σ in samples),
/// weights renormalised at the ends.
pub fn gaussian_smoothed(x: &[f64], sigma: f64) -> Vec<f64> {
    let r = (3.0 * sigma).ceil() as isize;
    (0..x.len() as isize)
        .map(|i| {
            let (mut sum, mut w) = (0.0, 0.0);
            for k in (i - r).max(0)..=(i + r).min(x.len() as isize - 1) {
                let g = (-((k - i) as f64).powi(2) / (2.0 * sigma * sigma)).exp();
                sum += g * x[k as usize];
                w += g;
            }
            sum / w
        })
        .collect()
}

/// Smootherstep on [0, 1] (clamped): 0 → 1 with zero first and second derivatives at both ends,
/// the fade the retargeter's plant offsets and the world stage's foot holds share.
pub fn smootherstep(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (u * (6.0 * u - 15.0) + 10.0)
}
