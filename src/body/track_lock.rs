//! Trajectory-level identity and scale locking: every frame of a track gets the same bone
//! offsets, so bone lengths are constant in time, and the joints are re-posed by FK.
//!
//! With rotations: locked offset ō_j = mean_t R_parent(t)ᵀ·(p_j(t) − p_parent(t)), then FK with the
//! per-frame local rotations. Position-only sources: each bone keeps its per-frame direction and
//! takes the mean length, p_j = p_parent + ℓ̄_j·(p_j − p_parent)/|p_j − p_parent|.

use nalgebra::Vector3;
use serde::Serialize;

use super::{BodyError, HumanMotion, rig};

/// What locking changed.
#[derive(Debug, Clone, Serialize)]
pub struct LockReport {
    /// Mean over frames and joints of |p_locked − p_observed| (m).
    pub mean_joint_displacement_m: f64,
    pub max_joint_displacement_m: f64,
    /// Mean over bones of the coefficient of variation of bone length before locking.
    pub bone_length_cv_before: f64,
    /// Largest (max − min) length of any bone over the track after locking (m).
    pub bone_length_spread_after_m: f64,
    /// The locked bone lengths (m), one per joint (0 for roots).
    pub bone_lengths_m: Vec<f64>,
}

/// Per-bone lengths of every frame: `lengths[joint][frame]`.
pub fn bone_lengths(motion: &HumanMotion) -> Vec<Vec<f64>> {
    let n = motion.n_joints();
    (0..n)
        .map(|j| match motion.skeleton.parents[j] {
            None => vec![0.0; motion.n_frames],
            Some(p) => (0..motion.n_frames).map(|f| (motion.position(f, j) - motion.position(f, p)).norm()).collect(),
        })
        .collect()
}

fn spread(v: &[f64]) -> f64 {
    let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    if v.is_empty() { 0.0 } else { hi - lo }
}

/// Locks bone offsets over the whole track (see the module doc for the equations).
pub fn lock_bones(motion: &HumanMotion) -> Result<(HumanMotion, LockReport), BodyError> {
    if motion.n_frames == 0 {
        return Err(BodyError::Empty);
    }
    motion.check_finite()?;
    let n = motion.n_joints();
    let frames = motion.n_frames;
    let before = bone_lengths(motion);
    let mut locked = motion.clone();
    match &motion.rotations {
        Some(rotations) => {
            let mut mean_offsets = vec![Vector3::zeros(); n];
            let mut locals = Vec::with_capacity(frames);
            for f in 0..frames {
                let pose = rig::local_pose(&motion.skeleton, motion.frame_positions(f), &rotations[f * n..(f + 1) * n]);
                for j in 0..n {
                    mean_offsets[j] += pose.offsets[j] / frames as f64;
                }
                locals.push(pose);
            }
            let mut new_rot = Vec::with_capacity(frames * n);
            for (f, mut pose) in locals.into_iter().enumerate() {
                for j in 0..n {
                    if motion.skeleton.parents[j].is_some() {
                        pose.offsets[j] = mean_offsets[j];
                    }
                }
                let (p, r) = rig::forward(&motion.skeleton, &pose);
                locked.positions[f * n..(f + 1) * n].copy_from_slice(&p);
                new_rot.extend(r);
            }
            locked.rotations = Some(new_rot);
        }
        None => {
            let mean_len: Vec<f64> = before.iter().map(|l| l.iter().sum::<f64>() / frames as f64).collect();
            for f in 0..frames {
                for j in 0..n {
                    if let Some(p) = motion.skeleton.parents[j] {
                        // aimed from the locked parent, so length errors do not add up down the chain
                        let d = motion.position(f, j) - locked.positions[f * n + p];
                        let dir = d.try_normalize(1e-12).unwrap_or_else(Vector3::zeros);
                        locked.positions[f * n + j] = locked.positions[f * n + p] + dir * mean_len[j];
                    }
                }
            }
        }
    }
    let after = bone_lengths(&locked);
    let disp: Vec<f64> = motion.positions.iter().zip(&locked.positions).map(|(a, b)| (a - b).norm()).collect();
    let cvs: Vec<f64> = before
        .iter()
        .zip(&motion.skeleton.parents)
        .filter(|(_, p)| p.is_some())
        .filter_map(|(l, _)| {
            let m = l.iter().sum::<f64>() / l.len() as f64;
            if m < 1e-6 { return None; }
            let var = l.iter().map(|x| (x - m).powi(2)).sum::<f64>() / l.len() as f64;
            Some(var.sqrt() / m)
        })
        .collect();
    let report = LockReport {
        mean_joint_displacement_m: disp.iter().sum::<f64>() / disp.len() as f64,
        max_joint_displacement_m: disp.iter().cloned().fold(0.0, f64::max),
        bone_length_cv_before: if cvs.is_empty() { 0.0 } else { cvs.iter().sum::<f64>() / cvs.len() as f64 },
        bone_length_spread_after_m: after.iter().map(|l| spread(l)).fold(0.0, f64::max),
        bone_lengths_m: after.iter().map(|l| l.first().copied().unwrap_or(0.0)).collect(),
    };
    Ok((locked, report))
}
