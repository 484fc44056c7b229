//! SAM 3D Body (3DB) outputs: the per-person dict (FACTS §1) and mimic's sequence file for a
//! video's worth of them (docs/formats.md, `mimic.sam3d_sequence` version 1).
//!
//! Frames (FACTS §1): the stored positions (keypoints, joints, vertices) are already in the
//! flipped body frame, so camera point = p + pred_cam_t, camera frame OpenCV (x right, y down,
//! z forward). `pred_global_rots` are unflipped: the camera-frame rotation is F·R with
//! F = diag(1, −1, −1).

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use super::np_array::{NpArray, open_npz, read_npz_all, write_npz_file};
use super::IoError;
use crate::body::{HumanMotion, mhr};

/// One key of the per-person schema: name, shape, and whether 3DB always writes it.
pub struct KeySpec {
    pub name: &'static str,
    pub shape: &'static [usize],
    pub required: bool,
}

/// The per-person output schema of 3DB (FACTS §1).
pub const PERSON_KEYS: [KeySpec; 18] = [
    KeySpec { name: "bbox", shape: &[4], required: true },
    KeySpec { name: "focal_length", shape: &[], required: false },
    KeySpec { name: "pred_cam_t", shape: &[3], required: true },
    KeySpec { name: "pred_keypoints_3d", shape: &[70, 3], required: true },
    KeySpec { name: "pred_keypoints_2d", shape: &[70, 2], required: true },
    KeySpec { name: "pred_joint_coords", shape: &[127, 3], required: true },
    KeySpec { name: "pred_global_rots", shape: &[127, 3, 3], required: true },
    KeySpec { name: "pred_vertices", shape: &[18439, 3], required: false },
    KeySpec { name: "global_rot", shape: &[3], required: true },
    KeySpec { name: "body_pose_params", shape: &[133], required: true },
    KeySpec { name: "hand_pose_params", shape: &[108], required: true },
    KeySpec { name: "shape_params", shape: &[45], required: true },
    KeySpec { name: "scale_params", shape: &[28], required: true },
    KeySpec { name: "expr_params", shape: &[72], required: true },
    KeySpec { name: "mhr_model_params", shape: &[204], required: true },
    KeySpec { name: "pred_pose_raw", shape: &[266], required: false },
    KeySpec { name: "lhand_bbox", shape: &[4], required: false },
    KeySpec { name: "rhand_bbox", shape: &[4], required: false },
];

/// Keys allowed beside the schema: the optional person mask (any shape).
const FREE_SHAPE_KEYS: [&str; 1] = ["mask"];

fn spec(name: &str) -> Option<&'static KeySpec> {
    PERSON_KEYS.iter().find(|k| k.name == name)
}

fn valid_keys() -> String {
    PERSON_KEYS.iter().map(|k| k.name).chain(FREE_SHAPE_KEYS).collect::<Vec<_>>().join(", ")
}

/// One person's 3DB output, validated against the schema.
#[derive(Debug, Clone, PartialEq)]
pub struct Sam3dPerson {
    pub arrays: BTreeMap<String, NpArray>,
}

impl Sam3dPerson {
    /// Validates keys, shapes and finiteness; `path` and `frame` name the source in errors.
    pub fn from_arrays(arrays: BTreeMap<String, NpArray>, path: &Path, frame: Option<usize>) -> Result<Self, IoError> {
        let at = |key: &str, reason: String| match frame {
            Some(f) => IoError::Frame { path: path.to_path_buf(), frame: f, reason: format!("key '{key}': {reason}") },
            None => IoError::Key { path: path.to_path_buf(), key: key.to_string(), reason },
        };
        for (name, arr) in &arrays {
            match spec(name) {
                Some(s) => {
                    if arr.shape != s.shape && !(s.shape.is_empty() && arr.data.len() == 1) {
                        return Err(at(name, format!("shape {:?}, expected {:?}", arr.shape, s.shape)));
                    }
                }
                None if FREE_SHAPE_KEYS.contains(&name.as_str()) => {}
                None => return Err(at(name, format!("unknown key; valid keys: {}", valid_keys()))),
            }
            if name != "mask" {
                if let Some(i) = arr.data.iter().position(|v| !v.is_finite()) {
                    return Err(at(name, format!("value {i} is not finite ({})", arr.data[i])));
                }
            }
        }
        if let Some(missing) = PERSON_KEYS.iter().find(|k| k.required && !arrays.contains_key(k.name)) {
            return Err(at(missing.name, "required key is missing".into()));
        }
        Ok(Self { arrays })
    }

    /// Reads one person saved with `np.savez(**person)`.
    pub fn read_npz(path: &Path) -> Result<Self, IoError> {
        let mut npz = open_npz(path)?;
        let arrays = read_npz_all(&mut npz, path)?.into_iter().collect();
        Self::from_arrays(arrays, path, None)
    }

    pub fn get(&self, key: &str) -> &[f64] {
        self.arrays.get(key).map(|a| a.data.as_slice()).unwrap_or(&[])
    }

    pub fn focal_length(&self) -> Option<f64> {
        self.arrays.get("focal_length").map(|a| a.data[0])
    }

    pub fn cam_t(&self) -> Vector3<f64> {
        let t = self.get("pred_cam_t");
        Vector3::new(t[0], t[1], t[2])
    }

    /// 3D points of a (n, 3) key, in the stored (flipped body) frame.
    pub fn points(&self, key: &str) -> Vec<Vector3<f64>> {
        self.get(key).chunks_exact(3).map(|c| Vector3::new(c[0], c[1], c[2])).collect()
    }

    /// Joint rotations (127) in the camera frame: F·R.
    pub fn joint_rotations_in_camera(&self) -> Vec<UnitQuaternion<f64>> {
        let f = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
        self.get("pred_global_rots")
            .chunks_exact(9)
            .map(|m| {
                let r = Matrix3::new(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]);
                UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&(f * r)))
            })
            .collect()
    }

    /// The MHR127 joints of this person as a one-frame motion in the camera frame (OpenCV axes).
    pub fn joints_in_camera(&self) -> HumanMotion {
        let skeleton = mhr::skeleton();
        let t = self.cam_t();
        let positions: Vec<Vector3<f64>> = self.points("pred_joint_coords").into_iter().map(|p| p + t).collect();
        let canonical = mhr::canonical_map(&skeleton).expect("MHR canonical names exist");
        HumanMotion {
            skeleton,
            fps: 1.0,
            n_frames: 1,
            positions,
            rotations: Some(self.joint_rotations_in_camera()),
            canonical,
            kind: "sam3d_body".into(),
        }
    }
}

/// Pinhole projection with the principal point at the image centre (FACTS §1):
/// u = f·X/Z + W/2, v = f·Y/Z + H/2, for camera-frame points.
pub fn project(points_in_camera: &[Vector3<f64>], focal_px: f64, image_w: f64, image_h: f64) -> Vec<[f64; 2]> {
    points_in_camera
        .iter()
        .map(|p| [focal_px * p.x / p.z + image_w / 2.0, focal_px * p.y / p.z + image_h / 2.0])
        .collect()
}

/// One detection in a sequence: which frame, which person in it, and the 3DB output.
#[derive(Debug, Clone, PartialEq)]
pub struct Sam3dDetection {
    pub frame_index: usize,
    pub time_s: f64,
    /// Order of this person among the frame's detections.
    pub person_index: usize,
    /// Track id once tracked; `None` as 3DB writes it.
    pub track_id: Option<usize>,
    pub person: Sam3dPerson,
}

/// A video's worth of 3DB outputs (format `mimic.sam3d_sequence` v1, docs/formats.md).
#[derive(Debug, Clone, PartialEq)]
pub struct Sam3dSequence {
    pub fps: f64,
    /// Frames in the video, including frames where nobody was detected.
    pub n_frames: usize,
    pub image_width_px: usize,
    pub image_height_px: usize,
    pub detections: Vec<Sam3dDetection>,
}

/// Version number stored in `mimic_sam3d_sequence_version`.
pub const SEQUENCE_VERSION: i64 = 1;
const INT_KEYS: [&str; 6] = ["mimic_sam3d_sequence_version", "frame_index", "person_index", "track_id", "image_size", "n_frames"];

impl Sam3dSequence {
    /// Reads a sequence file, validating every detection against the schema.
    pub fn read(path: &Path) -> Result<Self, IoError> {
        let mut npz = open_npz(path)?;
        let mut arrays: BTreeMap<String, NpArray> = read_npz_all(&mut npz, path)?.into_iter().collect();
        let content = |reason: String| IoError::Content { path: path.to_path_buf(), reason };
        let mut take = |key: &str| {
            arrays.remove(key).ok_or_else(|| IoError::Key {
                path: path.to_path_buf(),
                key: key.to_string(),
                reason: "required sequence key is missing (is this a mimic.sam3d_sequence file? see docs/formats.md)".into(),
            })
        };
        let version = take("mimic_sam3d_sequence_version")?.data.first().copied().unwrap_or(0.0) as i64;
        if version != SEQUENCE_VERSION {
            return Err(content(format!("sequence format version {version}, this mimic reads version {SEQUENCE_VERSION}")));
        }
        let fps = take("fps")?.data[0];
        let n_frames = take("n_frames")?.data[0] as usize;
        let size = take("image_size")?;
        if size.data.len() != 2 || !(fps.is_finite() && fps > 0.0) {
            return Err(content(format!("image_size must hold [W, H] and fps be positive (got {:?}, {fps})", size.data)));
        }
        let frame_index = take("frame_index")?.data;
        let time_s = take("time_s")?.data;
        let person_index = take("person_index")?.data;
        let track_id = take("track_id")?.data;
        let n = frame_index.len();
        for (k, len) in [("time_s", time_s.len()), ("person_index", person_index.len()), ("track_id", track_id.len())] {
            if len != n {
                return Err(content(format!("'{k}' has {len} rows, 'frame_index' has {n}")));
            }
        }
        let mut detections = Vec::with_capacity(n);
        for (key, arr) in &arrays {
            if arr.shape.first() != Some(&n) {
                return Err(IoError::Key { path: path.to_path_buf(), key: key.clone(), reason: format!("has {:?} rows, expected {n} (one per detection)", arr.shape.first()) });
            }
        }
        for i in 0..n {
            let frame = frame_index[i];
            if frame < 0.0 || frame as usize >= n_frames.max(1) {
                return Err(content(format!("detection {i} has frame_index {frame} outside 0..{n_frames}")));
            }
            let per: BTreeMap<String, NpArray> = arrays
                .iter()
                .map(|(k, a)| {
                    let row: usize = a.shape[1..].iter().product();
                    (k.clone(), NpArray::new(a.shape[1..].to_vec(), a.data[i * row..(i + 1) * row].to_vec()))
                })
                .collect();
            let person = Sam3dPerson::from_arrays(per, path, Some(frame as usize))?;
            detections.push(Sam3dDetection {
                frame_index: frame as usize,
                time_s: time_s[i],
                person_index: person_index[i] as usize,
                track_id: if track_id[i] < 0.0 { None } else { Some(track_id[i] as usize) },
                person,
            });
        }
        Ok(Self { fps, n_frames, image_width_px: size.data[0] as usize, image_height_px: size.data[1] as usize, detections })
    }

    /// Writes the sequence (to a temporary name, then renamed: no partial file on failure).
    pub fn write(&self, path: &Path) -> Result<(), IoError> {
        let n = self.detections.len();
        let col = |f: &dyn Fn(&Sam3dDetection) -> f64| NpArray::new(vec![n], self.detections.iter().map(f).collect());
        let mut arrays = vec![
            ("mimic_sam3d_sequence_version".to_string(), NpArray::new(vec![1], vec![SEQUENCE_VERSION as f64])),
            ("fps".into(), NpArray::new(vec![1], vec![self.fps])),
            ("n_frames".into(), NpArray::new(vec![1], vec![self.n_frames as f64])),
            ("image_size".into(), NpArray::new(vec![2], vec![self.image_width_px as f64, self.image_height_px as f64])),
            ("frame_index".into(), col(&|d| d.frame_index as f64)),
            ("time_s".into(), col(&|d| d.time_s)),
            ("person_index".into(), col(&|d| d.person_index as f64)),
            ("track_id".into(), col(&|d| d.track_id.map(|t| t as f64).unwrap_or(-1.0))),
        ];
        let keys: Vec<String> = self.detections.first().map(|d| d.person.arrays.keys().cloned().collect()).unwrap_or_default();
        for key in keys {
            let mut shape = Vec::new();
            let mut data = Vec::new();
            for d in &self.detections {
                let a = d.person.arrays.get(&key).ok_or_else(|| IoError::Write {
                    path: path.to_path_buf(),
                    reason: format!("detection at frame {} lacks key '{key}' that others have", d.frame_index),
                })?;
                shape = a.shape.clone();
                data.extend_from_slice(&a.data);
            }
            let mut full = vec![n];
            full.extend(shape);
            arrays.push((key, NpArray::new(full, data)));
        }
        write_npz_file(path, &arrays, &INT_KEYS)
    }

    /// Detections grouped by track (or by person index when untracked), in frame order.
    pub fn tracks(&self) -> BTreeMap<usize, Vec<&Sam3dDetection>> {
        let mut out: BTreeMap<usize, Vec<&Sam3dDetection>> = BTreeMap::new();
        for d in &self.detections {
            out.entry(d.track_id.unwrap_or(d.person_index)).or_default().push(d);
        }
        for v in out.values_mut() {
            v.sort_by_key(|d| d.frame_index);
        }
        out
    }
}

/// Pinhole intrinsics recovered from 3D–2D keypoint pairs by linear least squares on
/// u = f·X/Z + c_x, v = f·Y/Z + c_y (square pixels, no skew).
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct RecoveredIntrinsics {
    pub focal_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
    /// RMS reprojection residual (px).
    pub rms_px: f64,
}

/// Recovers intrinsics from people whose 3D keypoints and 2D keypoints are both known.
pub fn recover_intrinsics(people: &[&Sam3dPerson]) -> Option<RecoveredIntrinsics> {
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = Vector3::<f64>::zeros();
    let mut rows = Vec::new();
    for p in people {
        let t = p.cam_t();
        let kp2 = p.get("pred_keypoints_2d");
        for (k, x) in p.points("pred_keypoints_3d").into_iter().enumerate() {
            let c = x + t;
            if c.z <= 1e-6 { continue; }
            let (a_u, a_v) = (Vector3::new(c.x / c.z, 1.0, 0.0), Vector3::new(c.y / c.z, 0.0, 1.0));
            for (a, b) in [(a_u, kp2[2 * k]), (a_v, kp2[2 * k + 1])] {
                ata += a * a.transpose();
                atb += a * b;
                rows.push((a, b));
            }
        }
    }
    let sol = ata.try_inverse()? * atb;
    let rms = (rows.iter().map(|(a, b)| (a.dot(&sol) - b).powi(2)).sum::<f64>() / rows.len().max(1) as f64).sqrt();
    Some(RecoveredIntrinsics { focal_px: sol.x, cx_px: sol.y, cy_px: sol.z, rms_px: rms })
}

/// Trajectory-level identity of one track (the paper's locking): the mean `shape_params`,
/// `scale_params` and MHR scales (`mhr_model_params[136:]`) over the track's frames.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TrackIdentity {
    pub frames: usize,
    pub shape_params: Vec<f64>,
    pub scale_params: Vec<f64>,
    pub mhr_scales: Vec<f64>,
}

/// Mean identity parameters over a track's detections.
pub fn track_identity(detections: &[&Sam3dDetection]) -> Option<TrackIdentity> {
    if detections.is_empty() { return None; }
    let mean = |key: &str, from: usize| -> Vec<f64> {
        let len = detections[0].person.get(key).len().saturating_sub(from);
        let mut m = vec![0.0; len];
        for d in detections {
            for (acc, v) in m.iter_mut().zip(&d.person.get(key)[from..]) {
                *acc += v / detections.len() as f64;
            }
        }
        m
    };
    Some(TrackIdentity {
        frames: detections.len(),
        shape_params: mean("shape_params", 0),
        scale_params: mean("scale_params", 0),
        mhr_scales: mean("mhr_model_params", 136),
    })
}

/// A track's MHR127 joints over time, camera frame (OpenCV axes), at the sequence's fps.
/// Frames of the track must be consecutive for the motion to be evenly timed; gaps are filled
/// by holding the previous detection.
pub fn track_motion(detections: &[&Sam3dDetection], fps: f64) -> Option<HumanMotion> {
    let first = detections.first()?;
    let last = detections.last()?;
    let skeleton = mhr::skeleton();
    let n = skeleton.len();
    let n_frames = last.frame_index - first.frame_index + 1;
    let mut positions = Vec::with_capacity(n_frames * n);
    let mut rotations = Vec::with_capacity(n_frames * n);
    let mut k = 0;
    for f in first.frame_index..=last.frame_index {
        while k + 1 < detections.len() && detections[k + 1].frame_index <= f { k += 1; }
        let m = detections[k].person.joints_in_camera();
        positions.extend(m.positions);
        rotations.extend(m.rotations.expect("3DB has rotations"));
    }
    let canonical = mhr::canonical_map(&skeleton).ok()?;
    Some(HumanMotion { skeleton, fps, n_frames, positions, rotations: Some(rotations), canonical, kind: "sam3d_body".into() })
}
