//! The pyo3 bridge to MuJoCo. It embeds the Python interpreter mimic was built against,
//! adds the project's `.venv` site-packages and `sim/` to `sys.path` (an embedded interpreter
//! ignores venvs), and drives `mimic_sim.RobotScene`.
//!
//! Boundary convention: qpos = [root xyz (m), root quaternion **wxyz**, joints in MJCF order];
//! body poses come back as [x, y, z, qw, qx, qy, qz] per body.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::SimError;
use crate::project::ProjectPaths;

/// One MuJoCo joint as the compiled model reports it.
#[derive(Debug, Clone)]
pub struct MjJointInfo {
    pub name: String,
    /// mjtJoint: 0 free, 1 ball, 2 slide, 3 hinge.
    pub kind: i32,
    pub qpos_adr: usize,
    pub limited: bool,
    pub range: [f64; 2],
    pub actfrclimited: bool,
    pub actfrcrange: [f64; 2],
}

/// Sizes and names of the compiled MuJoCo model.
#[derive(Debug, Clone)]
pub struct MjModelInfo {
    pub nq: usize,
    pub nv: usize,
    pub nu: usize,
    pub bodies: Vec<String>,
    pub body_mass_kg: Vec<f64>,
    pub joints: Vec<MjJointInfo>,
    pub mujoco_version: String,
}

/// A loaded MuJoCo scene living in the embedded interpreter.
pub struct MujocoBridge {
    scene: Py<PyAny>,
    pub info: MjModelInfo,
    pub mjcf_path: PathBuf,
}

pub(crate) fn call_err(call: &str) -> impl Fn(PyErr) -> SimError + '_ {
    move |e| SimError::Call { call: call.to_string(), reason: e.to_string() }
}

/// Makes the venv and `sim/` importable in the embedded interpreter (idempotent).
pub(crate) fn prepare_python(py: Python<'_>, paths: &ProjectPaths) -> Result<(), SimError> {
    let venv = paths.venv_dir();
    let site_dirs = paths.venv_site_packages();
    if site_dirs.is_empty() {
        return Err(SimError::VenvMissing { path: venv });
    }
    let version = py.version_info();
    let embedded = format!("{}.{}", version.major, version.minor);
    let expected = format!("python{embedded}");
    let matching = site_dirs.iter().find(|p| {
        p.parent().and_then(|d| d.file_name()).map(|n| n.to_string_lossy() == expected).unwrap_or(false)
    });
    let Some(site) = matching else {
        let venv_python = site_dirs[0]
            .parent()
            .and_then(|d| d.file_name())
            .map(|n| n.to_string_lossy().trim_start_matches("python").to_string())
            .unwrap_or_default();
        return Err(SimError::PythonMismatch { venv, venv_python, embedded });
    };
    let site_mod = py.import("site").map_err(call_err("import site"))?;
    let sys = py.import("sys").map_err(call_err("import sys"))?;
    let sys_path = sys.getattr("path").map_err(call_err("sys.path"))?;
    let site_str = site.to_string_lossy().to_string();
    let sim_str = paths.sim_dir().to_string_lossy().to_string();
    let present: Vec<String> = sys_path.extract().map_err(call_err("sys.path"))?;
    if !present.contains(&site_str) {
        site_mod.call_method1("addsitedir", (site_str.as_str(),)).map_err(call_err("site.addsitedir"))?;
    }
    if !present.contains(&sim_str) {
        sys_path.call_method1("insert", (0, sim_str.as_str())).map_err(call_err("sys.path.insert"))?;
    }
    // offscreen rendering runs on the CPU (OSMesa); MuJoCo picks its GL platform on first import
    let environ = py.import("os").and_then(|os| os.getattr("environ")).map_err(call_err("import os"))?;
    for (k, v) in [("MUJOCO_GL", "osmesa"), ("PYOPENGL_PLATFORM", "osmesa")] {
        environ.call_method1("setdefault", (k, v)).map_err(call_err("os.environ"))?;
    }
    py.import("mujoco").map_err(|e| SimError::MujocoMissing { venv: venv.clone(), reason: e.to_string() })?;
    Ok(())
}

impl MujocoBridge {
    /// Loads an MJCF model into a new MuJoCo scene.
    pub fn open(paths: &ProjectPaths, mjcf_path: &Path) -> Result<Self, SimError> {
        if !mjcf_path.is_file() {
            return Err(SimError::ModelMissing { path: mjcf_path.to_path_buf() });
        }
        Python::attach(|py| {
            prepare_python(py, paths)?;
            let module = py.import("mimic_sim").map_err(call_err("import mimic_sim"))?;
            let path_str = mjcf_path.to_string_lossy().to_string();
            let scene = module.call_method1("load_scene", (path_str,)).map_err(|e| SimError::ModelLoad {
                path: mjcf_path.to_path_buf(),
                reason: e.to_string(),
            })?;
            let info = read_info(&scene)?;
            Ok(Self { scene: scene.unbind(), info, mjcf_path: mjcf_path.to_path_buf() })
        })
    }

    /// Index of a body by name; unknown names list the valid ones.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.info.bodies.iter().position(|b| b == name)
    }

    /// mj_forward on each qpos row; returns world_from_body for every body of every row.
    pub fn forward_batch(&self, qpos_rows: &[Vec<f64>]) -> Result<Vec<Vec<Isometry3<f64>>>, SimError> {
        let nbody = self.info.bodies.len();
        Python::attach(|py| {
            let rows: Vec<Vec<f64>> = self
                .scene
                .bind(py)
                .call_method1("forward_batch", (qpos_rows.to_vec(),))
                .and_then(|r| r.extract())
                .map_err(call_err("forward_batch"))?;
            rows.iter()
                .map(|flat| {
                    if flat.len() != nbody * 7 {
                        return Err(SimError::Shape { call: "forward_batch".into(), expected: nbody * 7, got: flat.len() });
                    }
                    Ok(flat.chunks_exact(7).map(pose_from_wxyz).collect())
                })
                .collect()
        })
    }
}

/// [x, y, z, qw, qx, qy, qz] → world_from_body.
fn pose_from_wxyz(v: &[f64]) -> Isometry3<f64> {
    let q = UnitQuaternion::from_quaternion(Quaternion::new(v[3], v[4], v[5], v[6]));
    Isometry3::from_parts(Translation3::new(v[0], v[1], v[2]), q)
}

fn read_info(scene: &Bound<'_, PyAny>) -> Result<MjModelInfo, SimError> {
    let err = call_err("info");
    let info = scene.call_method0("info").map_err(&err)?;
    let info = info.cast::<PyDict>().map_err(|e| SimError::Call { call: "info".into(), reason: e.to_string() })?;
    let get = |key: &str| -> Result<Bound<'_, PyAny>, SimError> {
        info.get_item(key)
            .map_err(&err)?
            .ok_or_else(|| SimError::Call { call: "info".into(), reason: format!("missing key {key}") })
    };
    let mut joints = Vec::new();
    for item in get("joints")?.try_iter().map_err(&err)? {
        let j = item.map_err(&err)?;
        let field = |k: &str| j.get_item(k).map_err(&err);
        let range: Vec<f64> = field("range")?.extract().map_err(&err)?;
        let frc: Vec<f64> = field("actfrcrange")?.extract().map_err(&err)?;
        joints.push(MjJointInfo {
            name: field("name")?.extract().map_err(&err)?,
            kind: field("type")?.extract().map_err(&err)?,
            qpos_adr: field("qpos_adr")?.extract().map_err(&err)?,
            limited: field("limited")?.extract().map_err(&err)?,
            range: [range[0], range[1]],
            actfrclimited: field("actfrclimited")?.extract().map_err(&err)?,
            actfrcrange: [frc[0], frc[1]],
        });
    }
    Ok(MjModelInfo {
        nq: get("nq")?.extract().map_err(&err)?,
        nv: get("nv")?.extract().map_err(&err)?,
        nu: get("nu")?.extract().map_err(&err)?,
        bodies: get("bodies")?.extract().map_err(&err)?,
        body_mass_kg: get("body_mass")?.extract().map_err(&err)?,
        joints,
        mujoco_version: get("mujoco_version")?.extract().map_err(&err)?,
    })
}
