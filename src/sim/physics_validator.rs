//! The MuJoCo validator through pyo3: kinematic replay (contacts within the tolerance, robot–robot
//! contacts) and PD rollouts (assisted, free), run by `sim/mimic_sim/validator.py`.
//! Boundary: qpos rows [root xyz, root quaternion **wxyz**, 29 joints in MJCF order].

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::SimError;
use super::mujoco_bridge::{call_err, prepare_python};
use crate::config::ValidateSection;
use crate::project::ProjectPaths;
use crate::robot::{RobotConfig, RobotMotion};

/// Shape of one foot collision geom.
#[derive(Debug, Clone)]
pub enum FootShape {
    /// Mesh vertices in the geom frame; MuJoCo collides their convex hull.
    Mesh { vertices: Vec<Point3<f64>> },
    Sphere { radius_m: f64 },
    Capsule { radius_m: f64, half_length_m: f64 },
    Box { half_extents_m: Vector3<f64> },
}

/// A foot collision geom placed in its foot body's frame.
#[derive(Debug, Clone)]
pub struct FootGeom {
    pub side: String,
    pub geom: String,
    pub foot_body: String,
    pub foot_from_geom: Isometry3<f64>,
    pub shape: FootShape,
}

/// One contact MuJoCo reported (signed distance: negative = penetration).
#[derive(Debug, Clone, Copy)]
pub struct Contact {
    pub frame: usize,
    pub geom_a: usize,
    pub geom_b: usize,
    pub dist_m: f64,
}

/// What the kinematic replay measured.
#[derive(Debug, Clone)]
pub struct Replay {
    /// Robot–ground contacts within the tolerance (`geom_b` is the ground).
    pub ground: Vec<Contact>,
    /// Robot–robot contacts within the tolerance (MuJoCo omits parent–child pairs).
    pub self_contacts: Vec<Contact>,
    /// Per foot side, per frame: closest signed distance to the ground (+∞ beyond the tolerance).
    pub foot_dist_m: BTreeMap<String, Vec<f64>>,
}

/// What one rollout measured, per frame run.
#[derive(Debug, Clone, Default)]
pub struct Rollout {
    pub body_err_m: Vec<f64>,
    pub joint_err_rad: Vec<Vec<f64>>,
    pub assist_force_n: Vec<f64>,
    pub assist_torque_nm: Vec<f64>,
    pub pelvis_z_m: Vec<f64>,
    pub pelvis_err_m: Vec<f64>,
    pub anchor_height_err_m: Vec<f64>,
    pub gravity_diff: Vec<f64>,
    pub ee_height_err_m: Vec<f64>,
    pub fell_at_frame: Option<usize>,
    pub physics_dt_s: f64,
    pub mass_kg: f64,
}

/// PD gains of one joint as the rollout used them.
#[derive(Debug, Clone, serde::Serialize)]
pub struct JointGains {
    pub joint: String,
    pub kp_nm_per_rad: f64,
    pub kd_nm_s_per_rad: f64,
    pub armature_kg_m2: f64,
    pub torque_limit_nm: f64,
}

pub struct MujocoValidator {
    inner: Py<PyAny>,
    pub geom_names: Vec<String>,
    pub body_names: Vec<String>,
    /// Robot geom pairs overlapping in the zero pose (excluded from self-collision).
    pub structural_pairs: Vec<(usize, usize)>,
    pub gains: Vec<JointGains>,
    pub feet: Vec<FootGeom>,
}

fn extract<'py, T: for<'a> pyo3::FromPyObject<'a, 'py>>(obj: &Bound<'py, PyAny>, key: &str, call: &str) -> Result<T, SimError> {
    obj.get_item(key)
        .and_then(|v| v.extract::<T>().map_err(Into::into))
        .map_err(|e| SimError::Call { call: call.to_string(), reason: format!("{key}: {e}") })
}

impl MujocoValidator {
    pub fn open(paths: &ProjectPaths, robot: &RobotConfig, cfg: &ValidateSection) -> Result<Self, SimError> {
        let mjcf = robot.mjcf_path();
        if !mjcf.is_file() {
            return Err(SimError::ModelMissing { path: mjcf });
        }
        let mut pd_joints = Vec::new();
        for j in &robot.joints {
            let a = robot.physics.armature_of(j).ok_or_else(|| SimError::Config {
                reason: format!("joint '{j}' has no motor group in robot.toml [physics].motors"),
            })?;
            pd_joints.push((j.clone(), a));
        }
        Python::attach(|py| {
            prepare_python(py, paths)?;
            let module = py.import("mimic_sim").map_err(call_err("import mimic_sim"))?;
            let pd = PyList::empty(py);
            for (j, a) in &pd_joints {
                let d = PyDict::new(py);
                d.set_item("joint", j).and_then(|_| d.set_item("armature", a)).map_err(call_err("pd"))?;
                pd.append(d).map_err(call_err("pd"))?;
            }
            let foot_geoms = PyDict::new(py);
            let foot_bodies = PyDict::new(py);
            for f in &robot.feet {
                let mut names = vec![f.mesh_geom.clone()];
                names.extend(f.sole_spheres.iter().map(|s| s.body.clone()));
                foot_geoms.set_item(&f.side, names).map_err(call_err("feet"))?;
                foot_bodies.set_item(&f.side, &f.body).map_err(call_err("feet"))?;
            }
            let v = module
                .call_method1(
                    "load_validator",
                    (
                        mjcf.to_string_lossy().to_string(),
                        pd,
                        cfg.pd_saturation_rad,
                        cfg.pd_damping_ratio,
                        foot_geoms,
                        foot_bodies,
                        cfg.contact_tolerance_m,
                        cfg.physics_hz,
                        robot.physics.ground_geom.clone(),
                    ),
                )
                .map_err(|e| SimError::ModelLoad { path: mjcf.clone(), reason: e.to_string() })?;
            let geom_names: Vec<String> = v.call_method0("geom_names").and_then(|r| r.extract()).map_err(call_err("geom_names"))?;
            let body_names: Vec<String> = v.call_method0("body_names").and_then(|r| r.extract()).map_err(call_err("body_names"))?;
            let pairs: Vec<Vec<usize>> = v.getattr("structural_pairs").and_then(|r| r.extract()).map_err(call_err("structural_pairs"))?;
            let mut gains = Vec::new();
            for g in v.call_method0("gains").map_err(call_err("gains"))?.try_iter().map_err(call_err("gains"))? {
                let g = g.map_err(call_err("gains"))?;
                gains.push(JointGains {
                    joint: extract(&g, "joint", "gains")?,
                    kp_nm_per_rad: extract(&g, "kp", "gains")?,
                    kd_nm_s_per_rad: extract(&g, "kd", "gains")?,
                    armature_kg_m2: extract(&g, "armature", "gains")?,
                    torque_limit_nm: extract(&g, "force_hi", "gains")?,
                });
            }
            let mut feet = Vec::new();
            for g in v.call_method0("geometry").map_err(call_err("geometry"))?.try_iter().map_err(call_err("geometry"))? {
                let g = g.map_err(call_err("geometry"))?;
                let kind: i32 = extract(&g, "type", "geometry")?;
                let size: Vec<f64> = extract(&g, "size", "geometry")?;
                let pos: Vec<f64> = extract(&g, "pos_in_foot", "geometry")?;
                let quat: Vec<f64> = extract(&g, "quat_in_foot_wxyz", "geometry")?;
                let verts: Vec<f64> = extract(&g, "vertices", "geometry")?;
                let geom: String = extract(&g, "geom", "geometry")?;
                // mjtGeom: 2 sphere, 3 capsule, 6 box, 7 mesh
                let shape = match kind {
                    2 => FootShape::Sphere { radius_m: size[0] },
                    3 => FootShape::Capsule { radius_m: size[0], half_length_m: size[1] },
                    6 => FootShape::Box { half_extents_m: Vector3::new(size[0], size[1], size[2]) },
                    7 => FootShape::Mesh { vertices: verts.chunks_exact(3).map(|c| Point3::new(c[0], c[1], c[2])).collect() },
                    other => return Err(SimError::Config { reason: format!("foot geom '{geom}' has MuJoCo type {other}; supported: sphere, capsule, box, mesh") }),
                };
                feet.push(FootGeom {
                    side: extract(&g, "side", "geometry")?,
                    geom,
                    foot_body: extract(&g, "foot_body", "geometry")?,
                    foot_from_geom: Isometry3::from_parts(
                        Translation3::new(pos[0], pos[1], pos[2]),
                        UnitQuaternion::from_quaternion(Quaternion::new(quat[0], quat[1], quat[2], quat[3])),
                    ),
                    shape,
                });
            }
            Ok(Self {
                inner: v.unbind(),
                geom_names,
                body_names,
                structural_pairs: pairs.into_iter().map(|p| (p[0], p[1])).collect(),
                gains,
                feet,
            })
        })
    }

    fn flat_qpos(motion: &RobotMotion) -> Vec<f64> {
        (0..motion.n_frames()).flat_map(|f| motion.qpos_row(f)).collect()
    }

    pub fn replay(&self, motion: &RobotMotion) -> Result<Replay, SimError> {
        let flat = Self::flat_qpos(motion);
        Python::attach(|py| {
            let r = self.inner.bind(py).call_method1("replay", (flat, motion.n_frames())).map_err(call_err("replay"))?;
            let ground: Vec<Vec<f64>> = extract(&r, "ground", "replay")?;
            let selfc: Vec<Vec<f64>> = extract(&r, "self", "replay")?;
            let foot_dist_m: BTreeMap<String, Vec<f64>> = extract(&r, "foot_dist", "replay")?;
            Ok(Replay {
                ground: ground.iter().filter(|r| r.len() == 3).map(|r| Contact { frame: r[0] as usize, geom_a: r[1] as usize, geom_b: usize::MAX, dist_m: r[2] }).collect(),
                self_contacts: selfc.iter().filter(|r| r.len() == 4).map(|r| Contact { frame: r[0] as usize, geom_a: r[1] as usize, geom_b: r[2] as usize, dist_m: r[3] }).collect(),
                foot_dist_m,
            })
        })
    }

    /// PD rollout; `assisted` adds the pelvis wrench (gains from `cfg.assist_omega_rad_s`).
    pub fn rollout(&self, motion: &RobotMotion, robot: &RobotConfig, cfg: &ValidateSection, assisted: bool) -> Result<Rollout, SimError> {
        let flat = Self::flat_qpos(motion);
        let track: Vec<String> = self.body_names.iter().skip(1).cloned().collect();
        Python::attach(|py| {
            let v = self.inner.bind(py);
            let mass: f64 = v.getattr("mass").and_then(|m| m.extract()).map_err(call_err("mass"))?;
            let w = cfg.assist_omega_rad_s;
            let inertia = mass * 0.25 * 0.25;
            let assist = PyDict::new(py);
            for (k, val) in [("kp_lin", mass * w * w), ("kd_lin", 2.0 * mass * w), ("kp_ang", inertia * w * w), ("kd_ang", 2.0 * inertia * w)] {
                assist.set_item(k, val).map_err(call_err("assist"))?;
            }
            let r = v
                .call_method1(
                    "rollout",
                    (
                        flat,
                        motion.n_frames(),
                        motion.fps,
                        assisted,
                        assist,
                        track,
                        robot.physics.anchor_body.clone(),
                        robot.physics.end_effectors.clone(),
                        cfg.fall_height_m,
                        cfg.fall_distance_m,
                    ),
                )
                .map_err(call_err("rollout"))?;
            let n_joints = robot.joints.len();
            let joint_flat: Vec<f64> = extract(&r, "joint_err", "rollout")?;
            let fell: i64 = extract(&r, "fell_at_frame", "rollout")?;
            Ok(Rollout {
                body_err_m: extract(&r, "body_err", "rollout")?,
                joint_err_rad: joint_flat.chunks_exact(n_joints).map(|c| c.to_vec()).collect(),
                assist_force_n: extract(&r, "assist_force", "rollout")?,
                assist_torque_nm: extract(&r, "assist_torque", "rollout")?,
                pelvis_z_m: extract(&r, "pelvis_z", "rollout")?,
                pelvis_err_m: extract(&r, "pelvis_err", "rollout")?,
                anchor_height_err_m: extract(&r, "anchor_height_err", "rollout")?,
                gravity_diff: extract(&r, "gravity_diff", "rollout")?,
                ee_height_err_m: extract(&r, "ee_height_err", "rollout")?,
                fell_at_frame: usize::try_from(fell).ok(),
                physics_dt_s: extract(&r, "physics_dt_s", "rollout")?,
                mass_kg: extract(&r, "mass_kg", "rollout")?,
            })
        })
    }
}
