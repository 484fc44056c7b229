//! Per-frame people as a pose backend sees them: one type for every backend, and its file
//! (`mimic.observations` v1, an `.npz` in the "long" layout: one row per person per frame;
//! docs/formats.md). Camera frame: OpenCV (x right, y down, z forward), metres; pixels for 2D.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Vector2, Vector3};

use super::{Intrinsics, KeypointSet};
use crate::io::IoError;
use crate::io::np_array::{NpArray, open_npz, read_npz_all, write_npz_file};
use crate::track::PixelBox;

/// Version number stored in `mimic_observations_version`.
pub const OBSERVATIONS_VERSION: i64 = 1;
const INT_KEYS: [&str; 7] = ["mimic_observations_version", "keypoint_set", "n_frames", "image_size", "frame_index", "person_index", "track_id"];

/// One person in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct PersonObservation {
    pub bbox: PixelBox,
    /// The backend's confidence that this is a person (0–1).
    pub score: f64,
    pub keypoints_px: Vec<Vector2<f64>>,
    /// Per keypoint, 0–1 (mediapipe's visibility; 1 for 3DB, which gives none).
    pub keypoint_confidence: Vec<f64>,
    /// Native keypoints in the camera frame (m).
    pub keypoints_in_camera: Vec<Vector3<f64>>,
    /// RMS reprojection residual of the camera placement (px; 0 where the backend placed it).
    pub placement_rms_px: f64,
    /// Set by tracking; `None` before.
    pub track_id: Option<usize>,
}

/// Every person a backend found in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameObservation {
    pub time_s: f64,
    pub people: Vec<PersonObservation>,
}

/// A video's observations: every decoded frame, with or without people.
#[derive(Debug, Clone, PartialEq)]
pub struct Observations {
    pub backend: String,
    pub keypoint_set: KeypointSet,
    pub intrinsics: Intrinsics,
    pub image_width_px: usize,
    pub image_height_px: usize,
    /// Nominal rate (Hz); the frames' own times are in `frames[i].time_s` (variable rates kept).
    pub fps: f64,
    pub frames: Vec<FrameObservation>,
}

impl Observations {
    pub fn people_count(&self) -> usize {
        self.frames.iter().map(|f| f.people.len()).sum()
    }

    /// Writes the file (to a temporary name, then renamed: no partial file on failure).
    pub fn write(&self, path: &Path) -> Result<(), IoError> {
        type Row<'a> = (usize, usize, &'a PersonObservation);
        let rows: Vec<Row> =
            self.frames.iter().enumerate().flat_map(|(f, fr)| fr.people.iter().enumerate().map(move |(i, p)| (f, i, p))).collect();
        let (n, k) = (rows.len(), self.keypoint_set.count());
        let col = |f: &dyn Fn(&Row) -> Vec<f64>, shape: &[usize]| {
            let mut full = vec![n];
            full.extend_from_slice(shape);
            NpArray::new(full, rows.iter().flat_map(f).collect())
        };
        let arrays = vec![
            ("mimic_observations_version".to_string(), NpArray::new(vec![1], vec![OBSERVATIONS_VERSION as f64])),
            ("backend_utf8".into(), NpArray::new(vec![self.backend.len()], self.backend.bytes().map(f64::from).collect())),
            ("keypoint_set".into(), NpArray::new(vec![1], vec![self.keypoint_set.code() as f64])),
            ("fps".into(), NpArray::new(vec![1], vec![self.fps])),
            ("n_frames".into(), NpArray::new(vec![1], vec![self.frames.len() as f64])),
            ("image_size".into(), NpArray::new(vec![2], vec![self.image_width_px as f64, self.image_height_px as f64])),
            ("intrinsics".into(), NpArray::new(vec![3], vec![self.intrinsics.focal_px, self.intrinsics.cx_px, self.intrinsics.cy_px])),
            ("frame_time_s".into(), NpArray::new(vec![self.frames.len()], self.frames.iter().map(|f| f.time_s).collect())),
            ("frame_index".into(), col(&|r| vec![r.0 as f64], &[])),
            ("person_index".into(), col(&|r| vec![r.1 as f64], &[])),
            ("track_id".into(), col(&|r| vec![r.2.track_id.map(|t| t as f64).unwrap_or(-1.0)], &[])),
            ("bbox".into(), col(&|r| vec![r.2.bbox.x1, r.2.bbox.y1, r.2.bbox.x2, r.2.bbox.y2], &[4])),
            ("score".into(), col(&|r| vec![r.2.score], &[])),
            ("placement_rms_px".into(), col(&|r| vec![r.2.placement_rms_px], &[])),
            ("keypoints_2d".into(), col(&|r| r.2.keypoints_px.iter().flat_map(|p| [p.x, p.y]).collect(), &[k, 2])),
            ("keypoint_confidence".into(), col(&|r| r.2.keypoint_confidence.clone(), &[k])),
            ("keypoints_3d".into(), col(&|r| r.2.keypoints_in_camera.iter().flat_map(|p| [p.x, p.y, p.z]).collect(), &[k, 3])),
        ];
        write_npz_file(path, &arrays, &INT_KEYS)
    }

    /// Reads an observation file, checking every key's shape and every value's finiteness.
    pub fn read(path: &Path) -> Result<Self, IoError> {
        let mut npz = open_npz(path)?;
        let mut arrays: BTreeMap<String, NpArray> = read_npz_all(&mut npz, path)?.into_iter().collect();
        let key_err = |key: &str, reason: String| IoError::Key { path: path.to_path_buf(), key: key.to_string(), reason };
        let mut take = |key: &str, row_shape: &[usize], rows: Option<usize>| -> Result<Vec<f64>, IoError> {
            let a = arrays.remove(key).ok_or_else(|| {
                key_err(key, "required key is missing (is this a mimic.observations file? see docs/formats.md)".into())
            })?;
            let expected: Vec<usize> = rows.into_iter().chain(row_shape.iter().copied()).collect();
            if (rows.is_some() || !row_shape.is_empty()) && a.shape != expected {
                return Err(key_err(key, format!("has shape {:?}, expected {:?}", a.shape, expected)));
            }
            if let Some(i) = a.data.iter().position(|v| !v.is_finite()) {
                let row: usize = row_shape.iter().product::<usize>().max(1);
                return Err(key_err(key, format!("row {} holds a non-finite value", i / row)));
            }
            Ok(a.data)
        };
        let version = take("mimic_observations_version", &[], None)?.first().copied().unwrap_or(0.0) as i64;
        let content = |reason: String| IoError::Content { path: path.to_path_buf(), reason };
        if version != OBSERVATIONS_VERSION {
            return Err(content(format!("observations format version {version}, this mimic reads version {OBSERVATIONS_VERSION}")));
        }
        let backend = String::from_utf8(take("backend_utf8", &[], None)?.iter().map(|&b| b as u8).collect()).unwrap_or_default();
        let set_code = take("keypoint_set", &[1], None)?[0] as i64;
        let keypoint_set = KeypointSet::from_code(set_code).ok_or_else(|| {
            let valid: Vec<String> = KeypointSet::ALL.iter().map(|s| format!("{} ({})", s.code(), s.name())).collect();
            key_err("keypoint_set", format!("unknown code {set_code}; valid: {}", valid.join(", ")))
        })?;
        let fps = take("fps", &[1], None)?[0];
        let n_frames = take("n_frames", &[1], None)?[0] as usize;
        let size = take("image_size", &[2], None)?;
        let k = take("intrinsics", &[3], None)?;
        let frame_time_s = take("frame_time_s", &[], Some(n_frames))?;
        let frame_index = take("frame_index", &[], None)?;
        let n = frame_index.len();
        let kp = keypoint_set.count();
        let person_index = take("person_index", &[], Some(n))?;
        let track_id = take("track_id", &[], Some(n))?;
        let bbox = take("bbox", &[4], Some(n))?;
        let score = take("score", &[], Some(n))?;
        let rms = take("placement_rms_px", &[], Some(n))?;
        let k2 = take("keypoints_2d", &[kp, 2], Some(n))?;
        let conf = take("keypoint_confidence", &[kp], Some(n))?;
        let k3 = take("keypoints_3d", &[kp, 3], Some(n))?;
        if fps <= 0.0 || size.iter().any(|&s| s < 1.0) || k[0] <= 0.0 {
            return Err(content(format!("fps ({fps}), image_size ({size:?}) and the focal length ({}) must be positive", k[0])));
        }
        let mut frames: Vec<FrameObservation> = frame_time_s.iter().map(|&t| FrameObservation { time_s: t, people: Vec::new() }).collect();
        for i in 0..n {
            let f = frame_index[i];
            if f < 0.0 || f as usize >= n_frames {
                return Err(content(format!("row {i} has frame_index {f} outside 0..{n_frames}")));
            }
            let frame = &mut frames[f as usize];
            if person_index[i] as usize != frame.people.len() {
                return Err(content(format!("row {i}: person_index {} out of order in frame {f}", person_index[i])));
            }
            frame.people.push(PersonObservation {
                bbox: PixelBox { x1: bbox[4 * i], y1: bbox[4 * i + 1], x2: bbox[4 * i + 2], y2: bbox[4 * i + 3] },
                score: score[i],
                keypoints_px: (0..kp).map(|j| Vector2::new(k2[(i * kp + j) * 2], k2[(i * kp + j) * 2 + 1])).collect(),
                keypoint_confidence: conf[i * kp..(i + 1) * kp].to_vec(),
                keypoints_in_camera: (0..kp).map(|j| Vector3::from_column_slice(&k3[(i * kp + j) * 3..(i * kp + j) * 3 + 3])).collect(),
                placement_rms_px: rms[i],
                track_id: if track_id[i] < 0.0 { None } else { Some(track_id[i] as usize) },
            });
        }
        Ok(Self {
            backend,
            keypoint_set,
            intrinsics: Intrinsics { focal_px: k[0], cx_px: k[1], cy_px: k[2] },
            image_width_px: size[0] as usize,
            image_height_px: size[1] as usize,
            fps,
            frames,
        })
    }
}

/// True when `path` is an observation file (it holds `mimic_observations_version`).
pub fn is_observations_file(path: &Path) -> bool {
    open_npz(path).map(|npz| npz.array_names().any(|n| n == "mimic_observations_version")).unwrap_or(false)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Observations {
        let person = |seed: f64, track: Option<usize>| PersonObservation {
            bbox: PixelBox { x1: 10.0 + seed, y1: 20.0, x2: 110.0, y2: 300.0 },
            score: 0.9,
            keypoints_px: (0..33).map(|i| Vector2::new(i as f64 + seed, 2.0 * i as f64)).collect(),
            keypoint_confidence: (0..33).map(|i| i as f64 / 33.0).collect(),
            keypoints_in_camera: (0..33).map(|i| Vector3::new(0.01 * i as f64, -0.02 * i as f64, 3.0 + seed)).collect(),
            placement_rms_px: 1.5,
            track_id: track,
        };
        Observations {
            backend: "mediapipe".into(),
            keypoint_set: KeypointSet::Mediapipe33,
            intrinsics: Intrinsics { focal_px: 1101.4, cx_px: 480.0, cy_px: 270.0 },
            image_width_px: 960,
            image_height_px: 540,
            fps: 29.97,
            frames: vec![
                FrameObservation { time_s: 0.0, people: vec![person(0.0, Some(1)), person(1.0, None)] },
                FrameObservation { time_s: 0.0334, people: vec![] },
                FrameObservation { time_s: 0.0667, people: vec![person(2.0, Some(1))] },
            ],
        }
    }

    #[test]
    fn an_observation_file_reads_back_exactly_what_was_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("obs.npz");
        let o = sample();
        o.write(&path).unwrap();
        assert!(is_observations_file(&path));
        assert_eq!(Observations::read(&path).unwrap(), o);
        assert!(!dir.path().join("obs.npz.partial").exists());
    }

    #[test]
    fn a_non_finite_keypoint_is_refused_naming_the_key_and_row() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("obs.npz");
        let mut o = sample();
        o.frames[2].people[0].keypoints_in_camera[4].z = f64::NAN;
        o.write(&path).unwrap();
        let err = Observations::read(&path).unwrap_err().to_string();
        assert!(err.contains("keypoints_3d") && err.contains("row 2") && err.contains("obs.npz"), "{err}");
    }
}
