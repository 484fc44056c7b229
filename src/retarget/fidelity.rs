//! How faithfully a robot motion follows the human it was retargeted from (docs/metrics.md,
//! "Retargeting fidelity"): per-correspondence position errors against the scaled human, the
//! root's deviation from the scaled pelvis, root jumps, pelvis acceleration peaks, jerk ratio.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};

use crate::body::wrap_pi;
use serde::Serialize;

use super::RetargetError;
use crate::body::{BodyJoint, HumanMotion, median};
use crate::robot::{RobotModel, RobotMotion};

const G: f64 = 9.81;
/// A root step more than this beyond the scaled human pelvis step is a jump (m).
pub const ROOT_JUMP_M: f64 = 0.03;
/// Below this RMS spread of the human pelvis path (m) the path scale is ill-posed and the
/// retargeting scale stands in for it.
const MIN_PATH_SPREAD_M: f64 = 0.05;

/// One correspondence's position error over the clip (mm).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ErrorStats {
    pub mean: f64,
    pub p95: f64,
    pub max: f64,
    pub max_frame: usize,
}

/// Root steps beyond the human's.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RootJumps {
    /// Frames t whose root step |r(t) − r(t−1)| exceeds s·|pelvis step| by more than 3 cm.
    pub frames: Vec<usize>,
    /// Largest |r(t) − r(t−1)| − s·|h(t) − h(t−1)| over the clip (mm), and its frame.
    pub worst_beyond_human_mm: f64,
    pub worst_frame: usize,
}

/// Peak acceleration, second differences × fps² (g).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct AccelerationPeak {
    pub robot_max_g: f64,
    pub robot_max_frame: usize,
    /// The human hip centre's, at the robot's scale (× s).
    pub human_max_g: f64,
    pub human_max_frame: usize,
}

/// The fidelity figures of one retargeted clip (retarget.json `fidelity`).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Fidelity {
    /// s: least-squares scale of the robot root's xy path onto the human hip centre's (both
    /// mean-centred); the retargeting scale when the human stays within 5 cm.
    pub path_scale: f64,
    /// Per correspondence (by robot link): the link point against the scaled human target,
    /// before any foot planting (mm).
    pub position_error_mm: BTreeMap<String, ErrorStats>,
    /// |root − scaled hip-centre target| (mm): median, max and its frame.
    pub root_deviation_median_mm: f64,
    pub root_deviation_max_mm: f64,
    pub root_deviation_max_frame: usize,
    /// The same deviation's horizontal and vertical parts, max (mm).
    pub root_deviation_xy_max_mm: f64,
    pub root_deviation_z_max_mm: f64,
    /// |heading of the root − heading of its target| (about the vertical, from the pelvis
    /// frame's left–right axis, deg): median, max and its frame. A robot that lags a spin, its hip yaw at a
    /// limit, faces away from the human while its root position still follows.
    pub root_heading_deviation_median_deg: f64,
    pub root_heading_deviation_max_deg: f64,
    pub root_heading_deviation_max_frame: usize,
    pub root_jumps: RootJumps,
    pub pelvis_acceleration: AccelerationPeak,
    /// The same over every robot link origin and every human canonical joint.
    pub link_acceleration: AccelerationPeak,
    /// Mean jerk of every robot link origin / (s × mean jerk of the human's canonical joints).
    pub jerk_ratio: f64,
    /// Per correspondence: mean jerk of the link point / mean jerk of its scaled human target
    /// (which of them carries the jerk).
    pub jerk_ratio_by_link: BTreeMap<String, f64>,
    /// The same pooled over the correspondences: Σ link-point jerk / Σ target jerk. Unlike
    /// `jerk_ratio` it compares like with like (the G1 has six links per hand, the human one
    /// wrist, and the extremities carry the most jerk).
    pub jerk_ratio_matched: f64,
    /// The `jerk_ratio` a robot would read whose every link moved with the jerk of the nearest
    /// correspondence's scaled target (nearest at the first frame): what the G1's mix of links
    /// (seven per hand beyond the elbow, eight per foot) alone makes of the human's jerk. A
    /// `jerk_ratio` near this is the link mix, not the retargeting.
    pub jerk_ratio_link_mix: f64,
}

/// One correspondence to measure: a point on a robot link and its human target per frame.
pub struct MeasuredPoint {
    pub link: usize,
    pub point_in_link: Vector3<f64>,
    pub human_target_in_world: Vec<Vector3<f64>>,
}

/// What `measure` compares.
pub struct FidelityInput<'a> {
    pub human: &'a HumanMotion,
    pub robot: &'a RobotMotion,
    pub model: &'a RobotModel,
    /// The retargeting scale (robot leg / human leg).
    pub scale: f64,
    /// The human hip centre per frame (world, unscaled) and the root's target pose per frame.
    pub human_pelvis: &'a [Vector3<f64>],
    pub root_target: &'a [Isometry3<f64>],
    pub points: &'a [MeasuredPoint],
}

pub fn measure(input: &FidelityInput) -> Result<Fidelity, RetargetError> {
    let n = input.robot.n_frames();
    let fps = input.robot.fps;
    let root = &input.robot.root_in_world;
    let s = path_scale(root, input.human_pelvis).unwrap_or(input.scale);
    let links: Vec<Vec<nalgebra::Isometry3<f64>>> = (0..n).map(|f| input.model.forward_kinematics(&input.robot.world_from_root(f), &input.robot.q[f])).collect::<Result<_, _>>()?;
    let mut position_error_mm = BTreeMap::new();
    let mut jerk_ratio_by_link = BTreeMap::new();
    let (mut robot_jerk_sum, mut target_jerk_sum) = (0.0, 0.0);
    // (each point at the first frame, its target's jerk)
    let mut point_jerks: Vec<(Vector3<f64>, f64)> = Vec::with_capacity(input.points.len());
    for p in input.points {
        let at: Vec<Vector3<f64>> = (0..n).map(|f| (links[f][p.link] * Point3::from(p.point_in_link)).coords).collect();
        let target_jerk = mean_jerk(std::slice::from_ref(&p.human_target_in_world), fps);
        if let Some(first) = at.first() {
            point_jerks.push((*first, target_jerk));
        }
        let robot_jerk = mean_jerk(&[at], fps);
        robot_jerk_sum += robot_jerk;
        target_jerk_sum += target_jerk;
        jerk_ratio_by_link.insert(input.model.links[p.link].name.clone(), robot_jerk / target_jerk);
        let e: Vec<f64> = (0..n).map(|f| ((links[f][p.link] * Point3::from(p.point_in_link)).coords - p.human_target_in_world[f]).norm() * 1000.0).collect();
        position_error_mm.insert(input.model.links[p.link].name.clone(), error_stats(&e));
    }
    let target: Vec<Vector3<f64>> = input.root_target.iter().map(|t| t.translation.vector).collect();
    let dev: Vec<f64> = (0..n).map(|f| (root[f] - target[f]).norm() * 1000.0).collect();
    let (dev_max_frame, dev_max) = arg_max(&dev);
    let heading_dev: Vec<f64> = (0..n).map(|f| wrap_pi(heading(&input.robot.world_from_root(f).rotation) - heading(&input.root_target[f].rotation)).abs().to_degrees()).collect();
    let (heading_max_frame, heading_max) = arg_max(&heading_dev);
    let human_joints: Vec<Vec<Vector3<f64>>> =
        BodyJoint::ALL.iter().filter_map(|j| (0..n).map(|f| input.human.canonical_position(f, *j)).collect::<Option<Vec<_>>>()).collect();
    let robot_links: Vec<Vec<Vector3<f64>>> = (0..input.model.links.len()).map(|l| (0..n).map(|f| links[f][l].translation.vector).collect()).collect();
    let human_jerk = mean_jerk(&human_joints, fps);
    let link_mix_jerk = links.first().map_or(0.0, |first| link_mix_jerk(&first.iter().map(|l| l.translation.vector).collect::<Vec<_>>(), &point_jerks));
    let robot_acc = accelerations_g(root, fps, 1.0);
    let human_acc = accelerations_g(input.human_pelvis, fps, input.scale);
    let (robot_max_frame, robot_max_g) = arg_max(&robot_acc);
    let (human_max_frame, human_max_g) = arg_max(&human_acc);
    let peak_over = |tracks: &[Vec<Vector3<f64>>], scale: f64| tracks.iter().map(|p| arg_max(&accelerations_g(p, fps, scale))).fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
    let (robot_link_frame, robot_link_g) = peak_over(&robot_links, 1.0);
    let (human_link_frame, human_link_g) = peak_over(&human_joints, input.scale);
    Ok(Fidelity {
        path_scale: s,
        position_error_mm,
        root_deviation_median_mm: median(&mut dev.clone()).unwrap_or(0.0),
        root_deviation_max_mm: dev_max,
        root_deviation_max_frame: dev_max_frame,
        root_deviation_xy_max_mm: (0..n).map(|f| (root[f] - target[f]).xy().norm() * 1000.0).fold(0.0, f64::max),
        root_deviation_z_max_mm: (0..n).map(|f| (root[f].z - target[f].z).abs() * 1000.0).fold(0.0, f64::max),
        root_heading_deviation_median_deg: median(&mut heading_dev.clone()).unwrap_or(0.0),
        root_heading_deviation_max_deg: heading_max,
        root_heading_deviation_max_frame: heading_max_frame,
        root_jumps: root_jumps(root, input.human_pelvis, s),
        pelvis_acceleration: AccelerationPeak { robot_max_g, robot_max_frame, human_max_g, human_max_frame },
        link_acceleration: AccelerationPeak { robot_max_g: robot_link_g, robot_max_frame: robot_link_frame, human_max_g: human_link_g, human_max_frame: human_link_frame },
        jerk_ratio_by_link,
        jerk_ratio_matched: robot_jerk_sum / target_jerk_sum,
        jerk_ratio: if human_jerk > 0.0 { mean_jerk(&robot_links, fps) / (s * human_jerk) } else { f64::NAN },
        jerk_ratio_link_mix: if human_jerk > 0.0 { link_mix_jerk / (s * human_jerk) } else { f64::NAN },
    })
}

/// Heading of a pelvis frame (rad): the yaw of its y axis (toward the left hip) less 90°, which
/// a forward bend leaves horizontal where it tips the x axis toward the vertical.
fn heading(r: &UnitQuaternion<f64>) -> f64 {
    let y = r * Vector3::y();
    y.y.atan2(y.x) - std::f64::consts::FRAC_PI_2
}

/// s minimising Σ|r_xy − r̄_xy − s·(h_xy − h̄_xy)|²; `None` when the human path spreads less
/// than `MIN_PATH_SPREAD_M` (RMS).
pub fn path_scale(robot: &[Vector3<f64>], human: &[Vector3<f64>]) -> Option<f64> {
    let n = robot.len().min(human.len());
    if n < 2 {
        return None;
    }
    let mean = |v: &[Vector3<f64>]| v[..n].iter().fold(Vector3::zeros(), |a, p| a + p) / n as f64;
    let (rm, hm) = (mean(robot), mean(human));
    let (mut rh, mut hh) = (0.0, 0.0);
    for f in 0..n {
        let (r, h) = (robot[f] - rm, human[f] - hm);
        rh += r.x * h.x + r.y * h.y;
        hh += h.x * h.x + h.y * h.y;
    }
    ((hh / n as f64).sqrt() >= MIN_PATH_SPREAD_M).then(|| rh / hh)
}

/// Frames whose robot step exceeds s × the human's by more than `ROOT_JUMP_M`.
pub fn root_jumps(robot: &[Vector3<f64>], human: &[Vector3<f64>], s: f64) -> RootJumps {
    let mut out = RootJumps { frames: Vec::new(), worst_beyond_human_mm: 0.0, worst_frame: 0 };
    for f in 1..robot.len().min(human.len()) {
        let beyond = (robot[f] - robot[f - 1]).norm() - s * (human[f] - human[f - 1]).norm();
        if beyond > ROOT_JUMP_M {
            out.frames.push(f);
        }
        if beyond * 1000.0 > out.worst_beyond_human_mm {
            out.worst_beyond_human_mm = beyond * 1000.0;
            out.worst_frame = f;
        }
    }
    out
}

/// |p(t+1) − 2p(t) + p(t−1)|·fps²·scale / g per frame (0 at both ends).
pub fn accelerations_g(p: &[Vector3<f64>], fps: f64, scale: f64) -> Vec<f64> {
    let n = p.len();
    (0..n).map(|f| if f == 0 || f + 1 >= n { 0.0 } else { (p[f + 1] - 2.0 * p[f] + p[f - 1]).norm() * fps * fps * scale / G }).collect()
}

/// Mean over `links` (positions) of the jerk of the nearest of `points` (position, jerk): the
/// jerk a robot would have whose every link moved like its nearest correspondence. 0 without
/// links or points.
fn link_mix_jerk(links: &[Vector3<f64>], points: &[(Vector3<f64>, f64)]) -> f64 {
    if links.is_empty() || points.is_empty() {
        return 0.0;
    }
    let nearest = |at: &Vector3<f64>| points.iter().min_by(|a, b| (a.0 - at).norm().total_cmp(&(b.0 - at).norm())).map_or(0.0, |p| p.1);
    links.iter().map(nearest).sum::<f64>() / links.len() as f64
}

/// Mean over points and frames of |third difference| × fps³ (m/s³).
fn mean_jerk(tracks: &[Vec<Vector3<f64>>], fps: f64) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for p in tracks {
        for f in 3..p.len() {
            sum += (p[f] - 3.0 * p[f - 1] + 3.0 * p[f - 2] - p[f - 3]).norm();
            count += 1;
        }
    }
    if count == 0 { 0.0 } else { sum / count as f64 * fps.powi(3) }
}

fn arg_max(v: &[f64]) -> (usize, f64) {
    v.iter().copied().enumerate().fold((0, 0.0), |best, (i, x)| if x > best.1 { (i, x) } else { best })
}

fn error_stats(e: &[f64]) -> ErrorStats {
    let (max_frame, max) = arg_max(e);
    ErrorStats { mean: crate::validate::mean(e), p95: crate::validate::percentile(e, 95.0), max, max_frame }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn path_scale_recovers_a_known_scale() {
        let human: Vec<Vector3<f64>> = (0..50).map(|f| Vector3::new(0.03 * f as f64, (f as f64 * 0.2).sin(), 0.9)).collect();
        let robot: Vec<Vector3<f64>> = human.iter().map(|h| Vector3::new(0.7 * h.x + 2.0, 0.7 * h.y - 1.0, 0.6)).collect();
        assert!((path_scale(&robot, &human).unwrap() - 0.7).abs() < 1e-12);
        let still = vec![Vector3::new(0.0, 0.0, 1.0); 10];
        assert!(path_scale(&robot[..10], &still).is_none());
    }

    #[test]
    fn a_root_that_snaps_back_is_one_jump_and_a_scaled_copy_is_none() {
        let human: Vec<Vector3<f64>> = (0..30).map(|f| Vector3::new(0.02 * f as f64, 0.0, 0.9)).collect();
        let mut robot: Vec<Vector3<f64>> = human.iter().map(|h| 0.75 * h).collect();
        assert!(root_jumps(&robot, &human, 0.75).frames.is_empty());
        // fall behind by 1 cm per frame over frames 10..19 (no jump), then catch up in one
        for (f, r) in robot.iter_mut().enumerate().take(20).skip(10) {
            r.x -= 0.01 * (f - 9) as f64;
        }
        let j = root_jumps(&robot, &human, 0.75);
        assert_eq!(j.frames, vec![20]);
        assert!((j.worst_beyond_human_mm - 100.0).abs() < 1e-9);
    }

    #[test]
    fn the_link_mix_weighs_each_correspondence_by_the_links_nearest_it() {
        // a hand point (jerk 30) with five links around it, a pelvis point (jerk 2) with two
        let points = [(Vector3::new(0.5, 0.0, 1.0), 30.0), (Vector3::new(0.0, 0.0, 0.8), 2.0)];
        let links: Vec<Vector3<f64>> = (0..5).map(|k| Vector3::new(0.5 + 0.02 * k as f64, 0.0, 1.0)).chain([Vector3::new(0.0, 0.0, 0.8), Vector3::new(0.05, 0.0, 0.75)]).collect();
        assert!((link_mix_jerk(&links, &points) - (5.0 * 30.0 + 2.0 * 2.0) / 7.0).abs() < 1e-12);
        assert_eq!(link_mix_jerk(&[], &points), 0.0);
        assert_eq!(link_mix_jerk(&links, &[]), 0.0);
    }

    #[test]
    fn a_pelvis_heading_is_its_turn_about_the_vertical_and_a_forward_bend_keeps_it() {
        let yaw = |deg: f64| UnitQuaternion::from_axis_angle(&Vector3::z_axis(), deg.to_radians());
        let pitch = |deg: f64| UnitQuaternion::from_axis_angle(&Vector3::y_axis(), deg.to_radians());
        let roll = |deg: f64| UnitQuaternion::from_axis_angle(&Vector3::x_axis(), deg.to_radians());
        for h in [-170.0, -30.0, 0.0, 45.0, 120.0] {
            // upright, bent 85° forward, leaning 20° sideways: one heading
            for r in [yaw(h), yaw(h) * pitch(85.0), yaw(h) * roll(20.0)] {
                assert!(wrap_pi(heading(&r) - h.to_radians()).abs() < 0.02, "{h}°: read {}", heading(&r).to_degrees());
            }
        }
        // the x axis alone would read a bent pelvis's heading as noise: at 89.9° forward a
        // 1 mm sideways wobble of its tip turns it by 30°
        assert!(wrap_pi(heading(&(yaw(30.0) * pitch(89.9))) - heading(&yaw(30.0))).abs() < 1e-9);
    }

    #[test]
    fn acceleration_of_a_parabola_is_its_second_derivative() {
        // z = ½·a·t², a = 2 g
        let fps = 30.0;
        let p: Vec<Vector3<f64>> = (0..10).map(|f| Vector3::new(0.0, 0.0, 0.5 * 2.0 * G * (f as f64 / fps).powi(2))).collect();
        let a = accelerations_g(&p, fps, 1.0);
        assert!(a[1..9].iter().all(|x| (x - 2.0).abs() < 1e-9));
        assert!(mean_jerk(&[p], fps).abs() < 1e-9);
    }
}
