//! The physics-validation stage: `run(motion, &Config) -> Result<TrackReport, ValidateError>`.
//! MuJoCo replays the motion kinematically and runs two PD rollouts; rapier re-measures the
//! foot–ground contacts; the metrics of docs/metrics.md and the verdict come out.

use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

use nalgebra::{Isometry3, Point3, Vector3};
use serde::Serialize;

use super::ValidateError;
use super::rapier_contact::RapierFoot;
use super::track_metrics::*;
use crate::config::{Config, ValidateSection};
use crate::project::ProjectPaths;
use crate::robot::{RobotConfig, RobotModel, RobotMotion};
use crate::sim::{FootShape, JointGains, MujocoValidator};

const G: f64 = 9.81;

/// Wall time of each part of one validation (s).
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct Timing {
    pub load_s: f64,
    pub replay_s: f64,
    pub assisted_rollout_s: f64,
    pub free_rollout_s: f64,
    pub rapier_s: f64,
    pub metrics_s: f64,
}

impl Timing {
    /// The parts summed over tracks (the engines' load time is shared: taken once).
    pub fn summed<'a>(parts: impl IntoIterator<Item = &'a Timing>) -> Timing {
        let mut sum = Timing::default();
        for p in parts {
            sum.load_s = p.load_s;
            sum.replay_s += p.replay_s;
            sum.assisted_rollout_s += p.assisted_rollout_s;
            sum.free_rollout_s += p.free_rollout_s;
            sum.rapier_s += p.rapier_s;
            sum.metrics_s += p.metrics_s;
        }
        sum
    }
}

/// One failed threshold of the verdict.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FailedCheck {
    pub metric: String,
    pub value: f64,
    pub limit: f64,
    /// The frames over the limit, for the per-frame checks (empty for clip-wide figures).
    pub frames: Vec<usize>,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Verdict {
    pub pass: bool,
    pub failed: Vec<FailedCheck>,
}

/// Everything the validator knows about one track.
#[derive(Debug, Clone, Serialize)]
pub struct TrackReport {
    pub id: usize,
    pub frames: usize,
    pub metrics: TrackMetrics,
    pub verdict: Verdict,
    #[serde(skip)]
    pub timing: Timing,
    #[serde(skip)]
    pub gains: Vec<JointGains>,
    #[serde(skip)]
    pub physics_dt_s: f64,
    /// Per-frame curves behind the metrics, for the plots (report.html, the MCAP log).
    #[serde(skip)]
    pub series: TrackSeries,
}

/// The loaded engines and robot, reusable across tracks.
pub struct Validator {
    pub robot: RobotConfig,
    pub model: RobotModel,
    pub mujoco: MujocoValidator,
    rapier_feet: Vec<RapierFoot>,
    foot_links: BTreeMap<String, usize>,
    pub load_s: f64,
}

impl Validator {
    /// Engine set-up facts for the report.
    pub fn engine_info(&self, cfg: &ValidateSection, physics_dt_s: f64) -> super::EngineInfo {
        super::EngineInfo {
            robot: self.robot.name.clone(),
            mujoco_physics_dt_s: physics_dt_s,
            contact_tolerance_m: cfg.contact_tolerance_m,
            pd_gains: self.mujoco.gains.clone(),
            self_collision_excluded_pairs: self
                .mujoco
                .structural_pairs
                .iter()
                .map(|(a, b)| format!("{} / {}", self.mujoco.geom_names[*a], self.mujoco.geom_names[*b]))
                .collect(),
        }
    }

    pub fn open(paths: &ProjectPaths, config: &Config) -> Result<Self, ValidateError> {
        let t0 = Instant::now();
        let robot = RobotConfig::load_named(&paths.robots_dir(), &config.robot.name)?;
        let model = RobotModel::load(&robot)?;
        let mujoco = MujocoValidator::open(paths, &robot, &config.validate)?;
        let rapier_feet = RapierFoot::from_geoms(&mujoco.feet)?;
        let mut foot_links = BTreeMap::new();
        for f in &robot.feet {
            foot_links.insert(f.side.clone(), model.link_id(&f.body)?);
        }
        Ok(Self { robot, model, mujoco, rapier_feet, foot_links, load_s: t0.elapsed().as_secs_f64() })
    }

    /// Validates one robot trajectory.
    pub fn run(&self, motion: &RobotMotion, cfg: &ValidateSection, id: usize) -> Result<TrackReport, ValidateError> {
        check_motion(motion, self.model.dof())?;
        let mut timing = Timing { load_s: self.load_s, ..Default::default() };
        let t = Instant::now();
        let replay = self.mujoco.replay(motion)?;
        timing.replay_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let assisted = self.mujoco.rollout(motion, &self.robot, cfg, true)?;
        timing.assisted_rollout_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let free = self.mujoco.rollout(motion, &self.robot, cfg, false)?;
        timing.free_rollout_s = t.elapsed().as_secs_f64();

        // FK of every frame (links), and each foot's pose
        let t = Instant::now();
        let n = motion.n_frames();
        let mut links: Vec<Vec<Isometry3<f64>>> = Vec::with_capacity(n);
        for f in 0..n {
            links.push(self.model.forward_kinematics(&motion.world_from_root(f), &motion.q[f])?);
        }
        let sides: Vec<String> = self.foot_links.keys().cloned().collect();
        let world_from_foot = |f: usize, side: &str| links[f][self.foot_links[side]];

        // rapier distances
        let mut rapier: BTreeMap<String, Vec<f64>> = BTreeMap::new();
        for foot in &self.rapier_feet {
            let d = (0..n).map(|f| foot.ground_distance_m(&world_from_foot(f, &foot.side), cfg.contact_tolerance_m)).collect();
            rapier.insert(foot.side.clone(), d);
        }
        timing.rapier_s = t.elapsed().as_secs_f64();

        let t = Instant::now();
        let (metrics, series) = self.metrics(motion, cfg, &replay, &rapier, &links, &sides, &assisted, &free)?;
        let verdict = verdict(&metrics, cfg);
        timing.metrics_s = t.elapsed().as_secs_f64();
        Ok(TrackReport { id, frames: n, metrics, verdict, timing, gains: self.mujoco.gains.clone(), physics_dt_s: assisted.physics_dt_s, series })
    }

    /// Sole sample points of one foot in its body frame: mesh vertices and sphere centres with
    /// their radius (0 for vertices), used for the lowest point and sliding.
    fn sole_points(&self, side: &str) -> Vec<(Point3<f64>, f64)> {
        let mut pts = Vec::new();
        for g in self.mujoco.feet.iter().filter(|g| g.side == side) {
            match &g.shape {
                FootShape::Mesh { vertices } => pts.extend(vertices.iter().map(|v| (g.foot_from_geom * v, 0.0))),
                FootShape::Sphere { radius_m } => pts.push((g.foot_from_geom * Point3::origin(), *radius_m)),
                FootShape::Capsule { radius_m, half_length_m } => {
                    for s in [-1.0, 1.0] {
                        pts.push((g.foot_from_geom * Point3::new(0.0, 0.0, s * half_length_m), *radius_m));
                    }
                }
                FootShape::Box { half_extents_m: h } => {
                    for sx in [-1.0, 1.0] {
                        for sy in [-1.0, 1.0] {
                            for sz in [-1.0, 1.0] {
                                pts.push((g.foot_from_geom * Point3::new(sx * h.x, sy * h.y, sz * h.z), 0.0));
                            }
                        }
                    }
                }
            }
        }
        pts
    }

    #[allow(clippy::too_many_arguments)]
    fn metrics(
        &self,
        motion: &RobotMotion,
        cfg: &ValidateSection,
        replay: &crate::sim::Replay,
        rapier: &BTreeMap<String, Vec<f64>>,
        links: &[Vec<Isometry3<f64>>],
        sides: &[String],
        assisted: &crate::sim::Rollout,
        free: &crate::sim::Rollout,
    ) -> Result<(TrackMetrics, TrackSeries), ValidateError> {
        let n = motion.n_frames();
        let fps = motion.fps;
        let tol = cfg.contact_tolerance_m;

        // --- lowest sole point per foot and frame (height, index of the point)
        let mut lowest: BTreeMap<&str, Vec<(f64, usize)>> = BTreeMap::new();
        let mut points: BTreeMap<&str, Vec<(Point3<f64>, f64)>> = BTreeMap::new();
        for side in sides {
            let pts = self.sole_points(side);
            let link = self.foot_links[side];
            let v: Vec<(f64, usize)> = (0..n)
                .map(|f| {
                    pts.iter()
                        .enumerate()
                        .map(|(i, (p, r))| ((links[f][link] * p).z - r, i))
                        .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a })
                })
                .collect();
            lowest.insert(side.as_str(), v);
            points.insert(side.as_str(), pts);
        }
        let world_point = |side: &str, f: usize, i: usize| -> Vector3<f64> { (links[f][self.foot_links[side]] * points[side][i].0).coords };

        // --- sliding: contact in both frames; the body-fixed point lowest at t, moved from t−1
        let sliding_of = |dist: &BTreeMap<String, Vec<f64>>| -> (Vec<f64>, usize, BTreeMap<String, Vec<f64>>) {
            let mut sliding = Vec::new();
            let mut contact_frames = 0usize;
            let mut per_frame = BTreeMap::new();
            for side in sides {
                let curve: &mut Vec<f64> = per_frame.entry(side.clone()).or_insert_with(|| vec![f64::NAN; n]);
                let d = &dist[side];
                for f in 0..n {
                    if d[f] <= tol {
                        contact_frames += 1;
                    }
                    if f == 0 || d[f] > tol || d[f - 1] > tol {
                        continue;
                    }
                    let i = lowest[side.as_str()][f].1;
                    let delta = world_point(side, f, i) - world_point(side, f - 1, i);
                    let slide_mm = (delta.x * delta.x + delta.y * delta.y).sqrt() * 1000.0;
                    sliding.push(slide_mm);
                    curve[f] = slide_mm;
                }
            }
            (sliding, contact_frames, per_frame)
        };
        let (sliding, contact_frames, sliding_per_frame) = sliding_of(&replay.foot_dist_m);
        let (rapier_sliding, _, _) = sliding_of(rapier);
        let rapier_pen = rapier.values().flatten().map(|d| (-d * 1000.0).max(0.0)).fold(0.0, f64::max);
        let sliding_over = sliding.iter().filter(|s| **s > cfg.sliding_threshold_mm).count();

        // --- penetration per frame over every robot–ground contact
        let mut pen = vec![0.0f64; n];
        for c in &replay.ground {
            pen[c.frame] = pen[c.frame].max(-c.dist_m * 1000.0);
        }
        let pen_frames: Vec<f64> = pen.iter().copied().filter(|p| *p > 0.0).collect();

        // --- stance feet: slow lowest point and within the band of the lower foot
        let mut gaps = Vec::new();
        for f in 0..n {
            let low = sides.iter().map(|s| lowest[s.as_str()][f].0).fold(f64::INFINITY, f64::min);
            for side in sides {
                let (h, i) = lowest[side.as_str()][f];
                let (a, b) = if f == 0 { (0, 1.min(n - 1)) } else { (f - 1, f) };
                let speed = if a == b { 0.0 } else { (world_point(side, b, i) - world_point(side, a, i)).norm() * fps };
                if speed < cfg.stance_speed_m_per_s && h <= low + cfg.stance_height_band_m {
                    gaps.push(h * 1000.0);
                }
            }
        }
        let gap_samples = gaps.len();
        let gap_median = crate::body::median(&mut gaps);

        // --- joint limits and speeds (the robot config's official limits)
        let mut lim = LimitViolations {
            count: 0,
            max_rad: 0.0,
            limits: format!("{:?} ({})", self.robot.limits.source, self.robot.model.urdf).to_lowercase(),
            by_joint: BTreeMap::new(),
        };
        let mut margin = MinOnly { min: f64::INFINITY, joint: String::new(), frame: 0 };
        let mut vel_count = 0;
        let mut over_cap = 0;
        let mut max_speed = 0.0f64;
        let mut margin_per_joint = vec![vec![0.0; n]; self.model.joints.len()];
        for f in 0..n {
            let mut frame_over = false;
            for (j, joint) in self.model.joints.iter().enumerate() {
                let q = motion.q[f][j];
                let excess = (joint.limits.lower_rad - q).max(q - joint.limits.upper_rad).max(0.0);
                let m = (q - joint.limits.lower_rad).min(joint.limits.upper_rad - q);
                margin_per_joint[j][f] = m;
                if m < margin.min {
                    margin = MinOnly { min: m, joint: joint.name.clone(), frame: f };
                }
                if excess > 1e-6 {
                    lim.count += 1;
                    *lim.by_joint.entry(joint.name.clone()).or_default() += 1;
                }
                lim.max_rad = lim.max_rad.max(excess);
                if f > 0 {
                    let speed = (q - motion.q[f - 1][j]).abs() * fps;
                    max_speed = max_speed.max(speed);
                    if speed > joint.limits.velocity_rad_per_s {
                        vel_count += 1;
                    }
                    if speed > cfg.joint_speed_cap_rad_s {
                        frame_over = true;
                    }
                }
            }
            if frame_over {
                over_cap += 1;
            }
        }

        // --- self-collision beyond the margin, structural pairs excluded
        let structural: BTreeSet<(usize, usize)> = self.mujoco.structural_pairs.iter().copied().collect();
        let mut sc_frames = BTreeSet::new();
        let mut sc_pairs = BTreeSet::new();
        let mut sc_depth = 0.0f64;
        for c in &replay.self_contacts {
            if c.dist_m < -cfg.self_collision_margin_m && !structural.contains(&(c.geom_a, c.geom_b)) {
                sc_frames.insert(c.frame);
                sc_pairs.insert(format!("{} / {}", self.mujoco.geom_names[c.geom_a], self.mujoco.geom_names[c.geom_b]));
                sc_depth = sc_depth.max(-c.dist_m * 1000.0);
            }
        }

        // --- jitter: third difference of every link origin × fps³
        let mut jit = Vec::new();
        for f in 3..n {
            for l in 0..links[f].len() {
                let p = |k: usize| links[k][l].translation.vector;
                jit.push((p(f) - 3.0 * p(f - 1) + 3.0 * p(f - 2) - p(f - 3)).norm() * fps.powi(3));
            }
        }

        // --- continuity: peak accelerations of the pelvis and of every link
        let root_link = self.model.links.iter().position(|l| l.name == self.robot.model.root_link).unwrap_or(0);
        let pelvis_acceleration_g = acceleration_peak(links, fps, &[root_link], cfg.max_pelvis_acceleration_g, &self.model);
        let all_links: Vec<usize> = (0..self.model.links.len()).collect();
        let link_acceleration_g = acceleration_peak(links, fps, &all_links, cfg.max_link_acceleration_g, &self.model);

        // --- rollouts
        let weight = assisted.mass_kg * G;
        let mm = |v: &[f64]| v.iter().map(|x| x * 1000.0).collect::<Vec<_>>();
        let body_mm = mm(&assisted.body_err_m);
        let free_mm = mm(&free.body_err_m);
        let mut rmse = BTreeMap::new();
        for (j, name) in self.robot.joints.iter().enumerate() {
            let v: Vec<f64> = assisted.joint_err_rad.iter().map(|e| e[j] * e[j]).collect();
            rmse.insert(name.clone(), mean(&v).sqrt());
        }
        let phc = free.body_err_m.iter().all(|e| *e < 0.5);
        let bm = free.anchor_height_err_m.iter().all(|e| *e <= 0.25)
            && free.gravity_diff.iter().all(|e| *e <= 0.8)
            && free.ee_height_err_m.iter().all(|e| *e <= 0.25);
        let force_frac: Vec<f64> = assisted.assist_force_n.iter().map(|x| x / weight).collect();
        let torque_frac: Vec<f64> = assisted.assist_torque_nm.iter().map(|x| x / weight).collect();
        let free_s = match free.fell_at_frame {
            Some(f) => f as f64 / fps,
            None => motion.duration_s(),
        };

        // --- two engines
        let mut agree = 0usize;
        let mut total = 0usize;
        let mut depth_diff = 0.0f64;
        let mut disagreements = Vec::new();
        for side in sides {
            let (dm, dr) = (&replay.foot_dist_m[side], &rapier[side]);
            for f in 0..n {
                total += 1;
                let (cm, cr) = (dm[f] <= tol, dr[f] <= tol);
                if cm == cr {
                    agree += 1;
                    if cm {
                        depth_diff = depth_diff.max((dm[f] - dr[f]).abs() * 1000.0);
                    }
                } else {
                    let fin = |x: f64| if x.is_finite() { Some(x * 1000.0) } else { None };
                    disagreements.push(Disagreement { frame: f, foot: side.clone(), mujoco_mm: fin(dm[f]), rapier_mm: fin(dr[f]) });
                }
            }
        }

        let series = TrackSeries {
            fps,
            foot_height_m: sides.iter().map(|s| (s.clone(), lowest[s.as_str()].iter().map(|(h, _)| *h).collect())).collect(),
            sliding_mm: sliding_per_frame,
            penetration_mm: pen.clone(),
            joint_margin_rad: self.model.joints.iter().map(|j| j.name.clone()).zip(margin_per_joint).collect(),
            pelvis_acceleration_g: acceleration_curve(links, fps, root_link),
            assist_force_fraction: force_frac.clone(),
            tracking_error_mm: body_mm.clone(),
            mujoco_contact: sides.iter().map(|s| (s.clone(), replay.foot_dist_m[s].iter().map(|d| *d <= tol).collect())).collect(),
            rapier_contact: sides.iter().map(|s| (s.clone(), rapier[s].iter().map(|d| *d <= tol).collect())).collect(),
        };
        let metrics = TrackMetrics {
            foot_sliding_mm_per_frame: MeanP95 { mean: mean(&sliding), p95: percentile(&sliding, 95.0) },
            foot_sliding_fraction: if sliding.is_empty() { 0.0 } else { sliding_over as f64 / sliding.len() as f64 },
            foot_contact_frames: contact_frames,
            penetration_mm: MaxMean { max: max(&pen), mean: mean(&pen_frames) },
            penetration_fraction: pen.iter().filter(|p| **p > cfg.penetration_threshold_mm).count() as f64 / n as f64,
            stance_ground_gap_mm: Median { median: gap_median, samples: gap_samples },
            joint_limit_violations: lim,
            joint_limit_margin_rad: margin,
            joint_velocity_violations: Count { count: vel_count },
            joint_speed_over_cap_frames: over_cap,
            max_joint_speed_rad_s: max_speed,
            self_collision_frames: sc_frames.len(),
            self_collision_pairs: sc_pairs.into_iter().collect(),
            self_collision_max_depth_mm: sc_depth,
            jitter_m_per_s3: mean(&jit),
            pelvis_acceleration_g,
            link_acceleration_g,
            tracking_error_mm: MeanMax { mean: mean(&body_mm), max: max(&body_mm) },
            joint_rmse_rad: rmse,
            tracking_success: TrackingSuccess { phc, beyondmimic: bm },
            free_tracking_error_mm: MeanMax { mean: mean(&free_mm), max: max(&free_mm) },
            assist_force_fraction_of_weight: MeanMax { mean: mean(&force_frac), max: max(&force_frac) },
            assist_force_frames_over_peak_limit: force_frac.iter().enumerate().filter(|(_, x)| **x > cfg.max_assist_peak_fraction).map(|(f, _)| f).collect(),
            assist_torque_fraction_of_weight_m: MeanMax { mean: mean(&torque_frac), max: max(&torque_frac) },
            free_rollout_s: free_s,
            free_rollout_fell: free.fell_at_frame.is_some(),
            rapier_foot_sliding_mm_per_frame: MeanP95 { mean: mean(&rapier_sliding), p95: percentile(&rapier_sliding, 95.0) },
            rapier_foot_penetration_mm: MaxOnly { max: rapier_pen },
            rapier_contact_agreement: if total == 0 { 1.0 } else { agree as f64 / total as f64 },
            rapier_depth_diff_mm: MaxOnly { max: depth_diff },
            rapier_disagreements: disagreements,
        };
        Ok((metrics, series))
    }
}

/// |p(t+1) − 2p(t) + p(t−1)|·fps²/g of one link's origin per frame (0 at both ends).
fn acceleration_curve(links: &[Vec<Isometry3<f64>>], fps: f64, link: usize) -> Vec<f64> {
    let n = links.len();
    (0..n)
        .map(|f| {
            if f == 0 || f + 1 >= n {
                return 0.0;
            }
            let p = |k: usize| links[k][link].translation.vector;
            (p(f + 1) - 2.0 * p(f) + p(f - 1)).norm() * fps * fps / G
        })
        .collect()
}

/// The largest |p(t+1) − 2p(t) + p(t−1)|·fps²/g over the given links' origins, and the
/// frames where any of them exceeds `limit_g`.
fn acceleration_peak(links: &[Vec<Isometry3<f64>>], fps: f64, which: &[usize], limit_g: f64, model: &RobotModel) -> AccelerationPeak {
    let mut peak = AccelerationPeak { max: 0.0, link: String::new(), frame: 0, frames_over_limit: Vec::new() };
    for f in 1..links.len().saturating_sub(1) {
        let mut over = false;
        for &l in which {
            let p = |k: usize| links[k][l].translation.vector;
            let a = (p(f + 1) - 2.0 * p(f) + p(f - 1)).norm() * fps * fps / G;
            over |= a > limit_g;
            if a > peak.max {
                peak = AccelerationPeak { max: a, link: model.links[l].name.clone(), frame: f, frames_over_limit: std::mem::take(&mut peak.frames_over_limit) };
            }
        }
        if over {
            peak.frames_over_limit.push(f);
        }
    }
    peak
}

fn check_motion(motion: &RobotMotion, dof: usize) -> Result<(), ValidateError> {
    if motion.n_frames() < 2 {
        return Err(ValidateError::Input { reason: format!("the motion has {} frame(s); validation needs at least 2", motion.n_frames()) });
    }
    if !(motion.fps.is_finite() && motion.fps > 0.0) {
        return Err(ValidateError::Input { reason: format!("fps {} must be positive", motion.fps) });
    }
    for (f, q) in motion.q.iter().enumerate() {
        if q.len() != dof {
            return Err(ValidateError::Input { reason: format!("frame {f} has {} joint values, the robot has {dof}", q.len()) });
        }
        if q.iter().chain(motion.root_in_world[f].iter()).any(|v| !v.is_finite()) {
            return Err(ValidateError::Input { reason: format!("frame {f} has a non-finite value") });
        }
    }
    Ok(())
}

/// Pass/fail against the configured thresholds (docs/metrics.md, "Verdict").
pub fn verdict(m: &TrackMetrics, cfg: &ValidateSection) -> Verdict {
    let failed: Vec<FailedCheck> = checks(m, cfg).into_iter().filter(|c| c.value > c.limit).collect();
    Verdict { pass: failed.is_empty(), failed }
}

/// Every threshold the verdict judges, passed or not, in the verdict's order: value against its
/// limit (fails when value > limit) and, for the per-frame checks, the frames over it.
pub fn checks(m: &TrackMetrics, cfg: &ValidateSection) -> Vec<FailedCheck> {
    let mut all = Vec::new();
    let mut check_frames = |metric: &str, value: f64, limit: f64, frames: &[usize]| {
        all.push(FailedCheck { metric: metric.into(), value, limit, frames: frames.to_vec() });
    };
    check_frames("pelvis_acceleration_g.max", m.pelvis_acceleration_g.max, cfg.max_pelvis_acceleration_g, &m.pelvis_acceleration_g.frames_over_limit);
    check_frames("link_acceleration_g.max", m.link_acceleration_g.max, cfg.max_link_acceleration_g, &m.link_acceleration_g.frames_over_limit);
    check_frames("assist_force_fraction_of_weight.max", m.assist_force_fraction_of_weight.max, cfg.max_assist_peak_fraction, &m.assist_force_frames_over_peak_limit);
    let mut check = |metric: &str, value: f64, limit: f64| check_frames(metric, value, limit, &[]);
    check("foot_sliding_mm_per_frame.p95", m.foot_sliding_mm_per_frame.p95, cfg.max_sliding_p95_mm);
    check("penetration_mm.max", m.penetration_mm.max, cfg.max_penetration_mm);
    if let Some(g) = m.stance_ground_gap_mm.median {
        check("|stance_ground_gap_mm.median|", g.abs(), cfg.max_stance_gap_mm);
    }
    check("joint_limit_violations.count", m.joint_limit_violations.count as f64, cfg.max_joint_limit_violations as f64);
    check("self_collision_frames", m.self_collision_frames as f64, cfg.max_self_collision_frames as f64);
    check("assist_force_fraction_of_weight.mean", m.assist_force_fraction_of_weight.mean, cfg.max_assist_mean_fraction);
    all
}

/// The default standing pose, feet flat with the lowest sole point at z = 0.
pub fn standing_motion(v: &Validator, fps: f64, n_frames: usize) -> Result<RobotMotion, ValidateError> {
    let q = v.robot.standing_q()?;
    let root = Isometry3::translation(0.0, 0.0, 1.0);
    let links = v.model.forward_kinematics(&root, &q)?;
    let mut low = f64::INFINITY;
    for (side, link) in &v.foot_links {
        for (p, r) in v.sole_points(side) {
            low = low.min((links[*link] * p).z - r);
        }
    }
    Ok(RobotMotion::constant(fps, n_frames, Isometry3::translation(0.0, 0.0, 1.0 - low), &q))
}
