//! Offscreen MuJoCo renders of a robot motion (OSMesa on CPU, `sim/mimic_sim/render.py`), for
//! the preview video. Frames come back as RGB24 images; qpos quaternion order wxyz.

use image::RgbImage;
use pyo3::prelude::*;

use super::SimError;
use super::mujoco_bridge::call_err;
use crate::project::ProjectPaths;
use crate::robot::{RobotConfig, RobotMotion};

/// Renders chosen frames of a robot motion with a camera that follows the root.
pub struct MotionRenderer {
    pub width_px: u32,
    pub height_px: u32,
    /// The camera's viewing direction: azimuth in the ground plane from +x, elevation (negative =
    /// looking down), as MuJoCo's free camera takes them (degrees).
    pub azimuth_deg: f64,
    pub elevation_deg: f64,
}

impl MotionRenderer {
    /// A renderer looking along `forward` (world, Z up).
    pub fn looking_along(width_px: u32, height_px: u32, forward: nalgebra::Vector3<f64>) -> Self {
        let f = forward.normalize();
        Self { width_px, height_px, azimuth_deg: f.y.atan2(f.x).to_degrees(), elevation_deg: f.z.clamp(-1.0, 1.0).asin().to_degrees() }
    }
}

impl MotionRenderer {
    /// Renders `frames` of `motion` (indices into it), one image each.
    pub fn render(&self, paths: &ProjectPaths, robot: &RobotConfig, motion: &RobotMotion, frames: &[usize]) -> Result<Vec<RgbImage>, SimError> {
        let mjcf = robot.mjcf_path();
        if !mjcf.is_file() {
            return Err(SimError::ModelMissing { path: mjcf });
        }
        let flat: Vec<f64> = frames.iter().flat_map(|&f| motion.qpos_row(f)).collect();
        let (w, h) = (self.width_px, self.height_px);
        let bytes: Vec<u8> = Python::attach(|py| {
            super::prepare_python(py, paths)?;
            let module = py.import("mimic_sim.render").map_err(call_err("import mimic_sim.render"))?;
            module
                .call_method1("render_motion", (mjcf.to_string_lossy().to_string(), flat, frames.len(), w, h, 3.0, self.elevation_deg, self.azimuth_deg))
                .and_then(|b| b.extract::<Vec<u8>>())
                .map_err(call_err("render_motion"))
        })?;
        let size = (w * h * 3) as usize;
        if bytes.len() != size * frames.len() {
            return Err(SimError::Call { call: "render_motion".into(), reason: format!("{} bytes for {} frames of {w}×{h}", bytes.len(), frames.len()) });
        }
        Ok(bytes.chunks_exact(size).map(|c| RgbImage::from_raw(w, h, c.to_vec()).expect("size checked")).collect())
    }
}

/// Versions of the embedded Python side (interpreter, mujoco, numpy, mediapipe), for reports.
pub fn python_versions(paths: &ProjectPaths) -> Result<std::collections::BTreeMap<String, String>, SimError> {
    Python::attach(|py| {
        super::prepare_python(py, paths)?;
        py.import("mimic_sim").and_then(|m| m.call_method0("versions")).and_then(|v| v.extract()).map_err(call_err("mimic_sim.versions"))
    })
}
