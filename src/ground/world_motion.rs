//! The world-coordinate stage: tracked camera-frame observations → one world-frame (Z up)
//! `HumanMotion` per person, all on one ground plane. Phases: track segments (short gaps
//! filled), the shared ground plane and each person's depth made consistent with standing on
//! it, the world frame, bone locking, the contact-aware root optimisation.
//! Not yet here: the rig-space sliding-window smoother (issue 18's `src/smooth/`).

use nalgebra::{Isometry3, Point3, Vector3};

use super::{FootPoints, GroundError, GroundPlane, GroundWeights, PlaneFit, RootProblem, fit_ground_plane, optimise_root};
use crate::body::{BodyJoint, HumanMotion, lock_bones};
use crate::config::{GroundSection, SmoothSection};
use crate::perceive::Observations;

/// One person in the world.
#[derive(Debug, Clone)]
pub struct WorldPerson {
    pub track_id: usize,
    /// The video frame of the motion's first frame.
    pub first_frame: usize,
    pub motion: HumanMotion,
    /// Per frame, the soft contact probability of the left and right foot.
    pub contact: Vec<[f64; 2]>,
    /// How far the person was moved along its viewing ray to stand on the ground (fraction of
    /// its distance; + = further away).
    pub depth_shift: f64,
    /// Frames filled by interpolation, and the track's frames outside the kept part.
    pub interpolated_frames: usize,
    pub dropped_frames: usize,
    /// The root optimisation's largest offset (m).
    pub root_offset_max_m: f64,
    /// The noise the smoother read on this person's bone directions (`smooth::direction_noise`)
    /// and the latent weight it set from it; None where smoothing is off (or, for the noise,
    /// under 5 frames).
    pub smoothing_noise: Option<f64>,
    pub smoothing_latent_weight: Option<f64>,
    /// The angle of the person's mean balance axis (mid-ankle → trunk centroid) from the
    /// ground's normal (degrees): people stand over their feet on average, so a large one says
    /// the ground's tilt or the pose estimate's lean toward the camera is off.
    pub mean_lean_deg: f64,
}

#[derive(Debug, Clone)]
pub struct WorldMotions {
    pub plane: GroundPlane,
    pub world_from_camera: Isometry3<f64>,
    pub people: Vec<WorldPerson>,
}

/// A track's kept run of frames: canonical joints in the camera frame.
struct Segment {
    track_id: usize,
    first_frame: usize,
    joints: Vec<Vec<Vector3<f64>>>,
    interpolated: usize,
    dropped: usize,
}

const FEET: [[BodyJoint; 2]; 2] = [[BodyJoint::LeftHeel, BodyJoint::LeftToe], [BodyJoint::RightHeel, BodyJoint::RightToe]];

/// Runs the stage; `source_name` names the input in errors.
pub fn run(obs: &Observations, cfg: &GroundSection, smooth: &SmoothSection, source_name: &str) -> Result<WorldMotions, GroundError> {
    check_finite(obs, source_name)?;
    let mut segments = track_segments(obs, cfg);
    if segments.is_empty() {
        let longest = track_lengths(obs).into_iter().max().unwrap_or(0);
        return Err(GroundError::NoUsableTrack { source_name: source_name.into(), min_frames: cfg.min_track_frames, longest });
    }
    let (plane, shifts) = shared_ground(&mut segments, cfg, source_name)?;
    let longest = segments.iter().max_by_key(|s| s.joints.len()).expect("non-empty");
    let world_from_camera = plane.world_from_camera(&longest.joints[0][BodyJoint::Pelvis.index()]);
    let camera_in_world = world_from_camera * Point3::origin();
    let weights = weights(cfg, 1.0 / obs.fps);
    let mut people = Vec::with_capacity(segments.len());
    for (seg, shift) in segments.into_iter().zip(shifts) {
        let motion = world_motion(&seg, &world_from_camera, obs)?;
        let motion = if cfg.lock_bones { lock_bones(&motion)?.0 } else { motion };
        let (mut motion, smoothing_noise, smoothing_latent_weight) = if cfg.smooth {
            let out = crate::smooth::run(&motion, smooth).map_err(|e| GroundError::Track { source_name: source_name.into(), track: seg.track_id, frame: seg.first_frame, reason: format!("smoothing: {e}") })?;
            (out.motion, out.direction_noise, Some(out.latent_weight))
        } else {
            (motion, None, None)
        };
        let super::RootSolution { offsets, mut contact } =
            ground_root(&motion, &camera_in_world.coords, &weights, cfg.optimise_root).ok_or_else(|| GroundError::Solve { source_name: source_name.into(), reason: format!("track {}", seg.track_id) })?;
        let n = motion.n_joints();
        for (f, d) in offsets.iter().enumerate() {
            for p in &mut motion.positions[f * n..(f + 1) * n] {
                *p += d;
            }
        }
        if cfg.foot_lock {
            let settings = super::FootLockSettings { sigma_h_m: cfg.foot_lock_sigma_m, sigma_v_m_per_s: cfg.contact_speed_sigma_m_per_s, threshold: cfg.foot_lock_threshold, switch_cost: cfg.foot_lock_switch_cost, spread_s: cfg.foot_lock_spread_s, step_m: cfg.foot_lock_step_m, step_s: cfg.foot_lock_step_s, turn_rad: cfg.foot_lock_turn_rad };
            // a foot turning on the floor leaves its contact for those frames: a robot's flat
            // sole cannot spin under load, so its plan lifts it over the turn and plants it
            // again after (the reconstructed spinning kick's stance sole otherwise slid 25 mm a
            // frame through each spin)
            let figures = super::lock_feet(&mut motion, &settings);
            for (c, turning) in contact.iter_mut().zip(&figures.turning) {
                for side in 0..2 {
                    if turning[side] {
                        c[side] = 0.0;
                    }
                }
            }
        }
        let mean_lean_deg = mean_lean_deg(&motion);
        people.push(WorldPerson {
            track_id: seg.track_id,
            first_frame: seg.first_frame,
            motion,
            contact,
            depth_shift: shift,
            interpolated_frames: seg.interpolated,
            dropped_frames: seg.dropped,
            root_offset_max_m: offsets.iter().map(|d| d.norm()).fold(0.0, f64::max),
            smoothing_noise,
            smoothing_latent_weight,
            mean_lean_deg,
        });
    }
    people.sort_by_key(|p| p.track_id);
    Ok(WorldMotions { plane, world_from_camera, people })
}

/// A non-finite camera-frame keypoint is an error naming the input frame, track and keypoint.
fn check_finite(obs: &Observations, source_name: &str) -> Result<(), GroundError> {
    for (f, frame) in obs.frames.iter().enumerate() {
        for p in &frame.people {
            if let Some(k) = p.keypoints_in_camera.iter().position(|k| !k.iter().all(|v| v.is_finite())) {
                return Err(GroundError::Track {
                    source_name: source_name.into(),
                    track: p.track_id.unwrap_or(usize::MAX),
                    frame: f,
                    reason: format!("keypoint {k} of {} is not finite; fix: re-run the pose backend on this clip, or drop the frame from the file", obs.keypoint_set.name()),
                });
            }
        }
    }
    Ok(())
}

fn track_lengths(obs: &Observations) -> Vec<usize> {
    let mut n: std::collections::BTreeMap<usize, usize> = Default::default();
    for p in obs.frames.iter().flat_map(|f| &f.people) {
        if let Some(id) = p.track_id {
            *n.entry(id).or_default() += 1;
        }
    }
    n.into_values().collect()
}

/// Phase 1: per track its longest run with gaps ≤ `max_gap_frames`, the gaps interpolated.
fn track_segments(obs: &Observations, cfg: &GroundSection) -> Vec<Segment> {
    type Frames = Vec<(usize, Vec<Vector3<f64>>)>;
    let mut per_track: std::collections::BTreeMap<usize, Frames> = Default::default();
    for (f, frame) in obs.frames.iter().enumerate() {
        for p in &frame.people {
            if let Some(id) = p.track_id {
                per_track.entry(id).or_default().push((f, obs.keypoint_set.canonical(&p.keypoints_in_camera)));
            }
        }
    }
    let mut out = Vec::new();
    for (id, frames) in per_track {
        // runs split where the gap exceeds the limit
        let mut runs: Vec<Frames> = vec![Vec::new()];
        for item in frames.iter().cloned() {
            let last = runs.last().and_then(|r| r.last()).map(|(f, _)| *f);
            if last.is_some_and(|l| item.0 - l > cfg.max_gap_frames + 1) {
                runs.push(Vec::new());
            }
            runs.last_mut().expect("one run").push(item);
        }
        let best = runs.into_iter().max_by_key(|r| r.last().map(|l| l.0 + 1 - r[0].0).unwrap_or(0)).unwrap_or_default();
        let Some(first) = best.first().map(|b| b.0) else { continue };
        let span = best.last().expect("non-empty").0 + 1 - first;
        if span < cfg.min_track_frames {
            continue;
        }
        let mut joints = Vec::with_capacity(span);
        for w in best.windows(2) {
            let ((fa, a), (fb, b)) = (&w[0], &w[1]);
            for k in 0..(fb - fa) {
                let t = k as f64 / (fb - fa) as f64;
                joints.push(a.iter().zip(b).map(|(pa, pb)| pa + (pb - pa) * t).collect());
            }
        }
        joints.push(best.last().expect("non-empty").1.clone());
        out.push(Segment { track_id: id, first_frame: first, interpolated: span - best.len(), dropped: frames.len() - best.len(), joints });
    }
    out
}

/// Phases 2–3: the plane through everyone's feet, then each person moved along its ray to
/// stand on it, then the plane fitted again through the moved feet. Returns the plane and each
/// segment's shift (fraction of its distance).
fn shared_ground(segments: &mut [Segment], cfg: &GroundSection, source_name: &str) -> Result<(GroundPlane, Vec<f64>), GroundError> {
    let fit = PlaneFit { robust_scale_m: cfg.robust_scale_m, up_prior_m: cfg.up_prior_m, iterations: 5 };
    // the prior axis: the people's balance axes, summed over frames
    let body_up: Vector3<f64> = segments.iter().flat_map(|s| s.joints.iter()).map(|j| balance_axis(j)).sum();
    let feet_of = |s: &Segment| -> Vec<FootPoints> { s.joints.iter().map(|j| FEET.iter().flatten().map(|b| j[b.index()]).collect()).collect() };
    let no_ground = |reason: &str| GroundError::NoGround { source_name: source_name.into(), reason: reason.into() };
    let mut shifts = vec![0.0; segments.len()];
    let fit_all = |segments: &[Segment]| {
        let groups: Vec<(usize, FootPoints)> = segments.iter().enumerate().flat_map(|(k, s)| feet_of(s).into_iter().map(move |g| (k, g))).collect();
        fit_ground_plane(&groups, &body_up, &fit).ok_or_else(|| no_ground("fewer than 3 frames with feet"))
    };
    let mut plane = fit_all(segments)?;
    if segments.len() == 1 {
        return Ok((plane, shifts)); // one person stands on the plane through its own feet
    }
    for (s, total) in segments.iter_mut().zip(shifts.iter_mut()) {
        let mut lows: Vec<f64> = feet_of(s).iter().map(|pts| pts.iter().map(|p| plane.height(p)).fold(f64::INFINITY, f64::min)).collect();
        let m = crate::body::median(&mut lows).unwrap_or(0.0);
        let ray = s.joints.iter().map(|j| j[BodyJoint::Pelvis.index()]).sum::<Vector3<f64>>() / s.joints.len() as f64;
        let dist = ray.norm();
        let ray = ray / dist;
        let climb = plane.up().dot(&ray);
        if climb.abs() < 0.05 {
            continue; // a horizontal ray: depth hardly changes the feet's height
        }
        let frac = (-m / climb / dist).clamp(-cfg.max_depth_shift, cfg.max_depth_shift);
        for j in &mut s.joints {
            for p in j.iter_mut() {
                *p += ray * (frac * dist);
            }
        }
        *total = frac;
    }
    // the plane again, through everyone's feet where they now stand
    plane = fit_all(segments)?;
    Ok((plane, shifts))
}

/// Phase 4: a segment's joints in the world frame as a motion on the canonical skeleton.
fn world_motion(seg: &Segment, world_from_camera: &Isometry3<f64>, obs: &Observations) -> Result<HumanMotion, GroundError> {
    let (skeleton, canonical) = BodyJoint::skeleton();
    let positions: Vec<Vector3<f64>> = seg.joints.iter().flat_map(|j| j.iter().map(|p| (world_from_camera * Point3::from(*p)).coords)).collect();
    let motion = HumanMotion { skeleton, fps: obs.fps, n_frames: seg.joints.len(), positions, rotations: None, canonical, kind: format!("{}_world", obs.backend) };
    motion.check_finite()?;
    Ok(motion)
}

/// The angle between world up and the mean over frames of the unit balance axis (mid-ankle →
/// trunk centroid, the axis the ground's prior uses), in degrees.
pub fn mean_lean_deg(motion: &HumanMotion) -> f64 {
    let axis: Vector3<f64> = motion.positions.chunks(motion.n_joints()).map(balance_axis).sum();
    axis.try_normalize(1e-9).map_or(0.0, |a| a.z.clamp(-1.0, 1.0).acos().to_degrees())
}

/// One frame's unit balance axis, mid-ankle → trunk centroid (pelvis, spine, chest), from its
/// canonical joints (zero if degenerate): a person's trunk stays over their feet, and a bend or
/// a squat moves the hips back and the shoulders forward, so the pelvis → neck axis would lean.
fn balance_axis(joints: &[Vector3<f64>]) -> Vector3<f64> {
    let at = |j: BodyJoint| joints[j.index()];
    let trunk = (at(BodyJoint::Pelvis) + at(BodyJoint::Spine) + at(BodyJoint::Chest)) / 3.0;
    let feet = (at(BodyJoint::LeftAnkle) + at(BodyJoint::RightAnkle)) / 2.0;
    (trunk - feet).try_normalize(1e-9).unwrap_or_else(Vector3::zeros)
}

/// Phase 5: the root optimisation on a world motion; returns the offsets and the contacts.
/// With `optimise` false (the ablation), zero offsets and the contacts as seen.
fn ground_root(motion: &HumanMotion, camera_in_world: &Vector3<f64>, w: &GroundWeights, optimise: bool) -> Option<super::RootSolution> {
    let n = motion.n_joints();
    let at = |f: usize, j: BodyJoint| motion.positions[f * n + j.index()];
    let root: Vec<Vector3<f64>> = (0..motion.n_frames).map(|f| at(f, BodyJoint::Pelvis)).collect();
    let feet: Vec<[Vec<Vector3<f64>>; 2]> = (0..motion.n_frames).map(|f| FEET.map(|side| side.iter().map(|j| at(f, *j)).collect())).collect();
    let view: Vec<Vector3<f64>> = root.iter().map(|r| r - camera_in_world).collect();
    let problem = RootProblem { root: &root, feet: &feet, view: &view };
    if !optimise {
        let offsets = vec![Vector3::zeros(); root.len()];
        let contact = super::contacts(&problem, &offsets, w);
        return Some(super::RootSolution { offsets, contact });
    }
    optimise_root(&problem, w)
}

fn weights(cfg: &GroundSection, dt_s: f64) -> GroundWeights {
    GroundWeights {
        slide: cfg.slide_weight,
        slide_erode_frames: cfg.slide_erode_frames,
        contact: cfg.contact_weight,
        penetration: cfg.penetration_weight,
        smooth: cfg.smooth_weight,
        aux_across_view: cfg.aux_across_view_weight,
        aux_along_view: cfg.aux_along_view_weight,
        aux_floor: cfg.aux_floor,
        contact_sigma_m: cfg.contact_sigma_m,
        contact_softmax_k: cfg.contact_softmax_k,
        contact_speed_sigma_m_per_s: cfg.contact_speed_sigma_m_per_s,
        dt_s,
        iterations: cfg.iterations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perceive::{FrameObservation, Intrinsics, KeypointSet, PersonObservation};
    use crate::track::PixelBox;
    use nalgebra::{Rotation3, Vector2};

    /// mediapipe landmarks of a person standing at (x, y) on the floor, world frame (Z up):
    /// the indices the canonical map reads, the rest at the nose.
    fn standing_landmarks(x: f64, y: f64) -> Vec<Vector3<f64>> {
        let mut k = vec![Vector3::new(x, y, 1.65); 33];
        let mut put = |i: usize, dy: f64, z: f64, dx: f64| k[i] = Vector3::new(x + dx, y + dy, z);
        for (side, s) in [(0usize, 1.0), (1, -1.0)] {
            put(7 + side, 0.07 * s, 1.62, 0.0); // ears
            put(11 + side, 0.18 * s, 1.45, 0.0); // shoulders
            put(13 + side, 0.22 * s, 1.15, 0.0); // elbows
            put(15 + side, 0.24 * s, 0.88, 0.0); // wrists
            put(23 + side, 0.10 * s, 0.95, 0.0); // hips
            put(25 + side, 0.10 * s, 0.52, 0.02); // knees
            put(27 + side, 0.10 * s, 0.09, 0.0); // ankles
            put(29 + side, 0.10 * s, 0.02, -0.05); // heels
            put(31 + side, 0.10 * s, 0.02, 0.15); // toes
        }
        k
    }

    /// A camera 1.5 m up looking 15° down along world +x; its camera_from_world.
    fn camera() -> Isometry3<f64> {
        // camera axes in the world: z forward (x tilted down), x right (−y), y down
        let pitch = 15f64.to_radians();
        let fwd = Vector3::new(pitch.cos(), 0.0, -pitch.sin());
        let right = Vector3::new(0.0, -1.0, 0.0);
        let down = fwd.cross(&right);
        let world_from_cam_rot = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[right, down, fwd]));
        let world_from_camera = Isometry3::from_parts(Vector3::new(0.0, 0.0, 1.5).into(), nalgebra::UnitQuaternion::from_rotation_matrix(&world_from_cam_rot));
        world_from_camera.inverse()
    }

    /// Two people on the floor from 4 m and 7 m away, walking (each one's feet spread over the
    /// floor: the ground's tilt is seen within each person); the far one's depth scaled by
    /// `far_depth_error` (1.0 = right), as a wrong focal length or a bad estimate would.
    fn scene(far_depth_error: f64) -> Observations {
        let cam = camera();
        let k = Intrinsics { focal_px: 1000.0, cx_px: 640.0, cy_px: 360.0 };
        let obs_of = |landmarks: Vec<Vector3<f64>>, track: usize, depth_scale: f64| {
            let in_cam: Vec<Vector3<f64>> = landmarks.iter().map(|p| (cam * Point3::from(*p)).coords).collect();
            let pelvis = (in_cam[23] + in_cam[24]) / 2.0;
            let moved: Vec<Vector3<f64>> = in_cam.iter().map(|p| p + pelvis * (depth_scale - 1.0)).collect();
            PersonObservation {
                bbox: PixelBox { x1: 0.0, y1: 0.0, x2: 10.0, y2: 10.0 },
                score: 1.0,
                keypoints_px: moved.iter().map(|p| k.project(p)).collect::<Vec<Vector2<f64>>>(),
                keypoint_confidence: vec![1.0; 33],
                keypoints_in_camera: moved,
                placement_rms_px: 0.0,
                track_id: Some(track),
            }
        };
        let frames = (0..40)
            .map(|f| {
                let s = 0.01 * f as f64;
                let mut people = vec![obs_of(standing_landmarks(4.0 + 2.0 * s, 0.5 + s), 1, 1.0)];
                // the far person is seen in the last 15 frames only: the near one has more feet
                if f >= 25 {
                    people.push(obs_of(standing_landmarks(7.0 - 3.0 * s, -1.0 + s), 2, far_depth_error));
                }
                FrameObservation { time_s: f as f64 / 30.0, people }
            })
            .collect();
        Observations { backend: "synthetic".into(), keypoint_set: KeypointSet::Mediapipe33, intrinsics: k, image_width_px: 1280, image_height_px: 720, fps: 30.0, frames }
    }

    fn soles_above_ground(w: &WorldMotions, track: usize) -> Vec<f64> {
        let p = w.people.iter().find(|p| p.track_id == track).unwrap();
        (0..p.motion.n_frames).map(|f| [BodyJoint::LeftHeel, BodyJoint::RightToe].iter().map(|j| p.motion.canonical_position(f, *j).unwrap().z).fold(f64::INFINITY, f64::min)).collect()
    }

    #[test]
    fn a_person_tilted_12_degrees_reads_a_12_degree_mean_lean() {
        // a standing pose (balance axis vertical: trunk centroid over the mid-ankle), then the
        // same pose turned 12° about the x axis through the feet, every frame
        let (skeleton, canonical) = BodyJoint::skeleton();
        let motion = |tilt: f64| {
            let turn = Rotation3::from_axis_angle(&Vector3::x_axis(), tilt.to_radians());
            let positions = (0..10).flat_map(|_| crate::body::test_pose(0.0, 0.0)).map(|p| turn * p).collect();
            HumanMotion { skeleton: skeleton.clone(), fps: 30.0, n_frames: 10, positions, rotations: None, canonical: canonical.clone(), kind: "test".into() }
        };
        assert!(mean_lean_deg(&motion(0.0)) < 1e-9);
        assert!((mean_lean_deg(&motion(12.0)) - 12.0).abs() < 1e-9, "{}", mean_lean_deg(&motion(12.0)));
        assert!((mean_lean_deg(&motion(-12.0)) - 12.0).abs() < 1e-9);
    }

    #[test]
    fn two_people_on_one_floor_at_different_depths_both_stand_on_the_shared_plane() {
        let cfg = GroundSection::default();
        let w = run(&scene(1.0), &cfg, &SmoothSection::default(), "synthetic").unwrap();
        assert!((w.plane.camera_height_m - 1.5).abs() < 0.03, "{:?}", w.plane);
        assert!((w.plane.camera_pitch_down_rad - 15f64.to_radians()).abs() < 0.01, "{:?}", w.plane);
        for track in [1, 2] {
            assert!(soles_above_ground(&w, track).iter().all(|z| z.abs() < 0.03), "track {track}: {:?}", soles_above_ground(&w, track));
        }
        assert!(w.people.iter().all(|p| p.depth_shift.abs() < 0.02));
    }

    /// What the smoother read is reported per person: keypoints shaken by a few centimetres read
    /// more bone-direction noise and get a smaller latent weight (λ·(ref/σ̂)²); with smoothing
    /// off neither is reported.
    #[test]
    fn each_person_reports_the_noise_the_smoother_read_and_the_weight_it_set() {
        let cfg = GroundSection::default();
        let clean = run(&scene(1.0), &cfg, &SmoothSection::default(), "synthetic").unwrap();
        let mut shaken = scene(1.0);
        let mut seed = 7u64;
        for frame in &mut shaken.frames {
            for person in &mut frame.people {
                for k in &mut person.keypoints_in_camera {
                    for c in k.iter_mut() {
                        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                        *c += 0.03 * ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
                    }
                }
            }
        }
        let noisy = run(&shaken, &cfg, &SmoothSection::default(), "synthetic").unwrap();
        let near = |w: &WorldMotions| w.people.iter().find(|p| p.track_id == 1).unwrap().clone();
        let (a, b) = (near(&clean), near(&noisy));
        let (na, nb) = (a.smoothing_noise.unwrap(), b.smoothing_noise.unwrap());
        assert!(nb > 3.0 * na, "noise read {na} clean, {nb} shaken");
        // the weight each noise sets (docs/config.md): λ·(ref/σ̂)² within [λ/100, 100·λ]
        let s = SmoothSection::default();
        let set = |n: f64| (s.latent_weight * (s.latent_noise_ref / n).powi(2)).clamp(s.latent_weight / 100.0, s.latent_weight * 100.0);
        let (wa, wb) = (a.smoothing_latent_weight.unwrap(), b.smoothing_latent_weight.unwrap());
        assert!((wa - set(na)).abs() < 1e-9 * wa && (wb - set(nb)).abs() < 1e-9 * wb, "weights {wa} (noise {na}), {wb} (noise {nb})");
        assert!(wb < wa, "the shaken input is smoothed harder: {wa} → {wb}");
        let off = run(&scene(1.0), &GroundSection { smooth: false, ..cfg }, &SmoothSection::default(), "synthetic").unwrap();
        assert!(off.people.iter().all(|p| p.smoothing_noise.is_none() && p.smoothing_latent_weight.is_none()));
    }

    #[test]
    fn a_person_placed_too_far_is_moved_along_its_ray_onto_the_floor() {
        let cfg = GroundSection::default();
        let w = run(&scene(1.2), &cfg, &SmoothSection::default(), "synthetic").unwrap();
        let far = w.people.iter().find(|p| p.track_id == 2).unwrap();
        // from 1.2× its true distance back to 1.0×: a shift of 1/1.2 − 1 of the seen distance
        assert!((far.depth_shift - (1.0 / 1.2 - 1.0)).abs() < 0.03, "shift {}", far.depth_shift);
        assert!(soles_above_ground(&w, 2).iter().all(|z| z.abs() < 0.03), "{:?}", soles_above_ground(&w, 2));
        assert!((w.plane.camera_height_m - 1.5).abs() < 0.05, "{:?}", w.plane);
    }

    #[test]
    fn too_short_tracks_and_empty_input_are_refused_with_a_fix() {
        let mut o = scene(1.0);
        o.frames.truncate(5);
        for f in &mut o.frames {
            f.people.truncate(1);
        }
        let err = run(&o, &GroundSection::default(), &SmoothSection::default(), "clip.npz").unwrap_err().to_string();
        assert!(err.contains("clip.npz") && err.contains("fix:") && err.contains("longest 5"), "{err}");
    }

    /// Documented fallbacks: people who never touch the ground (everyone in the air) get the
    /// plane through their lowest feet; a non-finite keypoint is an error naming track and frame.
    #[test]
    fn all_feet_in_the_air_and_a_nan_keypoint_do_not_panic() {
        let mut o = scene(1.0);
        // everyone 0.5 m up (the camera cannot tell): the plane goes under their feet
        let cam = camera();
        let up_in_camera = cam.rotation * Vector3::z();
        for f in &mut o.frames {
            for p in &mut f.people {
                for k in &mut p.keypoints_in_camera {
                    *k += 0.5 * up_in_camera;
                }
            }
        }
        let w = run(&o, &GroundSection::default(), &SmoothSection::default(), "air.npz").unwrap();
        assert!((w.plane.camera_height_m - 1.0).abs() < 0.05, "{:?}", w.plane);
        let mut o = scene(1.0);
        o.frames[10].people[0].keypoints_in_camera[27].x = f64::NAN;
        match run(&o, &GroundSection::default(), &SmoothSection::default(), "nan.npz") {
            Err(e) => assert!(e.to_string().contains("nan.npz") && e.to_string().contains("frame 10") && e.to_string().contains("fix:"), "{e}"),
            Ok(w) => assert!(w.people.iter().all(|p| p.motion.positions.iter().all(|x| x.iter().all(|v| v.is_finite()))), "NaN reached the world motion"),
        }
    }
}
