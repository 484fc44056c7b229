//! What retargeting reads from the human: body frames built from joint positions (so every
//! source, with or without rotations, gives the same frames), the floor level and foot contacts.
//!
//! Frames (x forward, y left, z up, the G1's link convention, so R_offset = I for every source):
//! pelvis: y = left hip − right hip, z = spine (or chest) − pelvis made orthogonal to y;
//! torso: y = left shoulder − right shoulder, z = neck (or head) − pelvis made orthogonal;
//! foot: x = toe − heel, z = world up made orthogonal to x.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use super::RetargetError;
use crate::body::{BodyJoint, HumanMotion};
use crate::config::RetargetSection;

/// One side's foot per frame.
#[derive(Debug, Clone)]
pub struct HumanFoot {
    /// Mid-point of heel and toe (world, m).
    pub sole_mid: Vec<Vector3<f64>>,
    pub rotation: Vec<UnitQuaternion<f64>>,
    /// Heading of the heel → toe line (rad): the foot's own, where `rotation` may fall back on the
    /// pelvis heading (a planted foot's heel and toe are both down, so the line is horizontal).
    pub sole_heading: Vec<f64>,
    /// Pitch of the heel → toe line (rad, heel above toe positive): a push-off rolling over the
    /// toe raises it, a heel strike lowers it.
    pub sole_pitch: Vec<f64>,
    /// Contact intervals [start, end] inclusive.
    pub contacts: Vec<(usize, usize)>,
    pub in_contact: Vec<bool>,
}

/// Human-side inputs of retargeting, unscaled.
#[derive(Debug, Clone)]
pub struct HumanTargets {
    pub n_frames: usize,
    pub fps: f64,
    /// Height of the heel/toe joints when a foot stands on the floor (m): the human's floor level.
    pub floor_z: f64,
    pub pelvis_rotation: Vec<UnitQuaternion<f64>>,
    pub torso_rotation: Vec<UnitQuaternion<f64>>,
    /// feet[0] left, feet[1] right.
    pub feet: [HumanFoot; 2],
}

/// Rotation with the given (approximate) y axis and z axis: z kept, y made orthogonal.
fn frame_yz(y: Vector3<f64>, z: Vector3<f64>) -> UnitQuaternion<f64> {
    let z = z.try_normalize(1e-12).unwrap_or(Vector3::z());
    let y = (y - z * y.dot(&z)).try_normalize(1e-12).unwrap_or(Vector3::y());
    let x = y.cross(&z);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z])))
}

/// Rotation with the given x axis and world up made orthogonal to it.
pub fn frame_x_up(x: Vector3<f64>) -> UnitQuaternion<f64> {
    let x = x.try_normalize(1e-12).unwrap_or(Vector3::x());
    let z = (Vector3::z() - x * x.z).try_normalize(1e-9).unwrap_or(Vector3::z());
    let y = z.cross(&x);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z])))
}

pub fn require(m: &HumanMotion, f: usize, j: BodyJoint) -> Result<Vector3<f64>, RetargetError> {
    m.canonical_position(f, j).ok_or(RetargetError::MissingJoint { joint: j.name() })
}

/// Intervals of `true` no shorter than `min_len` (2 for one the clip cuts at either end), after
/// filling `false` gaps shorter than `min_len`.
fn intervals(flags: &[bool], min_len: usize) -> Vec<(usize, usize)> {
    let mut f = flags.to_vec();
    // fill short gaps between contacts
    let mut i = 0;
    while i < f.len() {
        if !f[i] {
            let start = i;
            while i < f.len() && !f[i] {
                i += 1;
            }
            if start > 0 && i < f.len() && i - start < min_len {
                f[start..i].iter_mut().for_each(|v| *v = true);
            }
        } else {
            i += 1;
        }
    }
    let mut out = Vec::new();
    let mut i = 0;
    while i < f.len() {
        if f[i] {
            let start = i;
            while i < f.len() && f[i] {
                i += 1;
            }
            // an interval the clip cuts (touching its first or last frame) may be shorter: the
            // contact went on outside the clip; two frames still show the foot still
            let cut = start == 0 || i == f.len();
            if i - start >= min_len || (cut && i - start >= min_len.min(2)) {
                out.push((start, i - 1));
            }
        } else {
            i += 1;
        }
    }
    out
}

impl HumanTargets {
    /// Targets with contacts found from the feet's heights and speeds.
    pub fn build(m: &HumanMotion, cfg: &RetargetSection) -> Result<Self, RetargetError> {
        Self::build_with_contacts(m, cfg, None)
    }

    /// Targets; `given` (per frame, the left and right foot's contact probability, e.g. the
    /// world stage's soft contacts) replaces the contact detection: a foot is in contact where
    /// its probability exceeds `cfg.given_contact_threshold`.
    pub fn build_with_contacts(m: &HumanMotion, cfg: &RetargetSection, given: Option<&[[f64; 2]]>) -> Result<Self, RetargetError> {
        use BodyJoint::*;
        let n = m.n_frames;
        if let Some(g) = given
            && g.len() != n
        {
            return Err(RetargetError::Input { reason: format!("{} contact probabilities for {n} frames", g.len()) });
        }
        if n < 2 {
            return Err(RetargetError::Input { reason: format!("the motion has {n} frame(s); retargeting needs at least 2") });
        }
        let up_joint = if m.canonical.get(Spine).is_some() { Spine } else { Chest };
        let neck_joint = if m.canonical.get(Neck).is_some() { Neck } else { Head };
        let mut pelvis_rotation = Vec::with_capacity(n);
        let mut torso_rotation = Vec::with_capacity(n);
        for f in 0..n {
            let pel = require(m, f, Pelvis)?;
            let y = require(m, f, LeftHip)? - require(m, f, RightHip)?;
            pelvis_rotation.push(frame_yz(y, require(m, f, up_joint)? - pel));
            let ys = require(m, f, LeftShoulder)? - require(m, f, RightShoulder)?;
            torso_rotation.push(frame_yz(ys, require(m, f, neck_joint)? - pel));
        }
        // feet: heel, toe, their lower height and speed
        let sides = [(LeftHeel, LeftToe), (RightHeel, RightToe)];
        let mut low = [vec![0.0; n], vec![0.0; n]];
        let mut speed = [vec![0.0; n], vec![0.0; n]];
        let mut mids = [Vec::with_capacity(n), Vec::with_capacity(n)];
        let mut rots = [Vec::with_capacity(n), Vec::with_capacity(n)];
        let mut headings = [Vec::with_capacity(n), Vec::with_capacity(n)];
        let mut pitches = [Vec::with_capacity(n), Vec::with_capacity(n)];
        // the foot's heading: the horizontal ankle→toe direction where it is meaningful (most of
        // the bone's length horizontal, near the pelvis heading), else the pelvis heading; a
        // pointed swing foot or a rig whose toe sits below the ankle (Bandai Namco's) has none
        let ankles = [LeftAnkle, RightAnkle];
        for (s, (heel, toe)) in sides.iter().enumerate() {
            for f in 0..n {
                let h = require(m, f, *heel)?;
                let t = require(m, f, *toe)?;
                // the lower of heel and toe: the robot's foot is planted flat, so a contact is the
                // foot's low point standing still (the slower of the two would also count a
                // push-off rolling over the toe, which a flat robot foot cannot follow: tracking
                // in physics fails at the lift-off)
                let lower = if h.z <= t.z { *heel } else { *toe };
                low[s][f] = h.z.min(t.z);
                let (a, b) = if f == 0 { (0, 1) } else { (f - 1, f) };
                speed[s][f] = (require(m, b, lower)? - require(m, a, lower)?).norm() * m.fps;
                mids[s].push((h + t) / 2.0);
                let d = t - require(m, f, ankles[s])?;
                let horiz = Vector3::new(d.x, d.y, 0.0);
                let pelvis_fwd = pelvis_rotation[f] * Vector3::x();
                let pelvis_fwd = Vector3::new(pelvis_fwd.x, pelvis_fwd.y, 0.0);
                // continuous blend (no heading jumps): weight 1 when the horizontal share is ≥ 0.7
                // and the angle to the pelvis ≤ 45°, 0 when the share ≤ 0.3 or the angle ≥ 75°
                let share = horiz.norm() / d.norm().max(1e-9);
                let angle = if horiz.norm() > 1e-9 && pelvis_fwd.norm() > 1e-9 { horiz.angle(&pelvis_fwd) } else { std::f64::consts::PI };
                let w = ((share - 0.3) / 0.4).clamp(0.0, 1.0) * ((75f64.to_radians() - angle) / 30f64.to_radians()).clamp(0.0, 1.0);
                let base = frame_x_up(pelvis_fwd);
                let own = frame_x_up(t - h);
                rots[s].push(base.try_slerp(&own, w, 1e-9).unwrap_or(base));
                headings[s].push((t.y - h.y).atan2(t.x - h.x));
                pitches[s].push((h.z - t.z).atan2((t - h).xy().norm()));
            }
        }
        // floor level: first guess the 5th percentile of the lower sole joint, then the median of
        // its height over the frames that look like contact under that guess
        let mut all: Vec<f64> = low.iter().flatten().copied().collect();
        all.sort_by(f64::total_cmp);
        let guess = all[all.len() / 20];
        let mut stance: Vec<f64> = Vec::new();
        for s in 0..2 {
            for f in 0..n {
                if low[s][f] - guess < cfg.contact_height_m && speed[s][f] < cfg.contact_speed_m_per_s {
                    stance.push(low[s][f]);
                }
            }
        }
        let floor_z = crate::body::median(&mut stance).unwrap_or(guess);
        let feet = [0, 1].map(|s| {
            let flags: Vec<bool> = match given {
                Some(g) => g.iter().map(|p| p[s] > cfg.given_contact_threshold).collect(),
                None => (0..n).map(|f| low[s][f] - floor_z < cfg.contact_height_m && speed[s][f] < cfg.contact_speed_m_per_s).collect(),
            };
            let contacts = intervals(&flags, cfg.min_contact_frames.max(1));
            let mut in_contact = vec![false; n];
            for (a, b) in &contacts {
                in_contact[*a..=*b].iter_mut().for_each(|v| *v = true);
            }
            HumanFoot { sole_mid: std::mem::take(&mut mids[s]), rotation: std::mem::take(&mut rots[s]), sole_heading: std::mem::take(&mut headings[s]), sole_pitch: std::mem::take(&mut pitches[s]), contacts, in_contact }
        });
        Ok(Self { n_frames: n, fps: m.fps, floor_z, pelvis_rotation, torso_rotation, feet })
    }
}

#[cfg(test)]
mod tests {
    use super::intervals;

    /// A person standing still on the floor for 30 frames (canonical skeleton): detection finds
    /// both feet down throughout; given contacts that lift the left foot for frames 0–9 win.
    #[test]
    fn given_contacts_replace_the_detected_ones() {
        use crate::body::{BodyJoint, HumanMotion};
        let (skeleton, canonical) = BodyJoint::skeleton();
        let pose = crate::body::test_pose(0.0, 0.0);
        let n = 30;
        let motion = HumanMotion { skeleton, fps: 30.0, n_frames: n, positions: pose.iter().cycle().take(n * pose.len()).copied().collect(), rotations: None, canonical, kind: "test".into() };
        let cfg = crate::config::RetargetSection::default();
        let detected = super::HumanTargets::build(&motion, &cfg).unwrap();
        assert_eq!(detected.feet[0].contacts, vec![(0, n - 1)]);
        let given: Vec<[f64; 2]> = (0..n).map(|f| [if f < 10 { 0.0 } else { 0.5 }, 0.5]).collect();
        let t = super::HumanTargets::build_with_contacts(&motion, &cfg, Some(&given)).unwrap();
        assert_eq!((t.feet[0].contacts.clone(), t.feet[1].contacts.clone()), (vec![(10, n - 1)], vec![(0, n - 1)]));
        assert!(super::HumanTargets::build_with_contacts(&motion, &cfg, Some(&given[..5])).is_err());
    }

    #[test]
    fn short_contacts_are_dropped_and_short_gaps_filled() {
        let f = |s: &str| s.chars().map(|c| c == '1').collect::<Vec<_>>();
        assert_eq!(intervals(&f("0110000111110"), 3), vec![(7, 11)]);
        assert_eq!(intervals(&f("0110011111000"), 3), vec![(1, 9)]);
        assert_eq!(intervals(&f("1111011110"), 3), vec![(0, 8)]);
    }

    #[test]
    fn contacts_cut_by_the_clip_may_be_two_frames() {
        let f = |s: &str| s.chars().map(|c| c == '1').collect::<Vec<_>>();
        assert_eq!(intervals(&f("1100000011"), 3), vec![(0, 1), (8, 9)]);
        assert_eq!(intervals(&f("1000000001"), 3), Vec::<(usize, usize)>::new());
        assert_eq!(intervals(&f("0001100000"), 3), Vec::<(usize, usize)>::new());
    }
}
