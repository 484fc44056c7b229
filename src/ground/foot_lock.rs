//! Contact foot locking, the world stage's last step: while a foot is in contact its centre
//! (mid heel–toe) holds one horizontal point, and the leg follows by two-bone IK.
//!
//! Per foot and contact run (lock weight ω > 0): anchor a = Σ ω·c / Σ ω over the run's foot
//! centres c (xy); the foot moves by Δ(f) = ω(f)·(a − c(f)). ω = smoothstep of the foot's own
//! contact likelihood w = exp(−d²/2σ_h²)·exp(−v²/2σ_v²) (the soft contact before its softmax,
//! so both feet of a double stance lock) between `foot_lock_from` and `foot_lock_full`. The
//! ankle (and every joint below it) moves by Δ; the knee is re-placed so thigh and shank keep
//! their lengths, in the plane of hip, old knee and new ankle (two-bone IK, hip fixed).

use nalgebra::Vector3;

use super::contact_likelihood;
use crate::body::{BodyJoint, HumanMotion, JointSource};

/// When a foot locks: its contact likelihood's scales and the lock's ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootLockSettings {
    pub sigma_h_m: f64,
    pub sigma_v_m_per_s: f64,
    /// ω = 0 at or below this likelihood, 1 at or above `full`.
    pub from: f64,
    pub full: f64,
}

/// What locking did to one motion.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FootLockFigures {
    /// The largest horizontal move of a foot (m).
    pub max_shift_m: f64,
    /// Frames where some foot was moved.
    pub locked_frames: usize,
}

fn smoothstep(x: f64) -> f64 {
    let t = x.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// The joints of one leg, as skeleton indices.
struct Leg {
    hip: usize,
    knee: usize,
    ankle: usize,
    /// The ankle and every joint below it (moved rigidly with it).
    foot: Vec<usize>,
    /// Heel and toe, whose mid-point is the foot centre (the heel may sit under the ankle).
    heel: JointSource,
    toe: usize,
}

fn joint(motion: &HumanMotion, j: BodyJoint) -> Option<usize> {
    match motion.canonical.get(j)? {
        JointSource::Joint(i) => Some(i),
        JointSource::HeelBelowAnkle { .. } => None,
    }
}

fn leg(motion: &HumanMotion, side: usize) -> Option<Leg> {
    let [hip, knee, ankle, heel, toe] = if side == 0 {
        [BodyJoint::LeftHip, BodyJoint::LeftKnee, BodyJoint::LeftAnkle, BodyJoint::LeftHeel, BodyJoint::LeftToe]
    } else {
        [BodyJoint::RightHip, BodyJoint::RightKnee, BodyJoint::RightAnkle, BodyJoint::RightHeel, BodyJoint::RightToe]
    };
    let (hip, knee, ankle, toe) = (joint(motion, hip)?, joint(motion, knee)?, joint(motion, ankle)?, joint(motion, toe)?);
    let heel = motion.canonical.get(heel)?;
    // the ankle's subtree: a joint is in it when its parent chain reaches the ankle
    let parents = &motion.skeleton.parents;
    let foot = (0..motion.n_joints())
        .filter(|&j| {
            let mut k = Some(j);
            while let Some(i) = k {
                if i == ankle {
                    return true;
                }
                k = parents[i];
            }
            false
        })
        .collect();
    Some(Leg { hip, knee, ankle, foot, heel, toe })
}

/// The new knee for `ankle_new` with the hip fixed: thigh and shank lengths kept, the knee in
/// the plane of hip, old knee and new ankle, on the old knee's side.
fn two_bone(hip: Vector3<f64>, knee: Vector3<f64>, ankle: Vector3<f64>, ankle_new: Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let (l1, l2) = ((knee - hip).norm(), (ankle - knee).norm());
    let to = ankle_new - hip;
    let d_raw = to.norm();
    if d_raw < 1e-9 || l1 < 1e-9 || l2 < 1e-9 {
        return (knee, ankle);
    }
    // out of reach: the leg straight toward the target, the ankle where it ends
    let d = d_raw.clamp((l1 - l2).abs() + 1e-9, l1 + l2 - 1e-9);
    let axis = to / d_raw;
    let ankle_out = hip + axis * d;
    // distance along the axis to the knee's foot point, and the knee's height off the axis
    let along = (l1 * l1 - l2 * l2 + d * d) / (2.0 * d);
    let off = (l1 * l1 - along * along).max(0.0).sqrt();
    let mut bend = (knee - hip) - axis * (knee - hip).dot(&axis);
    if bend.norm() < 1e-9 {
        // a straight old leg: bend forward of the leg's travel (any perpendicular, stable)
        bend = axis.cross(&Vector3::z()).cross(&axis);
        if bend.norm() < 1e-9 {
            bend = Vector3::x();
        }
    }
    (hip + axis * along + bend.normalize() * off, ankle_out)
}

/// Locks every foot's contacts in place (world frame, ground at z = 0).
pub fn lock_feet(motion: &mut HumanMotion, cfg: &FootLockSettings) -> FootLockFigures {
    let n = motion.n_frames;
    let nj = motion.n_joints();
    let mut figures = FootLockFigures::default();
    let mut moved = vec![false; n];
    for side in 0..2 {
        let Some(leg) = leg(motion, side) else { continue };
        let centre = |m: &HumanMotion, f: usize| {
            let heel = match leg.heel {
                JointSource::Joint(h) => m.position(f, h),
                JointSource::HeelBelowAnkle { ankle, .. } => m.position(f, ankle),
            };
            ((heel + m.position(f, leg.toe)) / 2.0).xy()
        };
        let sole_z = |m: &HumanMotion, f: usize| {
            let heel = match leg.heel {
                JointSource::Joint(h) => m.position(f, h).z,
                JointSource::HeelBelowAnkle { ankle, .. } => m.position(f, ankle).z,
            };
            heel.min(m.position(f, leg.toe).z)
        };
        let w: Vec<f64> = (0..n)
            .map(|f| {
                let (a, b) = (f.saturating_sub(1), (f + 1).min(n - 1));
                let speed = if b > a { (centre(motion, b) - centre(motion, a)).norm() * motion.fps / (b - a) as f64 } else { 0.0 };
                let likelihood = contact_likelihood(sole_z(motion, f).max(0.0), speed, cfg.sigma_h_m, cfg.sigma_v_m_per_s);
                smoothstep((likelihood - cfg.from) / (cfg.full - cfg.from).max(1e-9))
            })
            .collect();
        // the lock eases in and out over a few frames ([1 4 6 4 1]/16), not at w's own pace
        let w: Vec<f64> = (0..n)
            .map(|f| {
                let at = |k: isize| w[(f as isize + k).clamp(0, n as isize - 1) as usize];
                (at(-2) + 4.0 * at(-1) + 6.0 * at(0) + 4.0 * at(1) + at(2)) / 16.0
            })
            .collect();
        let mut f = 0;
        while f < n {
            if w[f] <= 0.0 {
                f += 1;
                continue;
            }
            let start = f;
            while f < n && w[f] > 0.0 {
                f += 1;
            }
            let run = start..f;
            let total: f64 = run.clone().map(|k| w[k]).sum();
            let anchor = run.clone().map(|k| centre(motion, k) * w[k]).sum::<nalgebra::Vector2<f64>>() / total;
            for k in run {
                let shift = (anchor - centre(motion, k)) * w[k];
                if shift.norm() < 1e-9 {
                    continue;
                }
                let base = k * nj;
                let (hip, knee, ankle) = (motion.positions[base + leg.hip], motion.positions[base + leg.knee], motion.positions[base + leg.ankle]);
                let wanted = ankle + Vector3::new(shift.x, shift.y, 0.0);
                let (knee_new, ankle_new) = two_bone(hip, knee, ankle, wanted);
                let foot_move = ankle_new - ankle;
                motion.positions[base + leg.knee] = knee_new;
                for &j in &leg.foot {
                    motion.positions[base + j] += foot_move;
                }
                figures.max_shift_m = figures.max_shift_m.max(foot_move.xy().norm());
                moved[k] = true;
            }
        }
    }
    figures.locked_frames = moved.iter().filter(|m| **m).count();
    figures
}

#[cfg(test)]
mod tests {
    use super::*;

    const SETTINGS: FootLockSettings = FootLockSettings { sigma_h_m: 0.05, sigma_v_m_per_s: 1.0, from: 0.3, full: 0.7 };

    /// Lifts the left foot by `dz` on every frame.
    fn lift_left(m: &mut HumanMotion, dz: f64) {
        let nj = m.n_joints();
        for f in 0..m.n_frames {
            for j in [BodyJoint::LeftAnkle, BodyJoint::LeftHeel, BodyJoint::LeftToe] {
                m.positions[f * nj + j.index()].z += dz;
            }
        }
    }

    fn walker(n: usize, slide_m_per_frame: f64) -> HumanMotion {
        let (skeleton, canonical) = BodyJoint::skeleton();
        let mut positions = Vec::new();
        for f in 0..n {
            // a standing pose whose left foot slides forward each frame
            let mut p = crate::body::test_pose(0.0, 0.0);
            // knees bent forward (the test pose's legs are straight: any horizontal move of
            // the ankle would be out of reach)
            for j in [BodyJoint::LeftKnee, BodyJoint::RightKnee] {
                p[j.index()].x += 0.08;
            }
            for j in [BodyJoint::LeftAnkle, BodyJoint::LeftHeel, BodyJoint::LeftToe] {
                p[j.index()].x += slide_m_per_frame * f as f64;
            }
            positions.extend(p);
        }
        HumanMotion { skeleton, fps: 30.0, n_frames: n, positions, rotations: None, canonical, kind: "test".into() }
    }

    fn len(m: &HumanMotion, f: usize, a: BodyJoint, b: BodyJoint) -> f64 {
        (m.canonical_position(f, a).unwrap() - m.canonical_position(f, b).unwrap()).norm()
    }

    #[test]
    fn a_sliding_contact_foot_is_held_and_the_leg_keeps_its_lengths() {
        let mut m = walker(20, 0.004);
        let before = m.clone();
        let figs = lock_feet(&mut m, &SETTINGS);
        assert_eq!(figs.locked_frames, 20);
        let toe = |m: &HumanMotion, f| m.canonical_position(f, BodyJoint::LeftToe).unwrap();
        for f in 1..20 {
            assert!((toe(&m, f) - toe(&m, f - 1)).xy().norm() < 1e-9, "frame {f}: the locked foot moved {} → {}", toe(&m, f - 1), toe(&m, f));
            for (a, b) in [(BodyJoint::LeftHip, BodyJoint::LeftKnee), (BodyJoint::LeftKnee, BodyJoint::LeftAnkle), (BodyJoint::LeftAnkle, BodyJoint::LeftToe)] {
                assert!((len(&m, f, a, b) - len(&before, f, a, b)).abs() < 1e-9, "{a:?}–{b:?} changed length");
            }
            // the hip and the other leg are untouched
            assert_eq!(m.canonical_position(f, BodyJoint::LeftHip), before.canonical_position(f, BodyJoint::LeftHip));
            assert_eq!(m.canonical_position(f, BodyJoint::RightToe), before.canonical_position(f, BodyJoint::RightToe));
        }
        // the anchor is the run's mean: the middle frame hardly moves
        assert!((toe(&m, 10) - toe(&before, 10)).xy().norm() < 0.003);
    }

    #[test]
    fn a_foot_in_the_air_is_left_alone() {
        // the left foot 20 cm up (w = e^−8) and sliding; the right foot still on the ground
        let mut m = walker(10, 0.01);
        lift_left(&mut m, 0.2);
        let before = m.clone();
        lock_feet(&mut m, &SETTINGS);
        let left: Vec<usize> = [BodyJoint::LeftKnee, BodyJoint::LeftAnkle, BodyJoint::LeftHeel, BodyJoint::LeftToe].iter().map(|j| j.index()).collect();
        for f in 0..10 {
            for &j in &left {
                assert_eq!(m.position(f, j), before.position(f, j));
            }
        }
    }

    #[test]
    fn two_bone_reaches_a_reachable_ankle_and_straightens_toward_an_unreachable_one() {
        let (hip, knee, ankle) = (Vector3::new(0.0, 0.0, 1.0), Vector3::new(0.05, 0.0, 0.55), Vector3::new(0.0, 0.0, 0.1));
        let (k, a) = two_bone(hip, knee, ankle, Vector3::new(0.1, 0.05, 0.12));
        assert!((a - Vector3::new(0.1, 0.05, 0.12)).norm() < 1e-9);
        assert!(((k - hip).norm() - (knee - hip).norm()).abs() < 1e-9 && ((a - k).norm() - (ankle - knee).norm()).abs() < 1e-9);
        assert!(k.x > 0.0, "the knee stays on its side");
        let (_, far) = two_bone(hip, knee, ankle, Vector3::new(0.0, 0.0, -2.0));
        assert!(((far - hip).norm() - ((knee - hip).norm() + (ankle - knee).norm())).abs() < 1e-6);
    }
}
