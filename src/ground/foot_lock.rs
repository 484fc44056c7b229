//! Contact foot locking, the world stage's last step: while a heel or toe is in contact it holds
//! one point, the foot moves rigidly to hold it, and the leg follows by two-bone IK.
//!
//! Per point (heel, toe): contact runs are the cheapest contact/free segmentation of the
//! likelihood w = exp(−d²/2σ_h²)·exp(−v²/2σ_v²) of the foot's lowest point d and the point's
//! own speed v (`lock_weights`; w, not the softmaxed p, so both feet of a double stance lock).
//! A run's anchor is its mean position (3D); the point is pulled to it with a weight ω that is 1
//! in the run and fades just outside it. A toe-off holds the toe and lets the heel rise; a flat
//! foot holds both (`foot_move`). The ankle and every joint below it move rigidly; the knee is
//! re-placed so thigh and shank keep their lengths, in the plane of hip, old knee and new ankle
//! (two-bone IK, hip fixed).

use nalgebra::Vector3;

use super::contact_likelihood;
use crate::body::{BodyJoint, HumanMotion, JointSource};

/// When a foot locks: its contact likelihood's scales and the lock's ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootLockSettings {
    pub sigma_h_m: f64,
    pub sigma_v_m_per_s: f64,
    /// The likelihood at which contact and free cost the same.
    pub threshold: f64,
    /// Cost of a change between contact and free (nats).
    pub switch_cost: f64,
}

/// What locking did to one motion.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FootLockFigures {
    /// The largest horizontal move of a foot (m).
    pub max_shift_m: f64,
    /// Frames where some foot was moved.
    pub locked_frames: usize,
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
    /// The heel as a joint of the skeleton (`None` when it is derived from the ankle).
    heel_joint: Option<usize>,
    toe: usize,
    /// Joints of `foot` with no child.
    leaves: Vec<usize>,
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
    let foot: Vec<usize> = foot;
    let leaves = foot.iter().copied().filter(|&j| !parents.contains(&Some(j))).collect();
    let heel_joint = match heel {
        JointSource::Joint(h) => Some(h),
        JointSource::HeelBelowAnkle { .. } => None,
    };
    Some(Leg { hip, knee, ankle, foot, heel, heel_joint, toe, leaves })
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

/// A point's lock weight per frame. The contact likelihood w of the foot's sole height and
/// the point's own speed (central difference over ±`SPEED_SPAN` frames: a slow bias's
/// frame-to-frame wobble averages out) segments the frames into contact and free by the
/// cheapest two-state path (Viterbi): a frame costs −ln w in contact and −ln `threshold` free,
/// each change of state costs `switch_cost` nats, so one noisy frame neither starts nor breaks
/// a contact. ω = 1 in contact, fading by a smootherstep over `EASE_FRAMES` frames on either
/// side (a foot leaves and reaches its hold with continuous velocity and acceleration).
fn lock_weights(points: &[Vector3<f64>], sole_z: &[f64], fps: f64, cfg: &FootLockSettings) -> (Vec<bool>, Vec<f64>) {
    let n = points.len();
    let cost_in: Vec<f64> = (0..n)
        .map(|f| {
            let (a, b) = (f.saturating_sub(SPEED_SPAN), (f + SPEED_SPAN).min(n - 1));
            let speed = if b > a { (points[b] - points[a]).norm() * fps / (b - a) as f64 } else { 0.0 };
            -contact_likelihood(sole_z[f].max(0.0), speed, cfg.sigma_h_m, cfg.sigma_v_m_per_s).max(1e-300).ln()
        })
        .collect();
    let contact = segment(&cost_in, -cfg.threshold.clamp(1e-9, 1.0).ln(), cfg.switch_cost);
    // full inside a contact, fading (smootherstep) over `EASE_FRAMES` frames outside it
    let w = (0..n)
        .map(|f| {
            (0..=EASE_FRAMES)
                .filter(|&d| contact[f.saturating_sub(d)] || contact[(f + d).min(n - 1)])
                .map(|d| {
                    let x = 1.0 - d as f64 / (EASE_FRAMES + 1) as f64;
                    x * x * x * (x * (6.0 * x - 15.0) + 10.0)
                })
                .fold(0.0, f64::max)
        })
        .collect();
    (contact, w)
}

/// Frames over which a lock fades out after a contact and in before one.
const EASE_FRAMES: usize = 4;

/// Frames on each side of the speed's central difference.
const SPEED_SPAN: usize = 2;

/// The cheapest state path (true = contact) for per-frame costs `cost_in` (contact) and
/// `cost_out` (free), `switch` per change of state (Viterbi over two states).
fn segment(cost_in: &[f64], cost_out: f64, switch: f64) -> Vec<bool> {
    let n = cost_in.len();
    if n == 0 {
        return Vec::new();
    }
    // best[s] = cheapest cost of a path ending in state s; from[t][s] = its previous state
    let mut best = [cost_out, cost_in[0]];
    let mut from = vec![[0u8; 2]; n];
    for t in 1..n {
        let mut next = [0.0; 2];
        for s in 0..2 {
            let (stay, swap) = (best[s], best[1 - s] + switch);
            from[t][s] = if stay <= swap { s as u8 } else { (1 - s) as u8 };
            next[s] = stay.min(swap) + if s == 1 { cost_in[t] } else { cost_out };
        }
        best = next;
    }
    let mut state = if best[1] < best[0] { 1u8 } else { 0 };
    let mut path = vec![false; n];
    for t in (0..n).rev() {
        path[t] = state == 1;
        state = from[t][state as usize];
    }
    path
}

/// Where a point is held per frame: the mean of its positions over each contact run; a frame
/// outside the runs takes the nearest run's (it fades toward it, `lock_weights`), so two
/// contacts' fades never merge them into one hold.
fn anchors(points: &[Vector3<f64>], contact: &[bool]) -> Vec<Vector3<f64>> {
    let n = points.len();
    let mut runs: Vec<(usize, usize, Vector3<f64>)> = Vec::new();
    let mut f = 0;
    while f < n {
        if !contact[f] {
            f += 1;
            continue;
        }
        let start = f;
        while f < n && contact[f] {
            f += 1;
        }
        runs.push((start, f, points[start..f].iter().sum::<Vector3<f64>>() / (f - start) as f64));
    }
    (0..n)
        .map(|f| {
            let gap = |r: &(usize, usize, Vector3<f64>)| if f < r.0 { r.0 - f } else if f >= r.1 { f + 1 - r.1 } else { 0 };
            runs.iter().min_by_key(|r| gap(r)).map(|r| r.2).unwrap_or_else(Vector3::zeros)
        })
        .collect()
}

/// The foot's rigid move for one frame: heel and toe (h, t) pulled toward their anchors with
/// weights ω_h, ω_t. Translation Δ = (ω_h·d_h + ω_t·d_t)/(ω_h + ω_t) with d = ω·(anchor − point);
/// rotation about the heel–toe midpoint by min(ω_h, ω_t) of the turn that takes t − h onto the
/// anchors' t − h. Returns p ↦ R·(p − c) + c + Δ as (R, c, Δ).
fn foot_move(h: Vector3<f64>, t: Vector3<f64>, anchor: [Vector3<f64>; 2], w: [f64; 2]) -> (nalgebra::UnitQuaternion<f64>, Vector3<f64>, Vector3<f64>) {
    let d = [(anchor[0] - h) * w[0], (anchor[1] - t) * w[1]];
    let delta = (d[0] * w[0] + d[1] * w[1]) / (w[0] + w[1]).max(1e-12);
    let share = w[0].min(w[1]);
    let turn = if share > 0.0 {
        nalgebra::UnitQuaternion::rotation_between(&(t - h), &(anchor[1] - anchor[0])).map(|r| nalgebra::UnitQuaternion::identity().slerp(&r, share)).unwrap_or_else(nalgebra::UnitQuaternion::identity)
    } else {
        nalgebra::UnitQuaternion::identity()
    };
    (turn, (h + t) / 2.0, delta)
}

/// Locks every foot's contacts in place (world frame, ground at z = 0).
pub fn lock_feet(motion: &mut HumanMotion, cfg: &FootLockSettings) -> FootLockFigures {
    let n = motion.n_frames;
    let nj = motion.n_joints();
    let mut figures = FootLockFigures::default();
    let mut moved = vec![false; n];
    for side in 0..2 {
        let Some(leg) = leg(motion, side) else { continue };
        let heel_at = |m: &HumanMotion, f: usize| match leg.heel {
            JointSource::Joint(h) => m.position(f, h),
            JointSource::HeelBelowAnkle { ankle, .. } => m.position(f, ankle),
        };
        let heels: Vec<Vector3<f64>> = (0..n).map(|f| heel_at(motion, f)).collect();
        let toes: Vec<Vector3<f64>> = (0..n).map(|f| motion.position(f, leg.toe)).collect();
        // the foot is down by its lowest point, each point still by its own speed
        let sole_z: Vec<f64> = heels.iter().zip(&toes).map(|(h, t)| h.z.min(t.z)).collect();
        let ((heel_contact, heel_w), (toe_contact, toe_w)) = (lock_weights(&heels, &sole_z, motion.fps, cfg), lock_weights(&toes, &sole_z, motion.fps, cfg));
        let anchor = [anchors(&heels, &heel_contact), anchors(&toes, &toe_contact)];
        let w = [heel_w, toe_w];
        for k in 0..n {
            let wk = [w[0][k], w[1][k]];
            if wk[0] <= 0.0 && wk[1] <= 0.0 {
                continue;
            }
            let (turn, c, delta) = foot_move(heels[k], toes[k], [anchor[0][k], anchor[1][k]], wk);
            let base = k * nj;
            let (hip, knee, ankle) = (motion.positions[base + leg.hip], motion.positions[base + leg.knee], motion.positions[base + leg.ankle]);
            let wanted = turn * (ankle - c) + c + delta;
            if (wanted - ankle).norm() < 1e-9 && turn.angle() < 1e-9 {
                continue;
            }
            // the knee re-placed for the moved ankle; an out-of-reach ankle stops short and the
            // foot with it
            let (knee_new, ankle_new) = two_bone(hip, knee, ankle, wanted);
            let short = ankle_new - wanted;
            motion.positions[base + leg.knee] = knee_new;
            for &j in &leg.foot {
                let p = motion.positions[base + j];
                motion.positions[base + j] = turn * (p - c) + c + delta + short;
            }
            // heel and toe end at their held points: a rigid foot cannot meet both when its
            // heel–toe distance differs from the anchors' (each is its own bone from the ankle)
            for (point, j) in [(0, leg.heel_joint), (1, Some(leg.toe))] {
                if let Some(j) = j.filter(|j| leg.leaves.contains(j)) {
                    let p = motion.positions[base + j];
                    motion.positions[base + j] = p + (anchor[point][k] - p) * wk[point];
                }
            }
            figures.max_shift_m = figures.max_shift_m.max((ankle_new - ankle).xy().norm());
            moved[k] = true;
        }
    }
    figures.locked_frames = moved.iter().filter(|m| **m).count();
    figures
}

#[cfg(test)]
mod tests {
    use super::*;

    const SETTINGS: FootLockSettings = FootLockSettings { sigma_h_m: 0.05, sigma_v_m_per_s: 1.0, threshold: 0.5, switch_cost: 4.0 };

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
    fn one_noisy_frame_neither_starts_nor_breaks_a_contact() {
        // costs of contact per frame (−ln w); free costs −ln 0.5 ≈ 0.69
        let free = -(0.5f64).ln();
        let mut cost = vec![0.05; 20];
        cost[6] = 3.0; // one frame that looks like a lift
        for c in &mut cost[12..] {
            *c = 5.0; // a real swing
        }
        cost[16] = 0.0; // one frame inside the swing that looks still
        let path = segment(&cost, free, 4.0);
        assert!(path[..12].iter().all(|c| *c), "{path:?}");
        assert!(path[12..].iter().all(|c| !*c), "{path:?}");
        // with no switching cost every frame goes its own way
        let greedy = segment(&cost, free, 0.0);
        assert!(!greedy[6] && greedy[16], "{greedy:?}");
    }

    #[test]
    fn a_toe_off_holds_the_toe_while_the_heel_rises() {
        // the left heel rises at 3 m/s (a heel leaving the ground in swing) while the toe stays,
        // with a 6 mm/frame slide of the whole foot that the lock must take out of the toe
        let mut m = walker(16, 0.0);
        let nj = m.n_joints();
        for f in 0..16 {
            let heel = BodyJoint::LeftHeel.index();
            if f >= 8 {
                m.positions[f * nj + heel].z += 0.1 * (f - 7) as f64;
            }
            for j in [BodyJoint::LeftAnkle, BodyJoint::LeftHeel, BodyJoint::LeftToe] {
                m.positions[f * nj + j.index()].x += 0.006 * f as f64;
            }
        }
        let before = m.clone();
        lock_feet(&mut m, &SETTINGS);
        let toe = |m: &HumanMotion, f| m.canonical_position(f, BodyJoint::LeftToe).unwrap();
        let heel = |m: &HumanMotion, f| m.canonical_position(f, BodyJoint::LeftHeel).unwrap();
        for f in 1..16 {
            assert!((toe(&m, f) - toe(&m, f - 1)).norm() < 1e-9, "frame {f}: the toe moved");
        }
        // the heel still rises as it did
        assert!(heel(&m, 15).z - heel(&m, 7).z > 0.6, "{} → {}", heel(&m, 7).z, heel(&m, 15).z);
        assert!((heel(&m, 15).z - heel(&before, 15).z).abs() < 0.05);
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
