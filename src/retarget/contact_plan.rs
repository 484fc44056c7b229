//! The contact plan: where each robot foot goes in every frame, and how much its task weighs.
//!
//! In a contact the foot is planted flat: held at one pose (median position, mean heading), or,
//! when the human foot turns by more than `plant_pivot_min_turn_rad` (a pivot), turned with it
//! about the foot point that moves least. Where the human foot pushes off over its toe (or
//! strikes with its heel) beyond `plant_roll_min_pitch_rad`, the plant rolls about that edge of
//! the sole, the edge held on the floor. Between plants the swing follows the human's foot
//! shifted by the plants' offsets from it, spread over up to `plant_offset_spread_s`; next to a
//! contact the plant blends into that swing. A swing foot weighs `swing_foot_weight`, a planted
//! one `foot_weight`, and clears the floor by `swing_clearance_m` beyond the blends.

use nalgebra::{Matrix4, UnitQuaternion, Vector2, Vector3, Vector4};

use crate::body::{gaussian_smoothed, smootherstep, unwrapped, wrap_pi};
use crate::config::RetargetSection;

use super::HumanFoot;

/// A foot's sole centre in the world and its rotation.
pub type FootPose = (Vector3<f64>, UnitQuaternion<f64>);

/// One foot's plan: its target per frame (sole centre in the world, foot rotation), and the share
/// of `foot_weight` its task carries.
#[derive(Debug, Clone)]
pub struct FootPlan {
    pub target: Vec<FootPose>,
    pub weight_share: Vec<f64>,
    /// How high the sole must stay above the floor in each frame (m; the IK keeps it as a hard
    /// constraint): `swing_clearance_m` where the foot swings clear of its plants and their
    /// blends, 0 elsewhere.
    pub clearance_m: Vec<f64>,
    /// Contacts (by first frame) whose plant pivots, and the turn it follows (rad).
    pub pivots: Vec<(usize, f64)>,
}

/// Heading of a rotation: the yaw of its x axis (rad).
pub fn yaw_of(q: &UnitQuaternion<f64>) -> f64 {
    let x = q * Vector3::x();
    x.y.atan2(x.x)
}

fn yaw_rotation(yaw: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
}


/// The foot point c (in the foot's heading frame, xy) that moves least while the foot's
/// origin o_f turns by ψ_f: least squares of o_f + R(ψ_f)·c − m = 0 over the frames, for c and
/// the fixed world point m. `None` when the turn leaves it undetermined.
pub fn pivot_point(origins: &[Vector2<f64>], yaws: &[f64]) -> Option<(Vector2<f64>, Vector2<f64>)> {
    let mut ata = Matrix4::<f64>::zeros();
    let mut atb = Vector4::<f64>::zeros();
    for (o, &y) in origins.iter().zip(yaws) {
        let (s, c) = y.sin_cos();
        // rows [R, −I]·[c; m] = −o
        let rows = [[c, -s, -1.0, 0.0], [s, c, 0.0, -1.0]];
        for (r, rhs) in rows.iter().zip([-o.x, -o.y]) {
            let v = Vector4::from_row_slice(r);
            ata += v * v.transpose();
            atb += v * rhs;
        }
    }
    let x = ata.cholesky()?.solve(&atb);
    x.iter().all(|v| v.is_finite()).then(|| (Vector2::new(x[0], x[1]), Vector2::new(x[2], x[3])))
}

/// The plant of one contact [a, e], per frame: flat at z = 0, pitched about its toe (heel) edge
/// by `roll` (per frame of the contact, rad) where the human foot rolls over it.
fn plant(human: &[FootPose], sole_heading: &[f64], roll: &[f64], a: usize, e: usize, sole_extent: (Vector2<f64>, Vector2<f64>), cfg: &RetargetSection) -> (Vec<FootPose>, Option<f64>) {
    // the plant is fitted to where the foot would be flat: a rolling frame's sole centre moved
    // back by the roll's own shift (`rolled`), which is then put back on the fitted pose
    let span: Vec<FootPose> = human[a..=e].iter().zip(roll).map(|(&(p, r), &phi)| (p - roll_shift(yaw_of(&r), phi, sole_extent), r)).collect();
    let (poses, turn) = flat_plant(&span, &flat_headings(&sole_heading[a..=e], roll), sole_extent, cfg);
    (poses.iter().zip(roll).map(|(&pose, &phi)| rolled(pose, phi, sole_extent)).collect(), turn)
}

/// Heel → toe headings with each rolling frame's replaced by its nearest flat frame's: a foot
/// standing up on its toe has a steep heel → toe line whose heading is noise (the reconstructed
/// run's push-off read a 27° turn, a pivot that slid the sole). Unchanged when no frame is flat
/// or none rolls.
fn flat_headings(headings: &[f64], roll: &[f64]) -> Vec<f64> {
    let flat: Vec<usize> = (0..roll.len()).filter(|&i| roll[i] == 0.0).collect();
    if flat.is_empty() || flat.len() == roll.len() {
        return headings.to_vec();
    }
    (0..headings.len()).map(|i| headings[*flat.iter().min_by_key(|&&k| k.abs_diff(i)).unwrap_or(&i)]).collect()
}

/// The edge a sole rolls about: its toe edge (largest x) when the heel is up (φ > 0), its heel
/// edge when the toe is up.
fn roll_edge(phi: f64, sole_extent: (Vector2<f64>, Vector2<f64>)) -> f64 {
    if phi > 0.0 { sole_extent.1.x } else { sole_extent.0.x }
}

/// How far the sole centre moves when the foot at heading ψ pitches by φ about its edge at x_e
/// (the edge held): R(ψ)·(x_e(1 − cos φ), 0, x_e·sin φ).
fn roll_shift(yaw: f64, phi: f64, sole_extent: (Vector2<f64>, Vector2<f64>)) -> Vector3<f64> {
    let x_e = roll_edge(phi, sole_extent);
    yaw_rotation(yaw) * Vector3::new(x_e * (1.0 - phi.cos()), 0.0, x_e * phi.sin())
}

/// A flat pose pitched by φ about its roll edge (heel up φ > 0): the edge stays on the floor.
fn rolled((at, rotation): FootPose, phi: f64, sole_extent: (Vector2<f64>, Vector2<f64>)) -> FootPose {
    if phi == 0.0 {
        return (at, rotation);
    }
    let pitch = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), phi);
    (at + roll_shift(yaw_of(&rotation), phi, sole_extent), rotation * pitch)
}

/// The flat plant of one contact's frames: at z = 0.
fn flat_plant(span: &[FootPose], sole_heading: &[f64], sole_extent: (Vector2<f64>, Vector2<f64>), cfg: &RetargetSection) -> (Vec<FootPose>, Option<f64>) {
    let yaws = unwrapped(sole_heading);
    let turn = yaws.iter().copied().fold(f64::NEG_INFINITY, f64::max) - yaws.iter().copied().fold(f64::INFINITY, f64::min);
    if turn >= cfg.plant_pivot_min_turn_rad {
        // the heel → toe heading jitters by a few degrees frame to frame: the plant turns with
        // its Gaussian-smoothed course (σ = 3 frames), or the jitter would slide the sole
        let yaws = gaussian_smoothed(&yaws, 3.0);
        let origins: Vec<Vector2<f64>> = span.iter().map(|(p, _)| p.xy()).collect();
        if let Some((c, _)) = pivot_point(&origins, &yaws) {
            // the robot turns about a point of its own sole, held where that point of the human
            // foot is on average (the fit's own fixed point belongs to the unclamped point: on a
            // short, noisy contact it lay 1.6 m from the foot)
            let c = Vector2::new(c.x.clamp(sole_extent.0.x, sole_extent.1.x), c.y.clamp(sole_extent.0.y, sole_extent.1.y));
            let m = origins.iter().zip(&yaws).fold(Vector2::zeros(), |sum, (o, &y)| sum + o + nalgebra::Rotation2::new(y) * c) / origins.len() as f64;
            let poses = yaws
                .iter()
                .map(|&y| {
                    let r = yaw_rotation(y);
                    let p = m - (r * Vector3::new(c.x, c.y, 0.0)).xy();
                    (Vector3::new(p.x, p.y, 0.0), r)
                })
                .collect();
            return (poses, Some(turn));
        }
    }
    let mut xs: Vec<f64> = span.iter().map(|(p, _)| p.x).collect();
    let mut ys: Vec<f64> = span.iter().map(|(p, _)| p.y).collect();
    let (sx, sy) = span.iter().fold((0.0, 0.0), |(s, c), (_, r)| (s + yaw_of(r).sin(), c + yaw_of(r).cos()));
    let at = Vector3::new(crate::body::median(&mut xs).unwrap_or(0.0), crate::body::median(&mut ys).unwrap_or(0.0), 0.0);
    (vec![(at, yaw_rotation(sx.atan2(sy))); span.len()], None)
}

/// How far a plant's edge pose sits from the human foot at that frame: world position offset and
/// heading offset (rad). The plant is flat; the human foot's tilt is left to the edge blend.
type PlantOffset = (Vector3<f64>, f64);

fn offset_at(human: &FootPose, plant: &FootPose) -> PlantOffset {
    (plant.0 - human.0, wrap_pi(yaw_of(&plant.1) - yaw_of(&human.1)))
}

/// One contact's frames and its plant's offsets from the human foot at its first and last frame.
struct PlantEdges {
    start: usize,
    end: usize,
    first: PlantOffset,
    last: PlantOffset,
}

/// A swinging foot follows the human's foot shifted by the plants' offsets, each spread over up
/// to `spread` frames of the swing next to its plant instead of being made up in the few blend
/// frames: o(t) = o_b·(1 − S((t − e)/L)) + o_a·(1 − S((a − t)/L)) for a swing from the end e
/// of one plant to the start a of the next, S the smootherstep and L = min(a − e, spread). In a
/// swing no longer than `spread` this is o_b → o_a over the whole swing (S(τ) + S(1 − τ) = 1),
/// and a plant that differs from where the human foot left or lands by d adds a jerk of at most
/// 60·d/T³ over the swing's T seconds, where T was `plant_blend_frames` before; a longer swing
/// follows the human's own foot in its middle. Before the first plant and after the last the
/// plant's offset fades the same way.
fn spread_offsets(target: &mut [FootPose], human: &[FootPose], edges: &[PlantEdges], in_contact: &[bool], spread: f64) {
    let mut next = 0;
    let fade = |frames: f64, length: f64| 1.0 - smootherstep(frames / length);
    for f in 0..target.len() {
        if in_contact[f] {
            continue;
        }
        while next < edges.len() && edges[next].start <= f {
            next += 1;
        }
        let before = next.checked_sub(1).map(|i| &edges[i]);
        let after = edges.get(next);
        let length = match (before, after) {
            (Some(b), Some(a)) => ((a.start - b.end) as f64).min(spread),
            _ => spread,
        };
        let (mut p, mut yaw) = (Vector3::zeros(), 0.0);
        if let Some(b) = before {
            let w = fade((f - b.end) as f64, length);
            (p, yaw) = (p + w * b.last.0, yaw + w * b.last.1);
        }
        if let Some(a) = after {
            let w = fade((a.start - f) as f64, length);
            (p, yaw) = (p + w * a.first.0, yaw + w * a.first.1);
        }
        let (at, rotation) = human[f];
        target[f] = (at + p, yaw_rotation(yaw) * rotation);
    }
}

/// Per frame of a contact, how far its plant rolls (rad, heel up positive): the human foot's
/// heel → toe pitch (smoothed, σ = 1 frame) from the contact's median, less `min_pitch`. The
/// median is the contact's own flat: a rig's heel and toe need not sit at one height, and a
/// reconstructed foot is locked at a pitch of its own in each contact (−19° to +7° on one walk).
/// A stance's line wobbles by a few degrees; beyond that the foot rolls over its toe or heel,
/// and a sole held flat would keep its ankle where the human's has left: the leg runs out of
/// reach and the foot drags.
fn contact_roll(pitch: &[f64], min_pitch: f64) -> Vec<f64> {
    let flat_pitch = crate::body::median(&mut pitch.to_vec()).unwrap_or(0.0);
    gaussian_smoothed(pitch, 1.0).iter().map(|p| {
        let d = p - flat_pitch;
        d.signum() * (d.abs() - min_pitch).max(0.0)
    }).collect()
}

impl FootPlan {
    /// Plans one foot from the scaled human foot (sole-centre targets and rotations per frame),
    /// its contacts, and the robot's sole points relative to the sole centre (this foot's side).
    /// `fps` sets the frames `plant_offset_spread_s` spans.
    pub fn build(human: Vec<FootPose>, foot: &HumanFoot, sole_points: &[Vector3<f64>], fps: f64, cfg: &RetargetSection) -> Self {
        let n = human.len();
        let b = cfg.plant_blend_frames;
        let lo = sole_points.iter().fold(Vector2::repeat(f64::INFINITY), |a, p| a.inf(&p.xy()));
        let hi = sole_points.iter().fold(Vector2::repeat(f64::NEG_INFINITY), |a, p| a.sup(&p.xy()));
        let mut target = human.clone();
        let mut pivots = Vec::new();
        // next to a contact the target is the plant's edge pose blended into the human's own by
        // a smooth weight w (1 at the contact, 0 after plant_blend_frames): position, heading,
        // tilt and clearance together, so the foot leaves and reaches its plant at rest
        let mut blend: Vec<Option<(FootPose, f64)>> = vec![None; n];
        let mut edges = Vec::with_capacity(foot.contacts.len());
        for &(a, e) in &foot.contacts {
            let roll = contact_roll(&foot.sole_pitch[a..=e], cfg.plant_roll_min_pitch_rad);
            let (poses, turn) = plant(&human, &foot.sole_heading, &roll, a, e, (lo, hi), cfg);
            if let Some(t) = turn {
                pivots.push((a, t));
            }
            edges.push(PlantEdges { start: a, end: e, first: offset_at(&human[a], &poses[0]), last: offset_at(&human[e], &poses[e - a]) });
            target[a..=e].copy_from_slice(&poses);
            for k in 1..=b {
                let w = smootherstep(1.0 - k as f64 / (b + 1) as f64);
                for (f, edge) in [(a.checked_sub(k), poses[0]), (Some(e + k).filter(|x| *x < n), poses[e - a])] {
                    let Some(f) = f else { continue };
                    if !foot.in_contact[f] && blend[f].is_none_or(|o| o.1 < w) {
                        blend[f] = Some((edge, w));
                    }
                }
            }
        }
        let spread = cfg.plant_offset_spread_s * fps;
        if spread > b as f64 {
            spread_offsets(&mut target, &human, &edges, &foot.in_contact, spread);
        }
        let mut clearance_m = vec![0.0; n];
        for f in 0..n {
            let mut near_plant = if foot.in_contact[f] { 1.0 } else { 0.0 };
            if let Some(((at, rotation), w)) = blend[f] {
                // the height lets go sooner (w²) than the position and rotation (2w − w²), both
                // as smooth as w at either end: the first swing frame is off the floor while the
                // foot has hardly moved over it (it lifts before it moves, stops before it lands)
                let (w_up, w_flat) = (w * w, w * (2.0 - w));
                let p = target[f].0.lerp(&at, w_flat);
                target[f].0 = Vector3::new(p.x, p.y, (1.0 - w_up) * target[f].0.z);
                // the short way round: headings near ±π must not blend through a full turn
                target[f].1 = target[f].1.try_slerp(&rotation, w_flat, 1e-9).unwrap_or(rotation);
                near_plant = w_up;
            }
            // no sole point under the floor at the target orientation, and a swing foot clears
            // the floor by `swing_clearance_m` (a foot grazing the floor while moving would
            // slide), reached over the same blend
            let lowest = sole_points.iter().map(|p| (target[f].1 * p).z).fold(f64::INFINITY, f64::min);
            let clearance = (1.0 - near_plant) * cfg.swing_clearance_m;
            target[f].0.z = target[f].0.z.max(clearance - lowest);
            // (a hard row in the swing only: easing it through the blends too made the solves
            // fail, the kick's and the punch's soles overlapping the other leg in 2–3 frames)
            clearance_m[f] = if blend[f].is_none() { clearance } else { 0.0 };
        }
        // the weight share: 1 in contact, swing_foot_weight / foot_weight in the swing,
        // log-linear over a smooth step of plant_blend_frames on each side of a contact
        let ratio = (cfg.swing_foot_weight / cfg.foot_weight).clamp(1e-9, 1.0);
        let mut to_contact = vec![usize::MAX; n];
        let mut last = None;
        for (f, d) in to_contact.iter_mut().enumerate() {
            last = if foot.in_contact[f] { Some(f) } else { last };
            if let Some(c) = last {
                *d = f - c;
            }
        }
        last = None;
        for (f, d) in to_contact.iter_mut().enumerate().rev() {
            last = if foot.in_contact[f] { Some(f) } else { last };
            if let Some(c) = last {
                *d = (*d).min(c - f);
            }
        }
        let weight_share = to_contact
            .iter()
            .map(|&d| {
                let t = (1.0 - d as f64 / (b + 1) as f64).clamp(0.0, 1.0);
                ratio.powf(1.0 - t * t * (3.0 - 2.0 * t))
            })
            .collect();
        Self { target, weight_share, clearance_m, pivots }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pivot_point_of_a_turning_foot_is_recovered() {
        // a foot turning 90° about its point c = (0.08, −0.02) held at m = (1, 2)
        let (c, m) = (Vector2::new(0.08, -0.02), Vector2::new(1.0, 2.0));
        let yaws: Vec<f64> = (0..20).map(|k| 0.3 + k as f64 * std::f64::consts::FRAC_PI_2 / 19.0).collect();
        let origins: Vec<Vector2<f64>> = yaws.iter().map(|&y| m - nalgebra::Rotation2::new(y) * c).collect();
        let (c_fit, m_fit) = pivot_point(&origins, &yaws).unwrap();
        assert!((c_fit - c).norm() < 1e-9 && (m_fit - m).norm() < 1e-9, "{c_fit} {m_fit}");
    }

    /// A foot that slides 10 cm through a contact (frames 0–19, x 0 → 0.1 m), swings to x = 0.4 m
    /// (frames 20–39) and stands there (40–59).
    fn sliding_then_swinging_foot() -> (Vec<FootPose>, HumanFoot) {
        let x = |f: usize| if f < 20 { 0.1 * f as f64 / 19.0 } else if f < 40 { 0.1 + 0.3 * smootherstep((f - 19) as f64 / 21.0) } else { 0.4 };
        let z = |f: usize| if (20..40).contains(&f) { 0.1 * (std::f64::consts::PI * (f - 19) as f64 / 21.0).sin() } else { 0.0 };
        let human: Vec<FootPose> = (0..60).map(|f| (Vector3::new(x(f), 0.1, z(f)), UnitQuaternion::identity())).collect();
        let in_contact: Vec<bool> = (0..60).map(|f| !(20..40).contains(&f)).collect();
        let foot = HumanFoot { sole_mid: human.iter().map(|p| p.0).collect(), rotation: vec![UnitQuaternion::identity(); 60], sole_heading: vec![0.0; 60], sole_pitch: vec![0.0; 60], contacts: vec![(0, 19), (40, 59)], in_contact };
        (human, foot)
    }

    fn largest_third_difference(x: &[f64]) -> f64 {
        x.windows(4).map(|w| (w[3] - 3.0 * w[2] + 3.0 * w[1] - w[0]).abs()).fold(0.0, f64::max)
    }

    #[test]
    fn a_plant_offset_is_made_up_over_the_whole_swing() {
        let (human, foot) = sliding_then_swinging_foot();
        let soles = [Vector3::new(-0.05, -0.03, 0.0), Vector3::new(0.1, 0.03, 0.0)];
        // a spread of 1 s covers the 21-frame (0.7 s) swing
        let cfg = RetargetSection { plant_offset_spread_s: 1.0, ..RetargetSection::default() };
        let plan = FootPlan::build(human.clone(), &foot, &soles, 30.0, &cfg);
        // the first plant holds the median x (0.05 m, 5 cm behind where the human foot leaves at
        // frame 19), the second the human's 0.4 m: mid-swing, beyond the blends, the target is the
        // human foot shifted by −5 cm × (1 − smootherstep((f − 19) / 21))
        for f in 20 + cfg.plant_blend_frames..40 - cfg.plant_blend_frames {
            let expected = human[f].0.x - 0.05 * (1.0 - smootherstep((f - 19) as f64 / 21.0));
            assert!((plan.target[f].0.x - expected).abs() < 1e-3, "frame {f}: {} against {expected}", plan.target[f].0.x);
        }
        // a spread of 0.2 s (6 frames) fades the offset by frame 25 and the swing's middle is the
        // human's own foot
        let short = FootPlan::build(human.clone(), &foot, &soles, 30.0, &RetargetSection { plant_offset_spread_s: 0.2, ..cfg.clone() });
        for f in 25..=34 {
            assert!((short.target[f].0.x - human[f].0.x).abs() < 1e-9, "frame {f}: {} against {}", short.target[f].0.x, human[f].0.x);
        }
        // and the swing is smoother than with the offset made up within the blend frames
        let xs = |p: &FootPlan| p.target[15..45].iter().map(|t| t.0.x).collect::<Vec<_>>();
        let blended = FootPlan::build(human, &foot, &soles, 30.0, &RetargetSection { plant_offset_spread_s: 0.0, ..cfg });
        let (spread_jerk, blend_jerk) = (largest_third_difference(&xs(&plan)), largest_third_difference(&xs(&blended)));
        // (the offset's own part shrinks by (21 / 5)³; the human's swing and the edge blends stay)
        assert!(spread_jerk < 0.5 * blend_jerk, "largest third difference {spread_jerk:.4} m spread, {blend_jerk:.4} m blended");
    }

    #[test]
    fn a_short_pivot_whose_fit_leaves_the_sole_is_held_at_the_foot() {
        // three frames turning 0.46 rad while the foot origin moves 10 cm sideways: the point of
        // the foot that moves least lies ~20 cm to its side, off the sole
        let yaws = [0.0, 0.23, 0.46];
        let origins = [Vector2::new(0.0, 0.0), Vector2::new(0.0, 0.05), Vector2::new(0.0, 0.1)];
        let (lo, hi) = (Vector2::new(-0.05, -0.03), Vector2::new(0.14, 0.03));
        let (c, m) = pivot_point(&origins, &yaws).unwrap();
        assert!(c.x < lo.x || c.x > hi.x || c.y < lo.y || c.y > hi.y, "the fit's point {c} is on the sole: the case is not tested");
        let human: Vec<FootPose> = origins.iter().zip(yaws).map(|(o, y)| (Vector3::new(o.x, o.y, 0.0), yaw_rotation(y))).collect();
        let (poses, turn) = plant(&human, &yaws, &[0.0; 3], 0, 2, (lo, hi), &RetargetSection::default());
        assert!(turn.is_some(), "a 0.46 rad turn pivots");
        for (f, (p, _)) in poses.iter().enumerate() {
            let off = (p.xy() - origins[f]).norm();
            assert!(off < 0.06, "frame {f}: the plant is {off:.3} m from the foot (the fit's fixed point {m} is {:.3} m away)", m.norm());
        }
    }

    /// A 12-frame contact whose last 6 frames push off over the toe: the toe stays at x = 0.1 m
    /// (the sole's toe edge) while the heel rises to 40°, the heel → toe heading jittering by
    /// ±0.4 rad once the line is steeper than 20° (as a reconstructed push-off's does).
    #[test]
    fn a_push_off_rolls_the_plant_about_its_toe_and_keeps_the_toe_still() {
        let n = 12;
        let heel_pitch = |f: usize| if f < 6 { 0.0 } else { 40f64.to_radians() * (f - 5) as f64 / 6.0 };
        let (toe_x, half) = (0.1, 0.1);
        let human: Vec<FootPose> = (0..n)
            .map(|f| {
                let p = heel_pitch(f);
                // the sole centre half a foot behind the toe along the pitched foot
                let at = Vector3::new(toe_x - half * p.cos(), 0.0, half * p.sin());
                (at, UnitQuaternion::from_axis_angle(&Vector3::y_axis(), p))
            })
            .collect();
        let headings: Vec<f64> = (0..n).map(|f| if f < 8 { 0.0 } else { 0.4 * if f % 2 == 0 { 1.0 } else { -1.0 } }).collect();
        let pitches: Vec<f64> = (0..n).map(heel_pitch).collect();
        let foot = HumanFoot { sole_mid: human.iter().map(|p| p.0).collect(), rotation: human.iter().map(|p| p.1).collect(), sole_heading: headings, sole_pitch: pitches, contacts: vec![(0, n - 1)], in_contact: vec![true; n] };
        let soles = [Vector3::new(-half, -0.03, 0.0), Vector3::new(half, 0.03, 0.0)];
        let cfg = RetargetSection::default();
        let plan = FootPlan::build(human, &foot, &soles, 30.0, &cfg);
        assert!(plan.pivots.is_empty(), "the steep frames' heading jitter read as a pivot: {:?}", plan.pivots);
        // the toe edge (x = +half in the sole frame) in the world, every frame of the contact
        let toe: Vec<Vector3<f64>> = plan.target.iter().map(|(at, r)| at + r * Vector3::new(half, 0.0, 0.0)).collect();
        for (f, t) in toe.iter().enumerate() {
            assert!((t - toe[0]).norm() < 1e-6, "frame {f}: the toe edge moved {:.4} m", (t - toe[0]).norm());
            assert!(t.z.abs() < 1e-6, "frame {f}: the toe edge is {:.4} m off the floor", t.z);
        }
        // and the plant pitches with the heel beyond the flat stance's allowance (smoothed σ = 1)
        let pitch_of = |r: &UnitQuaternion<f64>| { let x = r * Vector3::x(); (-x.z).atan2(x.xy().norm()) };
        let last = pitch_of(&plan.target[n - 1].1);
        assert!(last > 30f64.to_radians() - cfg.plant_roll_min_pitch_rad && last < 40f64.to_radians(), "last frame's pitch {:.1}°", last.to_degrees());
        assert!(pitch_of(&plan.target[2].1).abs() < 1e-9, "a flat frame pitched");
    }

    #[test]
    fn unwrapped_headings_cross_pi_without_a_turn() {
        let y = unwrapped(&[3.0, 3.1, -3.1, -3.0]);
        assert!((y[3] - y[0] - (std::f64::consts::TAU - 6.0)).abs() < 1e-9, "{y:?}");
    }
}
