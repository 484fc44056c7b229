//! Contact foot locking, the world stage's last step: while a heel or toe is in contact it holds
//! one point, and the leg follows by two-bone IK.
//!
//! Per point (heel, toe): contact runs are the cheapest contact/free segmentation of the
//! likelihood w = exp(−d²/2σ_h²)·exp(−v²/2σ_v²) of the foot's lowest point d and the point's
//! own speed v (`contact_frames`; w, not the softmaxed p, so both feet of a double stance lock).
//! A run whose point moves quickly from one place to another well clear of its wander is split
//! there (`split_steps`): a shuffle step or a pivot that barely lifts the foot.
//! In a run the point goes to the run's mean position (3D); between runs it keeps the runs'
//! end offsets, faded over the gap (`offsets`), so it never snaps back. The ankle is held the
//! same way while the foot is flat (heel and toe down), so a planted foot keeps one shape; a
//! toe-off holds the toe and lets the heel rise. The knee is re-placed so thigh and shank keep
//! their lengths, in the plane of hip, old knee and new ankle (two-bone IK, hip fixed).

use nalgebra::Vector3;

use super::contact_likelihood;
use crate::body::{BodyJoint, HumanMotion, JointSource, gaussian_smoothed, smootherstep, unwrapped};

/// When a foot locks: its contact likelihood's scales and the lock's ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootLockSettings {
    pub sigma_h_m: f64,
    pub sigma_v_m_per_s: f64,
    /// The likelihood at which contact and free cost the same.
    pub threshold: f64,
    /// Cost of a change between contact and free (nats).
    pub switch_cost: f64,
    /// Time over which a hold's offset fades out after a contact and in before one (s).
    pub spread_s: f64,
    /// Holds at least this far apart, joined within `step_s`, are two contacts (m; 0 = never split).
    pub step_m: f64,
    pub step_s: f64,
    /// A contact whose heading steps by at least this with the body turns with it (rad; 0 = never).
    pub turn_rad: f64,
}

/// What locking did to one motion.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FootLockFigures {
    /// The largest horizontal move of a foot (m).
    pub max_shift_m: f64,
    /// Frames where some foot was moved.
    pub locked_frames: usize,
    /// Per frame, whether the left and right foot turn on the floor there (`turning_holds`:
    /// the frames whose held heading moves).
    pub turning: Vec<[bool; 2]>,
}

/// The joints of one leg, as skeleton indices.
struct Leg {
    hip: usize,
    knee: usize,
    ankle: usize,
    /// The ankle and every joint below it (moved with it; heel and toe then go to their own targets).
    foot: Vec<usize>,
    /// Heel and toe, whose mid-point is the foot centre (the heel may sit under the ankle).
    heel: JointSource,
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
    let foot: Vec<usize> = (0..motion.n_joints())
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
    let leaves = foot.iter().copied().filter(|&j| !parents.contains(&Some(j))).collect();
    Some(Leg { hip, knee, ankle, foot, heel, toe, leaves })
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

/// A point's contact frames before the step split. The contact likelihood w of the foot's
/// sole height and the point's own speed (central difference over ±`SPEED_SPAN` frames: a slow
/// bias's frame-to-frame wobble averages out) segments the frames into contact and free by the
/// cheapest two-state path (Viterbi): a frame costs `contact_cost` more in contact than free,
/// each change of state costs `switch_cost` nats, so one noisy frame neither starts nor breaks
/// a contact.
fn seen_contacts(points: &[Vector3<f64>], sole_z: &[f64], fps: f64, cfg: &FootLockSettings) -> Vec<bool> {
    let n = points.len();
    let cost_in: Vec<f64> = (0..n)
        .map(|f| {
            let (a, b) = (f.saturating_sub(SPEED_SPAN), (f + SPEED_SPAN).min(n - 1));
            let speed = if b > a { (points[b] - points[a]).norm() * fps / (b - a) as f64 } else { 0.0 };
            contact_cost(contact_likelihood(sole_z[f].max(0.0), speed, cfg.sigma_h_m, cfg.sigma_v_m_per_s), cfg.threshold)
        })
        .collect();
    segment(&cost_in, 0.0, cfg.switch_cost)
}

/// The contacts `seen` with every run split at its steps (`split_steps`).
fn split_contacts(points: &[Vector3<f64>], seen: &[bool], fps: f64, cfg: &FootLockSettings) -> Vec<bool> {
    let mut contact = seen.to_vec();
    let max_step_frames = (cfg.step_s * fps).round() as usize;
    for (a, b) in runs(seen) {
        split_steps(points, &mut contact, a, b, cfg.step_m, max_step_frames);
    }
    contact
}

/// Heel and toe contacts with their steps agreed: a foot steps as one. A stretch of frames the
/// step split freed for one point stands only if the other point's split also freed frames
/// within a stretch's length of it, and is then freed for both; otherwise it is undone and the
/// point stays held. Split on its own, the heel of a reconstructed punch took its new hold
/// while the toe kept its old one, and the foot stretched from 7 to 15 cm and turned 150° on
/// the floor. The one exception is a pivot (`is_pivot`): the point steps about the other, held,
/// at the foot's own length, so holding both keeps the foot's shape and turns it (a spinning
/// kick's heel circling the planted toe). `seen` are the points' contacts before the split,
/// `split` after it; `points` are [heel, toe] per frame.
fn agreed_steps(seen: [&[bool]; 2], split: [&[bool]; 2], points: [&[Vector3<f64>]; 2]) -> [Vec<bool>; 2] {
    let mut out = [split[0].to_vec(), split[1].to_vec()];
    let n = seen[0].len();
    let freed = |p: usize, f: usize| seen[p][f] && !split[p][f];
    for p in 0..2 {
        let q = 1 - p;
        for (a, b) in runs(&(0..n).map(|f| freed(p, f)).collect::<Vec<bool>>()) {
            let len = (b - a).max(MIN_HOLD_FRAMES);
            let agreed = (a.saturating_sub(len)..(b + len).min(n)).any(|f| freed(q, f));
            if !agreed && is_pivot([points[p], points[q]], split[p], split[q], a, b) {
                continue;
            }
            for f in a..b {
                if agreed {
                    out[q][f] = false;
                } else {
                    out[p][f] = true;
                }
            }
        }
    }
    out
}

/// How much longer or shorter than the foot as seen a pivot may leave it (ratio): the punch's
/// lone heel step stretched it 2.1×.
const PIVOT_STRETCH: f64 = 1.5;

/// Whether point p's step over the freed frames [a, b) is a pivot about point q: q holds one
/// contact through the step, and p's holds on both sides lie from q's hold within
/// `PIVOT_STRETCH` of the foot's seen length (the mean horizontal p–q distance over those
/// holds), so holding all three keeps the foot's shape. `points` are [p, q] per frame.
fn is_pivot(points: [&[Vector3<f64>]; 2], p_contact: &[bool], q_contact: &[bool], a: usize, b: usize) -> bool {
    let n = p_contact.len();
    // q's contact run through the step, and p's holds before and after it
    if !(a..b).all(|f| q_contact[f]) {
        return false;
    }
    let run_around = |contact: &[bool], from: usize, to: usize| {
        let (mut start, mut end) = (from, to);
        while start > 0 && contact[start - 1] {
            start -= 1;
        }
        while end < n && contact[end] {
            end += 1;
        }
        (start, end)
    };
    let (q_start, q_end) = run_around(q_contact, a, b);
    let (before, _) = run_around(p_contact, a, a);
    let (_, after) = run_around(p_contact, b, b);
    if before == a || after == b {
        return false;
    }
    let q_hold = hold_xy(points[1], q_start, q_end);
    let frames = (before..a).chain(b..after);
    let seen_length = frames.clone().map(|f| (points[0][f] - points[1][f]).xy().norm()).sum::<f64>() / frames.count() as f64;
    let fits = |l: f64| seen_length > 1e-3 && l <= PIVOT_STRETCH * seen_length && seen_length <= PIVOT_STRETCH * l;
    fits((hold_xy(points[0], before, a) - q_hold).norm()) && fits((hold_xy(points[0], b, after) - q_hold).norm())
}

/// The contact runs of `contact` as [start, end) frame ranges.
fn runs(contact: &[bool]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut f = 0;
    while f < contact.len() {
        if !contact[f] {
            f += 1;
            continue;
        }
        let start = f;
        while f < contact.len() && contact[f] {
            f += 1;
        }
        out.push((start, f));
    }
    out
}

/// How many times the points' RMS wander about their holds two holds must stand apart.
const STEP_SEPARATION: f64 = 3.0;

/// The holds beside a step are measured over this many step lengths on each side.
const STEP_WINDOW: usize = 2;

fn hold_xy(points: &[Vector3<f64>], a: usize, b: usize) -> nalgebra::Vector2<f64> {
    points[a..b].iter().map(|p| p.xy()).sum::<nalgebra::Vector2<f64>>() / (b - a) as f64
}

/// Frames a hold must last on each side of a step.
const MIN_HOLD_FRAMES: usize = 3;

/// Splits the contact run [a, b) at its steps, recursively. The piece [k₁, k₂) that best
/// separates the run's positions into two groups, the piece and the rest (largest
/// n_in·n_out/n·|μ_in − μ_out|², horizontal), is either a step (the piece reaches an end of
/// the run: two holds) or an excursion (a step out and back: the foot set down elsewhere for a
/// moment, a punch's lunge). Each of its crossings is a step when the holds on both sides of
/// it are at least `step_m` apart and the point crosses from a quarter to three quarters of
/// the way within `max_step_frames`; the crossing frames become free, and so does an
/// excursion's middle shorter than `MIN_HOLD_FRAMES`. A slow drift across the same distance is
/// the estimate's bias, not a step, and stays one contact.
fn split_steps(points: &[Vector3<f64>], contact: &mut [bool], a: usize, b: usize, step_m: f64, max_step_frames: usize) {
    if step_m <= 0.0 || b - a < 2 * MIN_HOLD_FRAMES + 1 {
        return;
    }
    let Some((k1, k2)) = best_piece(points, a, b, EXCURSION_STEPS * max_step_frames) else { return };
    if k1 == a || k2 == b {
        // a step between two holds
        let k = if k1 == a { k2 } else { k1 };
        let Some((first, end)) = step_at(points, a, k, b, step_m, max_step_frames) else { return };
        if first - a < MIN_HOLD_FRAMES || b - end < MIN_HOLD_FRAMES {
            return;
        }
        contact[first..end].iter_mut().for_each(|c| *c = false);
        split_steps(points, contact, a, first, step_m, max_step_frames);
        split_steps(points, contact, end, b, step_m, max_step_frames);
        return;
    }
    // an excursion: out at k₁ and back at k₂, each a step
    let (Some((first_out, end_out)), Some((first_back, end_back))) = (step_at(points, a, k1, k2, step_m, max_step_frames), step_at(points, k1, k2, b, step_m, max_step_frames)) else { return };
    if first_out - a < MIN_HOLD_FRAMES || b - end_back < MIN_HOLD_FRAMES {
        return;
    }
    if first_back < end_out + MIN_HOLD_FRAMES {
        // too short a stop out there to hold: the whole excursion is free
        contact[first_out..end_back].iter_mut().for_each(|c| *c = false);
    } else {
        contact[first_out..end_out].iter_mut().for_each(|c| *c = false);
        contact[first_back..end_back].iter_mut().for_each(|c| *c = false);
        split_steps(points, contact, end_out, first_back, step_m, max_step_frames);
    }
    split_steps(points, contact, a, first_out, step_m, max_step_frames);
    split_steps(points, contact, end_back, b, step_m, max_step_frames);
}

/// The longest excursion, in step lengths: out, a stop, back (a longer one is two steps, which
/// the recursion finds one at a time).
const EXCURSION_STEPS: usize = 3;

/// The piece [k₁, k₂) of the run [a, b) whose horizontal positions differ most from the rest's
/// (largest n_in·n_out/n·|μ_in − μ_out|², from prefix sums): a piece reaching an end of the run
/// must last `MIN_HOLD_FRAMES`, and so must each part of the rest; a piece inside the run lasts
/// at most `max_inside` frames.
fn best_piece(points: &[Vector3<f64>], a: usize, b: usize, max_inside: usize) -> Option<(usize, usize)> {
    let mut prefix = vec![nalgebra::Vector2::zeros(); b - a + 1];
    for f in a..b {
        prefix[f - a + 1] = prefix[f - a] + points[f].xy();
    }
    let (n, total) = ((b - a) as f64, prefix[b - a]);
    let (mut best, mut at) = (0.0, None);
    for k1 in a..b {
        // pieces inside the run up to `max_inside` long, and the one running to its end
        let near = (k1 + max_inside).min(b);
        for k2 in (k1 + 1..=near).chain((near < b).then_some(b)) {
            let (before, after) = (k1 - a, b - k2);
            let reaches_end = before == 0 || after == 0;
            if (before == 0 && after == 0) || (before > 0 && before < MIN_HOLD_FRAMES) || (after > 0 && after < MIN_HOLD_FRAMES) || (reaches_end && k2 - k1 < MIN_HOLD_FRAMES) {
                continue;
            }
            let inside = prefix[k2 - a] - prefix[k1 - a];
            let (n_in, n_out) = ((k2 - k1) as f64, n - (k2 - k1) as f64);
            let gain = n_in * n_out / n * (inside / n_in - (total - inside) / n_out).norm_squared();
            if gain > best {
                (best, at) = (gain, Some((k1, k2)));
            }
        }
    }
    at
}

/// Whether the run [a, b) steps at k: its holds [a, k) and [k, b) at least `step_m` apart, the
/// point crossing from a quarter to three quarters of the way within `max_step_frames`, and
/// the holds next to the crossing (over `STEP_WINDOW` step lengths on each side) at least
/// `STEP_SEPARATION` × the point's RMS wander about them apart. Returns the crossing frames.
fn step_at(points: &[Vector3<f64>], a: usize, k: usize, b: usize, step_m: f64, max_step_frames: usize) -> Option<(usize, usize)> {
    let xy = |f: usize| points[f].xy();
    let (mu1, mu2) = (hold_xy(points, a, k), hold_xy(points, k, b));
    let d = (mu2 - mu1).norm();
    if d < step_m {
        return None;
    }
    // the crossing: back from k while past a quarter of the way, on from k until three quarters
    let along = |f: usize| (xy(f) - mu1).dot(&(mu2 - mu1)) / (d * d);
    let (mut first, mut end) = (k, k);
    while first > a && along(first - 1) > 0.25 {
        first -= 1;
    }
    while end < b && along(end) < 0.75 {
        end += 1;
    }
    if end == first {
        end = first + 1;
    }
    if end - first > max_step_frames {
        return None;
    }
    // the holds next to the step (up to a step's own length on each side: a long run may hold
    // other steps) must stand clear of the point's wander about them
    let (a1, b2) = (first.saturating_sub(STEP_WINDOW * max_step_frames).max(a), (end + STEP_WINDOW * max_step_frames).min(b));
    let (h1, h2) = (hold_xy(points, a1, first), hold_xy(points, end, b2));
    let spread = (((a1..first).map(|f| (xy(f) - h1).norm_squared()).sum::<f64>() + (end..b2).map(|f| (xy(f) - h2).norm_squared()).sum::<f64>()) / (first - a1 + b2 - end) as f64).sqrt();
    ((h2 - h1).norm() >= STEP_SEPARATION * spread).then_some((first, end))
}

/// The likelihood above which a frame's evidence stops growing (its odds 49:1): a 4-nat switch
/// cost then still needs three firm frames to start a contact and break it again.
const FIRM_LIKELIHOOD: f64 = 0.98;

/// What a frame with contact likelihood w costs in contact over free (nats; < 0 favours
/// contact), 0 at the threshold t. Below t the log-ratio −ln(w/t); above it the log-odds
/// −ln[w/(1 − w) · (1 − t)/t]. The two sides differ because the estimate errs one way: its
/// errors make a planted foot look higher or faster (w low), rarely a swinging one low and
/// still, so a firm frame is strong evidence of contact (a sprint's 3–6-frame stance pays for
/// its two switches) and a doubtful one weak evidence against (a standing foot seen floating
/// for a few frames keeps its contact).
fn contact_cost(w: f64, threshold: f64) -> f64 {
    let t = threshold.clamp(1e-9, FIRM_LIKELIHOOD);
    if w < t {
        -(w.max(1e-300) / t).ln()
    } else {
        let w = w.min(FIRM_LIKELIHOOD);
        -(w / (1.0 - w) * (1.0 - t) / t).ln()
    }
}

/// How far heel and toe may still go to their holds past an ankle the leg cannot reach (m).
const MAX_FOOT_STRETCH_M: f64 = 0.05;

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

/// Per frame, how far a point moves: in a contact run to the run's mean position (its hold);
/// between runs, the offsets it had at the ends of the runs on either side, each faded out by a
/// smootherstep over L = min(gap, `spread_frames`) frames and summed (a short swing goes from
/// one hold's offset to the next; a long one follows the point as seen in its middle).
/// A frame whose `turned` target is set goes there instead of to its run's mean (a turning
/// contact, `turning_holds`).
fn offsets(points: &[Vector3<f64>], contact: &[bool], spread_frames: usize, turned: &[Option<Vector3<f64>>]) -> Vec<Vector3<f64>> {
    let n = points.len();
    let runs = runs(contact);
    let mut out = vec![Vector3::zeros(); n];
    // (offset at the run's first frame, at its last)
    let mut ends = Vec::with_capacity(runs.len());
    for &(a, b) in &runs {
        let hold = points[a..b].iter().sum::<Vector3<f64>>() / (b - a) as f64;
        for k in a..b {
            out[k] = turned.get(k).copied().flatten().unwrap_or(hold) - points[k];
        }
        ends.push((out[a], out[b - 1]));
    }
    let fade = |distance: usize, l: usize| 1.0 - smootherstep(distance as f64 / (l + 1) as f64);
    for (i, &(a, b)) in runs.iter().enumerate() {
        // the free frames after this run, up to the next one (or the clip's end)
        let next = runs.get(i + 1).map(|r| r.0).unwrap_or(n);
        let l = (next - b).min(spread_frames);
        for k in b..next {
            out[k] += ends[i].1 * fade(k + 1 - b, l);
        }
        // the free frames before this run, back to the previous one (or the clip's start)
        let prev = if i == 0 { 0 } else { runs[i - 1].1 };
        let l = (a - prev).min(spread_frames);
        for k in prev..a {
            out[k] += ends[i].0 * fade(a - k, l);
        }
    }
    out
}

/// The pelvis heading per frame (rad, unwrapped over the clip): the yaw of the right → left hip
/// line less 90°. None without both hips.
fn pelvis_headings(motion: &HumanMotion) -> Option<Vec<f64>> {
    let (l, r) = (joint(motion, BodyJoint::LeftHip)?, joint(motion, BodyJoint::RightHip)?);
    let yaws: Vec<f64> = (0..motion.n_frames)
        .map(|f| {
            let d = (motion.position(f, l) - motion.position(f, r)).xy();
            d.y.atan2(d.x) - std::f64::consts::FRAC_PI_2
        })
        .collect();
    Some(unwrapped(&yaws))
}

/// A contact that turns on the floor: per frame, where heel, toe and ankle go (None: the run
/// holds its mean), and whether the foot's held heading moves there.
struct TurningHolds {
    targets: [Vec<Option<Vector3<f64>>>; 3],
    turning: Vec<bool>,
}

/// The turns of each run of `down` (heel or toe down) and the foot's places through them: the
/// seen heel → toe heading (`seen_heading`) stepped where it turns with the body
/// (`stepped_heading`), the foot turned with it about its least-moving point (`place_turning`).
/// A run without such a step holds its mean, as before. A spin on one foot held at one heading
/// left the robot's hip yaw wound at its limit and its pelvis 61° off the human's (the
/// reconstructed spinning kick turned its support foot 740° over one 305-frame contact).
fn turning_holds(points: [&[Vector3<f64>]; 3], down: &[bool], pelvis_heading: Option<&[f64]>, turn_rad: f64, max_step_frames: usize) -> TurningHolds {
    let n = down.len();
    let mut out = TurningHolds { targets: [vec![None; n], vec![None; n], vec![None; n]], turning: vec![false; n] };
    let Some(pelvis) = pelvis_heading.filter(|_| turn_rad > 0.0) else { return out };
    for (a, b) in runs(down) {
        let seen = seen_heading(points[0], points[1], a, b);
        let Some(heading) = stepped_heading(&seen, &pelvis[a..b], turn_rad, max_step_frames) else { continue };
        place_turning(points, a, b, &heading, &mut out.targets);
        for f in a + 1..b {
            out.turning[f] = (heading[f - a] - heading[f - a - 1]).abs() > 1e-3;
        }
    }
    out
}

/// The seen heel → toe heading over frames [a, b) (rad, unwrapped); a frame whose heel and toe
/// stand (almost) on one vertical keeps the last heading.
fn seen_heading(heels: &[Vector3<f64>], toes: &[Vector3<f64>], a: usize, b: usize) -> Vec<f64> {
    let mut last = 0.0;
    let raw: Vec<f64> = (a..b)
        .map(|f| {
            let d = (toes[f] - heels[f]).xy();
            if d.norm() > 0.01 {
                last = d.y.atan2(d.x);
            }
            last
        })
        .collect();
    unwrapped(&raw)
}

/// The heading a turning contact holds (rad, per frame of the run), or None when it does not
/// turn. The seen heading (smoothed over σ = 1 frame) is searched for quick steps of at least
/// `turn_rad` (`local_steps`, within `max_step_frames`). A step is kept only where the pelvis
/// turns the same way by at least half as much over it (± half a step's time): a foot
/// swivelling under a still body is the estimate's noise. A fast spin's seen turn is ambiguous
/// by whole turns (a 7 cm foot read 300° as −59°), so each step takes the whole-turn branch
/// nearest the pelvis's turn and the headings after it move with it. Between the steps the foot
/// holds each stretch's median heading (its ends still hold the ramps into and out of the
/// steps), cut over at each crossing's middle and eased over σ = 2 frames; a slow drift of the
/// seen heading is the estimate's bias, and the foot keeps one heading through it.
fn stepped_heading(seen: &[f64], pelvis: &[f64], turn_rad: f64, max_step_frames: usize) -> Option<Vec<f64>> {
    let len = seen.len();
    let mut smooth = gaussian_smoothed(seen, 1.0);
    let as_points: Vec<Vector3<f64>> = smooth.iter().map(|y| Vector3::new(*y, 0.0, 0.0)).collect();
    // (cut, the step's first and end frames)
    let mut cuts = vec![(0, 0, 0)];
    for (first, end) in local_steps(&as_points, 0, len, turn_rad, max_step_frames) {
        let measured = smooth[end.min(len - 1)] - smooth[first.saturating_sub(1)];
        let body = pelvis[(end + max_step_frames / 2).min(len - 1)] - pelvis[first.saturating_sub(max_step_frames / 2)];
        let whole = ((body - measured) / std::f64::consts::TAU).round() * std::f64::consts::TAU;
        let foot = measured + whole;
        if body * foot.signum() < 0.5 * foot.abs() {
            continue;
        }
        let cut = (first + end) / 2;
        smooth[cut..].iter_mut().for_each(|y| *y += whole);
        cuts.push((cut, first, end));
    }
    if cuts.len() == 1 {
        return None;
    }
    cuts.push((len, len, len));
    let mut stepped = vec![0.0; len];
    for w in cuts.windows(2) {
        let ((from, _, settled), (to, moving, _)) = (w[0], w[1]);
        let held = crate::body::median(&mut smooth[settled..moving.max(settled + 1)].to_vec()).unwrap_or(0.0);
        stepped[from..to].iter_mut().for_each(|y| *y = held);
    }
    Some(gaussian_smoothed(&stepped, 2.0))
}

/// Heel, toe and ankle of the run [a, b) turned with `heading` about the foot's least-moving
/// point m (the point h + λ(t − h) of least spread over the run, λ in [0, 1], held at its
/// mean), each at its mean place in the foot's own frame (heights at their means).
fn place_turning(points: [&[Vector3<f64>]; 3], a: usize, b: usize, heading: &[f64], targets: &mut [Vec<Option<Vector3<f64>>>; 3]) {
    let [heels, toes, _] = points;
    let m = (b - a) as f64;
    let mean = |v: &mut dyn Iterator<Item = nalgebra::Vector2<f64>>| v.fold(nalgebra::Vector2::zeros(), |s, x| s + x) / m;
    // the least-moving point of the heel → toe line: λ minimising the spread of h + λ·d
    let (h_mean, d_mean) = (mean(&mut (a..b).map(|f| heels[f].xy())), mean(&mut (a..b).map(|f| (toes[f] - heels[f]).xy())));
    let (mut cov, mut var) = (0.0, 0.0);
    for f in a..b {
        let (h, d) = (heels[f].xy() - h_mean, (toes[f] - heels[f]).xy() - d_mean);
        cov += h.dot(&d);
        var += d.dot(&d);
    }
    let lambda = if var > 1e-12 { (-cov / var).clamp(0.0, 1.0) } else { 0.5 };
    let pivot = |f: usize| heels[f].xy() + lambda * (toes[f] - heels[f]).xy();
    let centre = mean(&mut (a..b).map(pivot));
    // each point's mean place about the pivot in the frame of the seen, unsmoothed heading
    let seen_heading = |f: usize| {
        let d = (toes[f] - heels[f]).xy();
        if d.norm() > 0.01 { d.y.atan2(d.x) } else { heading[f - a] }
    };
    for (track, out) in points.into_iter().zip(targets.iter_mut()) {
        let local = mean(&mut (a..b).map(|f| nalgebra::Rotation2::new(-seen_heading(f)) * (track[f].xy() - pivot(f))));
        let z = (a..b).map(|f| track[f].z).sum::<f64>() / m;
        for f in a..b {
            let at = centre + nalgebra::Rotation2::new(heading[f - a]) * local;
            out[f] = Some(Vector3::new(at.x, at.y, z));
        }
    }
}

/// The steps of the run [a, b) found locally, for a run that may step many times (a spin on
/// one foot, three in a row): at each frame k whose means over the `w` frames before and after
/// differ by at least `step_m`, and by the most within ±w, `step_at` judges the window [k − w,
/// k + w) alone (its quickness and wander tests). Returns each step's crossing frames.
fn local_steps(points: &[Vector3<f64>], a: usize, b: usize, step_m: f64, w: usize) -> Vec<(usize, usize)> {
    let w = w.max(MIN_HOLD_FRAMES);
    if b - a < 2 * MIN_HOLD_FRAMES + 1 {
        return Vec::new();
    }
    let change = |k: usize| (hold_xy(points, k.saturating_sub(w).max(a), k) - hold_xy(points, k, (k + w).min(b))).norm();
    let changes: Vec<f64> = (a..b).map(|k| if k - a >= MIN_HOLD_FRAMES && b - k >= MIN_HOLD_FRAMES { change(k) } else { 0.0 }).collect();
    let mut out: Vec<(usize, usize)> = Vec::new();
    for k in a..b {
        let c = changes[k - a];
        let (lo, hi) = (k.saturating_sub(w).max(a), (k + w + 1).min(b));
        // the largest change within ±w (the first of equals)
        if c < step_m || (lo..hi).any(|j| changes[j - a] > c || (changes[j - a] == c && j < k)) {
            continue;
        }
        let (wa, wb) = (k.saturating_sub(w).max(a), (k + w).min(b));
        if let Some(step) = step_at(points, wa, k, wb, step_m, w)
            && out.last().is_none_or(|l| l.1 <= step.0)
        {
            out.push(step);
        }
    }
    out
}

/// Locks every foot's contacts in place (world frame, ground at z = 0).
pub fn lock_feet(motion: &mut HumanMotion, cfg: &FootLockSettings) -> FootLockFigures {
    let n = motion.n_frames;
    let nj = motion.n_joints();
    let mut figures = FootLockFigures { turning: vec![[false; 2]; n], ..FootLockFigures::default() };
    let mut moved = vec![false; n];
    let pelvis_heading = pelvis_headings(motion);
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
        let spread = (cfg.spread_s * motion.fps).round().max(0.0) as usize;
        let ankles: Vec<Vector3<f64>> = (0..n).map(|f| motion.position(f, leg.ankle)).collect();
        let seen = [seen_contacts(&heels, &sole_z, motion.fps, cfg), seen_contacts(&toes, &sole_z, motion.fps, cfg)];
        let split = [split_contacts(&heels, &seen[0], motion.fps, cfg), split_contacts(&toes, &seen[1], motion.fps, cfg)];
        let [heel_down, toe_down] = agreed_steps([&seen[0], &seen[1]], [&split[0], &split[1]], [&heels, &toes]);
        // the ankle holds while the foot is flat (heel and toe down): a planted foot keeps its
        // shape; on a toe-off it follows its seen path about the held toe
        let flat: Vec<bool> = heel_down.iter().zip(&toe_down).map(|(h, t)| *h && *t).collect();
        // (over the frames either point is down: a spin on the ball of the foot lifts the heel,
        // or moves it too fast to read as down)
        let down: Vec<bool> = heel_down.iter().zip(&toe_down).map(|(h, t)| *h || *t).collect();
        let TurningHolds { targets: turned, turning } = turning_holds([&heels, &toes, &ankles], &down, pelvis_heading.as_deref(), cfg.turn_rad, (cfg.step_s * motion.fps).round() as usize);
        for (figure, t) in figures.turning.iter_mut().zip(turning) {
            figure[side] = t;
        }
        let d = [offsets(&heels, &heel_down, spread, &turned[0]), offsets(&toes, &toe_down, spread, &turned[1]), offsets(&ankles, &flat, spread, &turned[2])];
        let heel_joint = match leg.heel {
            JointSource::Joint(h) => Some(h),
            JointSource::HeelBelowAnkle { .. } => None, // derived from the ankle: moved with it
        };
        for k in 0..n {
            if d.iter().all(|d| d[k].norm() < 1e-9) {
                continue;
            }
            let base = k * nj;
            let (hip, knee, ankle) = (motion.positions[base + leg.hip], motion.positions[base + leg.knee], motion.positions[base + leg.ankle]);
            let wanted = ankle + d[2][k];
            // the knee re-placed for the moved ankle; an out-of-reach ankle stops short, and
            // the foot with it
            let (knee_new, ankle_new) = two_bone(hip, knee, ankle, wanted);
            let short = ankle_new - wanted;
            motion.positions[base + leg.knee] = knee_new;
            for &j in &leg.foot {
                motion.positions[base + j] += ankle_new - ankle;
            }
            // heel and toe go to their own targets, at most `MAX_FOOT_STRETCH_M` past where an
            // ankle that fell short leaves them
            let stretch = short * (1.0 - MAX_FOOT_STRETCH_M / short.norm().max(1e-12)).max(0.0);
            for (point, j, seen) in [(0, heel_joint, heels[k]), (1, Some(leg.toe), toes[k])] {
                if let Some(j) = j.filter(|j| leg.leaves.contains(j)) {
                    motion.positions[base + j] = seen + d[point][k] + stretch;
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
    use crate::body::wrap_pi;

    /// One point's contacts, split at its steps.
    fn contact_frames(points: &[Vector3<f64>], sole_z: &[f64], fps: f64, cfg: &FootLockSettings) -> Vec<bool> {
        split_contacts(points, &seen_contacts(points, sole_z, fps, cfg), fps, cfg)
    }

    const SETTINGS: FootLockSettings = FootLockSettings { sigma_h_m: 0.05, sigma_v_m_per_s: 1.0, threshold: 0.5, switch_cost: 4.0, spread_s: 0.25, step_m: 0.1, step_s: 0.5, turn_rad: 0.5 };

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
    fn firm_evidence_starts_a_short_contact_and_doubtful_evidence_does_not_break_a_long_one() {
        let t = 0.5;
        // a 4-frame stance seen firmly (w 0.97: ln 32.3 = 3.48 nats a frame, 13.9 > the two
        // switches' 8) amid a swing (w 0.01)
        let mut w = vec![0.01; 12];
        for x in &mut w[4..8] {
            *x = 0.97;
        }
        let path = segment(&w.iter().map(|&w| contact_cost(w, t)).collect::<Vec<_>>(), 0.0, 4.0);
        assert_eq!(path, (0..12).map(|f| (4..8).contains(&f)).collect::<Vec<_>>());
        // the same stance under a constant free cost −ln t: at most ln 2 a frame (2.8 < 8), no contact
        let old: Vec<f64> = w.iter().map(|&w| -(w / t).ln()).collect();
        assert!(segment(&old, 0.0, 4.0).iter().all(|c| !*c));
        // a standing foot seen floating for 5 frames (w 0.2: ln 2.5 = 0.92 a frame, 4.6 < 8)
        let mut w = vec![0.9; 20];
        for x in &mut w[8..13] {
            *x = 0.2;
        }
        let path = segment(&w.iter().map(|&w| contact_cost(w, t)).collect::<Vec<_>>(), 0.0, 4.0);
        assert!(path.iter().all(|c| *c), "{path:?}");
        // the cost is continuous at the threshold and grows no further past the firm likelihood
        assert!(contact_cost(t - 1e-12, t).abs() < 1e-9 && contact_cost(t + 1e-12, t).abs() < 1e-9);
        assert_eq!(contact_cost(0.99, t), contact_cost(FIRM_LIKELIHOOD, t));
    }

    /// A point on the floor at x(f), with a ±`wobble` m zig-zag along y (an estimate's jitter).
    fn floor_path(x: impl Fn(usize) -> f64, n: usize, wobble: f64) -> Vec<Vector3<f64>> {
        (0..n).map(|f| Vector3::new(x(f), if f % 2 == 0 { wobble } else { -wobble }, 0.0)).collect()
    }

    #[test]
    fn a_quick_shuffle_step_that_barely_lifts_the_foot_splits_its_contact_in_two() {
        // 30 frames still, 25 cm in 4 frames along the floor (1.9 m/s), 30 frames still: the
        // speed alone (w ≈ 0.17) costs ≈ 1.1 nats a frame, too little to pay two switches
        let x = |f: usize| 0.25 * ((f as f64 - 29.0) / 5.0).clamp(0.0, 1.0);
        let points = floor_path(x, 64, 0.01);
        let contact = contact_frames(&points, &[0.0; 64], 30.0, &SETTINGS);
        let without = contact_frames(&points, &[0.0; 64], 30.0, &FootLockSettings { step_m: 0.0, ..SETTINGS });
        assert!(without.iter().all(|c| *c), "the step was already seen by its speed: {without:?}");
        assert_eq!(runs(&contact).len(), 2, "{contact:?}");
        // the free frames are the crossing, and both holds keep their still frames
        let free: Vec<usize> = (0..64).filter(|f| !contact[*f]).collect();
        assert!(free.iter().all(|f| (30..34).contains(f)), "free frames {free:?}");
        assert!(contact[..30].iter().all(|c| *c) && contact[34..].iter().all(|c| *c));
    }

    #[test]
    fn a_quick_step_out_and_back_holds_the_foot_out_there_and_at_home() {
        // 30 frames home, 25 cm out in 4 frames, `stop` frames there, back in 4, 30 frames home
        let path = |stop: usize| {
            let x = move |f: usize| {
                let out = ((f as f64 - 29.0) / 5.0).clamp(0.0, 1.0);
                let back = ((f as f64 - (33 + stop) as f64) / 5.0).clamp(0.0, 1.0);
                0.25 * (out - back)
            };
            floor_path(x, 68 + stop, 0.01)
        };
        let (points, n) = (path(6), 74);
        let contact = contact_frames(&points, &vec![0.0; n], 30.0, &SETTINGS);
        let without = contact_frames(&points, &vec![0.0; n], 30.0, &FootLockSettings { step_m: 0.0, ..SETTINGS });
        assert!(without.iter().all(|c| *c), "the steps were already seen by their speed: {without:?}");
        let r = runs(&contact);
        assert_eq!(r.len(), 3, "home, out there, home: {contact:?}");
        // each hold keeps its still frames (home to 29 and from 44, out there 34..40), and the
        // free frames are the crossings
        assert!(r[0].1 >= 30 && r[1].0 <= 34 && r[1].1 >= 40 && r[2].0 <= 44, "{r:?}");
        assert!(r[0].1 < r[1].0 && r[1].1 < r[2].0, "{r:?}");
        assert!((hold_xy(&points, r[1].0, r[1].1).x - 0.25).abs() < 0.02);
        // out and straight back (25 cm in 2 frames each way, no stop): the excursion is free,
        // home is held on both sides
        let points = floor_path(|f| 0.25 * (1.0 - (f as f64 - 31.0).abs() / 2.0).max(0.0), 64, 0.01);
        let contact = contact_frames(&points, &[0.0; 64], 30.0, &SETTINGS);
        assert!(contact_frames(&points, &[0.0; 64], 30.0, &FootLockSettings { step_m: 0.0, ..SETTINGS }).iter().all(|c| *c), "seen by its speed");
        let r = runs(&contact);
        assert_eq!(r.len(), 2, "{contact:?}");
        assert!(r[0].1 >= 29 && r[1].0 <= 34 && (29..34).all(|f| f < r[0].1 || f >= r[1].0 || !contact[f]), "{r:?}");
    }

    #[test]
    fn a_step_stands_only_where_heel_and_toe_both_step() {
        let b = |s: &str| s.chars().map(|c| c == '1').collect::<Vec<bool>>();
        // the heel's run split at frames 6-7, the toe's (down a frame later, up a frame
        // earlier) at 7-8: one step of the whole foot, over both stretches
        let (heel_seen, heel_split) = (b("111111111111111"), b("111111001111111"));
        let (toe_seen, toe_split) = (b("011111111111110"), b("011111100111110"));
        // the heel 5 cm behind the toe, stepping 20 cm straight back (the foot would stretch
        // to 25 cm: no pivot)
        let toes = vec![Vector3::new(0.0, 0.0, 0.0); 15];
        let heels: Vec<Vector3<f64>> = (0..15).map(|f| Vector3::new(if f < 7 { -0.05 } else { -0.25 }, 0.0, 0.0)).collect();
        let [heel, toe] = agreed_steps([&heel_seen, &toe_seen], [&heel_split, &toe_split], [&heels, &toes]);
        assert_eq!(heel, b("111111000111111"));
        assert_eq!(toe, b("011111000111110"), "the toe's own lift-off and touchdown stay");
        // the toe not split: the heel's split alone is undone, and both stay held
        let [heel, toe] = agreed_steps([&heel_seen, &toe_seen], [&heel_split, &toe_seen], [&heels, &toes]);
        assert_eq!(heel, heel_seen);
        assert_eq!(toe, toe_seen);
    }

    /// A foot planted for 60 frames, turning by `turn(f)` about its toe (heel 8 cm behind, the
    /// ankle above the heel): heels, toes, ankles.
    fn turning_foot(turn: impl Fn(usize) -> f64) -> [Vec<Vector3<f64>>; 3] {
        let at = |f: usize, back: f64, up: f64| Vector3::new(0.3 - back * turn(f).cos(), 0.2 - back * turn(f).sin(), up);
        [(0..60).map(|f| at(f, 0.08, 0.0)).collect(), (0..60).map(|f| at(f, 0.0, 0.0)).collect(), (0..60).map(|f| at(f, 0.07, 0.08)).collect()]
    }

    #[test]
    fn a_foot_spinning_with_the_body_turns_with_it_and_a_drifting_or_lone_swivel_is_held() {
        let spin = |f: usize| std::f64::consts::PI * ((f as f64 - 28.0) / 4.0).clamp(0.0, 1.0);
        let [heels, toes, ankles] = turning_foot(spin);
        let flat = vec![true; 60];
        let pelvis: Vec<f64> = (0..60).map(|f| 0.1 + 1.1 * spin(f)).collect();
        let [heel, toe, ankle] = turning_holds([&heels, &toes, &ankles], &flat, Some(&pelvis), 1.0, 15).targets;
        let heading = |f: usize| {
            let d = (toe[f].unwrap() - heel[f].unwrap()).xy();
            d.y.atan2(d.x)
        };
        // held at each side's heading, turned through the spin, the toe it turns about in place
        assert!(heading(5).abs() < 0.05 && wrap_pi(heading(55) - std::f64::consts::PI).abs() < 0.05, "{} → {}", heading(5), heading(55));
        assert!((0..60).all(|f| (toe[f].unwrap() - toes[f]).xy().norm() < 0.01), "the toe moved");
        // the ankle 7 cm behind the toe in the turned foot, at its own height
        assert!((0..60).all(|f| {
            let (t, h) = (toe[f].unwrap(), heel[f].unwrap());
            (ankle[f].unwrap().xy() - (t.xy() - 0.07 * (t - h).xy().normalize())).norm() < 0.005 && (ankle[f].unwrap().z - 0.08).abs() < 1e-9
        }), "the ankle left its place in the foot");
        // never more than 60° in a frame: a plan following it can tell its direction
        assert!((1..60).all(|f| wrap_pi(heading(f) - heading(f - 1)).abs() < 1.05));
        // the same swivel under a still body is the estimate's noise: held
        let still = vec![0.1; 60];
        assert!(turning_holds([&heels, &toes, &ankles], &flat, Some(&still), 1.0, 15).targets[0].iter().all(|t| t.is_none()));
        // a slow 60° drift with the body over the whole contact is not a turn: held
        let [heels, toes, ankles] = turning_foot(|f| 1.05 * f as f64 / 59.0);
        let drifting: Vec<f64> = (0..60).map(|f| 1.05 * f as f64 / 59.0).collect();
        assert!(turning_holds([&heels, &toes, &ankles], &flat, Some(&drifting), 1.0, 15).targets[0].iter().all(|t| t.is_none()));
    }

    #[test]
    fn a_body_spinning_on_one_foot_turns_that_foot_and_marks_its_turn() {
        // a standing body turned half round about its left toe over frames 24–40 (its heel,
        // 20 cm back, at 1.2 m/s)
        let (skeleton, canonical) = BodyJoint::skeleton();
        let spin = |f: usize| std::f64::consts::PI * ((f as f64 - 24.0) / 16.0).clamp(0.0, 1.0);
        let mut pose = crate::body::test_pose(0.0, 0.0);
        // standing on the left foot, the right one held 15 cm up
        for j in [BodyJoint::RightAnkle, BodyJoint::RightHeel, BodyJoint::RightToe] {
            pose[j.index()].z += 0.15;
        }
        let toe = pose[BodyJoint::LeftToe.index()];
        let mut positions = Vec::new();
        for f in 0..60 {
            let r = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), spin(f));
            positions.extend(pose.iter().map(|p| toe + r * (p - toe)));
        }
        let mut m = HumanMotion { skeleton, fps: 30.0, n_frames: 60, positions, rotations: None, canonical, kind: "test".into() };
        let figures = lock_feet(&mut m, &SETTINGS);
        let turning: Vec<usize> = (0..60).filter(|&f| figures.turning[f][0]).collect();
        assert!(!turning.is_empty() && turning.iter().all(|f| (20..44).contains(f)), "left turning frames {turning:?}");
        assert!((0..60).all(|f| !figures.turning[f][1]), "the right foot swung round in the air");
        let at = |f: usize, j: BodyJoint| m.canonical_position(f, j).unwrap();
        let heading = |f: usize| (at(f, BodyJoint::LeftToe) - at(f, BodyJoint::LeftHeel)).xy();
        assert!(heading(5).angle(&Vector3::x().xy()) < 0.05 && heading(55).angle(&(-Vector3::x().xy())) < 0.05, "{} → {}", heading(5), heading(55));
        assert!((0..60).all(|f| (at(f, BodyJoint::LeftToe) - toe).xy().norm() < 0.01), "the toe it turns about stays");
    }

    #[test]
    fn a_heel_circling_the_planted_toe_is_a_pivot_and_keeps_its_step() {
        let b = |s: &str| s.chars().map(|c| c == '1').collect::<Vec<bool>>();
        let (heel_seen, heel_split, toe_seen) = (b("111111111111111"), b("111111001111111"), b("111111111111111"));
        // the toe planted at the origin, the heel 20 cm behind it swinging 90° round it
        let toes = vec![Vector3::new(0.0, 0.0, 0.0); 15];
        let turn = |f: usize| std::f64::consts::FRAC_PI_2 * ((f as f64 - 5.5) / 2.0).clamp(0.0, 1.0);
        let heels: Vec<Vector3<f64>> = (0..15).map(|f| Vector3::new(-0.2 * turn(f).cos(), -0.2 * turn(f).sin(), 0.0)).collect();
        let [heel, toe] = agreed_steps([&heel_seen, &toe_seen], [&heel_split, &toe_seen], [&heels, &toes]);
        assert_eq!(heel, heel_split, "the heel keeps its two holds");
        assert_eq!(toe, toe_seen, "the toe stays held");
        // the same heel path 8 cm from the toe's hold at the end (the foot shrunk to 2/5): no pivot
        let heels: Vec<Vector3<f64>> = heels.iter().enumerate().map(|(f, h)| if f >= 8 { h * 0.4 } else { *h }).collect();
        let [heel, _] = agreed_steps([&heel_seen, &toe_seen], [&heel_split, &toe_seen], [&heels, &toes]);
        assert_eq!(heel, heel_seen);
    }

    #[test]
    fn a_slow_drift_of_the_same_length_stays_one_contact() {
        // the same 25 cm over 2 s: an estimate's bias drifting, not a step
        let points = floor_path(|f| 0.25 * f as f64 / 63.0, 64, 0.01);
        let contact = contact_frames(&points, &[0.0; 64], 30.0, &SETTINGS);
        assert!(contact.iter().all(|c| *c), "{contact:?}");
        // and a quick 6 cm shift is wander, below the step's 10 cm
        let points = floor_path(|f| 0.06 * ((f as f64 - 29.0) / 5.0).clamp(0.0, 1.0), 64, 0.01);
        assert!(contact_frames(&points, &[0.0; 64], 30.0, &SETTINGS).iter().all(|c| *c));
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
    fn a_hold_offset_fades_over_the_gap_instead_of_snapping_back() {
        // a point seen drifting 1 cm/frame along x; in contact on frames 0–9 and 30–39
        let points: Vec<Vector3<f64>> = (0..40).map(|f| Vector3::new(0.01 * f as f64, 0.0, 0.0)).collect();
        let contact: Vec<bool> = (0..40).map(|f| f < 10 || f >= 30).collect();
        let d = offsets(&points, &contact, 6, &[]);
        // held: the runs' means (x = 0.045 and 0.345)
        for f in (0..10).chain(30..40) {
            let hold = if f < 10 { 0.045 } else { 0.345 };
            assert!((points[f].x + d[f].x - hold).abs() < 1e-12, "frame {f}");
        }
        // the gap's middle (more than 6 frames from either run) follows the point as seen
        for f in 16..24 {
            assert!(d[f].norm() < 1e-12, "frame {f}: {}", d[f]);
        }
        // no snap: the offset changes by at most its size × the smootherstep's slope 15/8 over
        // L + 1 = 7 frames (here |offset| ≤ 4.5 cm), where a snap would change it by all of it
        let bound = 0.045 * 15.0 / 8.0 / 7.0 + 1e-12;
        for f in 1..40 {
            assert!((d[f] - d[f - 1]).norm() <= bound, "frame {f}: offset step {:.4} m", (d[f] - d[f - 1]).norm());
        }
    }

    #[test]
    fn a_flat_planted_foot_keeps_its_ankle_where_the_seen_ankle_drifts() {
        // heel and toe still, the ankle seen drifting 5 mm/frame forward (a shank seen short
        // as the knee moves carries it, FACTS §7): the planted foot keeps one shape
        let mut m = walker(20, 0.0);
        let nj = m.n_joints();
        for f in 0..20 {
            m.positions[f * nj + BodyJoint::LeftAnkle.index()].x += 0.005 * f as f64;
        }
        let before = m.clone();
        lock_feet(&mut m, &SETTINGS);
        let at = |m: &HumanMotion, f, j| m.canonical_position(f, j).unwrap();
        for f in 1..20 {
            for j in [BodyJoint::LeftAnkle, BodyJoint::LeftHeel, BodyJoint::LeftToe] {
                assert!((at(&m, f, j) - at(&m, f - 1, j)).norm() < 1e-9, "frame {f}: {j:?} moved");
            }
            // thigh and shank keep their lengths
            for (a, b) in [(BodyJoint::LeftHip, BodyJoint::LeftKnee), (BodyJoint::LeftKnee, BodyJoint::LeftAnkle)] {
                assert!((len(&m, f, a, b) - len(&before, f, a, b)).abs() < 1e-9, "{a:?}–{b:?} changed length");
            }
        }
        // held at the run's mean: the middle of the drift
        assert!((at(&m, 0, BodyJoint::LeftAnkle).x - at(&before, 0, BodyJoint::LeftAnkle).x - 0.005 * 9.5).abs() < 1e-9);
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
