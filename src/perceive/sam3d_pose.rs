//! The `sam3d` backend: SAM 3D Body (facebookresearch/sam-3d-body) run per frame through the
//! pyo3 bridge where it is installed (a CUDA GPU, the package, its checkpoint). Each person's
//! 3DB dict is checked against the schema (FACTS §1) and kept: `detections` is the real 3DB
//! sequence (`mimic.sam3d_sequence`), written beside the observations.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use pyo3::prelude::*;
use pyo3::types::PyBytes;

use super::{KeypointSet, PerceiveError, PersonObservation, PoseBackend};
use crate::config::PerceiveSection;
use crate::io::np_array::NpArray;
use crate::io::{Sam3dDetection, Sam3dPerson, VideoFrame};
use crate::project::ProjectPaths;
use crate::sim::prepare_python;

const REPO: &str = "https://github.com/facebookresearch/sam-3d-body";

pub struct Sam3dPose {
    estimator: Py<PyAny>,
    video: PathBuf,
    /// Every detection so far, in the 3DB schema.
    pub detections: Vec<Sam3dDetection>,
}

/// A configured file that must exist, or the error naming the key and where to get it.
fn required_file(value: &str, key: &str, what: &str) -> Result<PathBuf, PerceiveError> {
    let missing = |m: String| PerceiveError::Sam3dMissing {
        missing: m,
        fix: format!("download SAM 3D Body's checkpoint (model.ckpt and assets/mhr_model.pt; {REPO}#getting-started) and pass --set perceive.{key}=PATH"),
    };
    if value.is_empty() {
        return Err(missing(format!("{what} (perceive.{key} is not set)")));
    }
    let path = PathBuf::from(value);
    if !path.is_file() {
        return Err(missing(format!("{what} at {} (no such file)", path.display())));
    }
    Ok(path)
}

impl Sam3dPose {
    /// Checks every piece (files first, then PyTorch, the GPU and the package) and loads the model.
    pub fn open(paths: &ProjectPaths, cfg: &PerceiveSection, video: PathBuf) -> Result<Self, PerceiveError> {
        let checkpoint = required_file(&cfg.sam3d_checkpoint, "sam3d_checkpoint", "SAM 3D Body's checkpoint")?;
        let mhr = required_file(&cfg.sam3d_mhr_path, "sam3d_mhr_path", "the MHR model file")?;
        let estimator = Python::attach(|py| -> Result<Py<PyAny>, PerceiveError> {
            prepare_python(py, paths)?;
            if !cfg.sam3d_python_path.is_empty() {
                let sys_path = py.import("sys").and_then(|s| s.getattr("path")).map_err(|e| call("sys.path", e))?;
                sys_path.call_method1("insert", (0, cfg.sam3d_python_path.as_str())).map_err(|e| call("sys.path.insert", e))?;
            }
            let module = py.import("mimic_pose.sam3d").map_err(|e| call("import mimic_pose.sam3d", e))?;
            let built = module.getattr("Sam3dEstimator").and_then(|c| c.call1((path_str(&checkpoint), path_str(&mhr))));
            built.map(Bound::unbind).map_err(|e| {
                let missing_piece = module.getattr("MissingPiece").ok();
                match missing_piece {
                    Some(cls) if e.is_instance(py, &cls) => {
                        let v = e.value(py);
                        let field = |n: &str| v.getattr(n).and_then(|x| x.extract::<String>()).unwrap_or_default();
                        PerceiveError::Sam3dMissing { missing: field("missing"), fix: field("fix") }
                    }
                    _ => call("SAM 3D Body model load", e),
                }
            })
        })?;
        Ok(Self { estimator, video, detections: Vec::new() })
    }
}

fn path_str(p: &Path) -> String {
    p.to_string_lossy().to_string()
}

fn call(what: &str, e: PyErr) -> PerceiveError {
    PerceiveError::Python(crate::sim::SimError::Call { call: what.to_string(), reason: e.to_string() })
}

/// A 3DB person as an observation: MHR70 keypoints in the camera (stored + `pred_cam_t`), its
/// 2D keypoints (confidence 1: 3DB gives none) and box.
pub fn observation_from_sam3d(person: &Sam3dPerson) -> PersonObservation {
    let t = person.cam_t();
    let b = person.get("bbox");
    let k2 = person.get("pred_keypoints_2d");
    PersonObservation {
        bbox: crate::track::PixelBox { x1: b[0], y1: b[1], x2: b[2], y2: b[3] },
        score: 1.0,
        keypoints_px: k2.chunks_exact(2).map(|c| nalgebra::Vector2::new(c[0], c[1])).collect(),
        keypoint_confidence: vec![1.0; k2.len() / 2],
        keypoints_in_camera: person.points("pred_keypoints_3d").into_iter().map(|p| p + t).collect(),
        placement_rms_px: 0.0,
        track_id: None,
    }
}

impl PoseBackend for Sam3dPose {
    fn name(&self) -> &'static str {
        "sam3d"
    }

    fn keypoint_set(&self) -> KeypointSet {
        KeypointSet::Mhr70
    }

    fn observe(&mut self, frame: &VideoFrame) -> Result<Vec<PersonObservation>, PerceiveError> {
        let fail = |reason: String| PerceiveError::Frame { video: self.video.clone(), frame: frame.index, backend: "sam3d".into(), reason };
        type PersonArrays = BTreeMap<String, (Vec<usize>, Vec<f64>)>;
        let people: Vec<PersonArrays> = Python::attach(|py| {
            let rgb = PyBytes::new(py, &frame.rgb);
            self.estimator.bind(py).call_method1("detect", (rgb, frame.width, frame.height)).and_then(|r| r.extract())
        })
        .map_err(|e| fail(e.to_string()))?;
        let mut out = Vec::with_capacity(people.len());
        for (i, dict) in people.into_iter().enumerate() {
            let arrays = dict.into_iter().map(|(k, (shape, data))| (k, NpArray::new(shape, data))).collect();
            let person = Sam3dPerson::from_arrays(arrays, &self.video, Some(frame.index)).map_err(|e| fail(e.to_string()))?;
            out.push(observation_from_sam3d(&person));
            self.detections.push(Sam3dDetection { frame_index: frame.index, time_s: frame.time_s, person_index: i, track_id: None, person });
        }
        Ok(out)
    }
}
