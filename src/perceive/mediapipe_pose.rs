//! The default backend: mediapipe's PoseLandmarker (multi-person, offline, CPU) through the pyo3
//! bridge (`sim/mimic_pose`), with the two models that ship in the pinned wheel.
//!
//! Per person: the 33 image landmarks (px) and visibilities, and the metric world landmarks
//! (hip-centred, camera axes), placed in the camera by `place_in_camera` (the translation that
//! best reprojects them onto the image landmarks). Its box is the landmarks' extent, grown by
//! `box_margin`.
//!
//! Recall pass: the tracked full-frame detector loses people beside a larger one and misses
//! small or backlit ones. A person seen in the last `recall_max_age` frames but not now is
//! looked for in a crop around its last box, and every `tile_every_frames` frames two
//! overlapping tiles are searched; a crop's person that overlaps one already found is dropped.

use std::path::PathBuf;

use nalgebra::{Vector2, Vector3};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use super::{Intrinsics, KeypointSet, PerceiveError, PersonObservation, PoseBackend, place_in_camera};
use crate::config::PerceiveSection;
use crate::io::VideoFrame;
use crate::project::ProjectPaths;
use crate::sim::prepare_python;
use crate::track::PixelBox;

/// Values per landmark from `mimic_pose.PoseEstimator.detect`: u, v, visibility, presence, x, y, z.
const COLUMNS: usize = 7;
const LANDMARKS: usize = 33;

pub struct MediapipePose {
    estimator: Py<PyAny>,
    intrinsics: Intrinsics,
    min_visibility: f64,
    box_margin: f64,
    max_people: usize,
    recall_max_age: usize,
    recall_crop_margin: f64,
    tile_every_frames: usize,
    /// Boxes of people seen recently and how many frames ago.
    recent: Vec<(PixelBox, usize)>,
    video: PathBuf,
}

/// Boxes overlapping at least this much are the same person (recall dedup, memory update).
const SAME_PERSON_IOU: f64 = 0.3;
/// … as are a box mostly inside another (intersection over the smaller box) …
const SAME_PERSON_INSIDE: f64 = 0.7;
/// … and two poses whose landmarks lie within this fraction of the taller box (median).
const SAME_PERSON_LANDMARKS: f64 = 0.15;

/// Whether two detections are one person: mediapipe's tracked pass can return a person twice
/// (a partial skeleton inside the whole one), and a recall crop finds people already found.
fn same_person(a: &PersonObservation, b: &PersonObservation) -> bool {
    let (ba, bb) = (&a.bbox, &b.bbox);
    let inter = (ba.x2.min(bb.x2) - ba.x1.max(bb.x1)).max(0.0) * (ba.y2.min(bb.y2) - ba.y1.max(bb.y1)).max(0.0);
    if ba.iou(bb) >= SAME_PERSON_IOU || inter >= SAME_PERSON_INSIDE * ba.area().min(bb.area()) {
        return true;
    }
    let mut d: Vec<f64> = a.keypoints_px.iter().zip(&b.keypoints_px).map(|(p, q)| (p - q).norm()).collect();
    d.sort_by(f64::total_cmp);
    let h = (ba.y2 - ba.y1).max(bb.y2 - bb.y1);
    d.get(d.len() / 2).is_some_and(|m| *m < SAME_PERSON_LANDMARKS * h)
}

/// How much of a pose mediapipe saw: visible landmarks, then presence (keeps the better twin).
fn quality(p: &PersonObservation, min_visibility: f64) -> (usize, f64) {
    (p.keypoint_confidence.iter().filter(|&&c| c >= min_visibility).count(), p.score)
}

impl MediapipePose {
    /// Loads the landmarker (building its model bundle inside the venv on first use).
    pub fn open(paths: &ProjectPaths, cfg: &PerceiveSection, intrinsics: Intrinsics, video: PathBuf) -> Result<Self, PerceiveError> {
        let model_dir = paths.venv_dir().join("share").join("mimic");
        let estimator = Python::attach(|py| -> Result<Py<PyAny>, PerceiveError> {
            prepare_python(py, paths)?;
            let missing = |e: PyErr| PerceiveError::MediapipeMissing { venv: paths.venv_dir(), reason: e.to_string() };
            py.import("mediapipe").map_err(missing)?;
            let module = py.import("mimic_pose").map_err(missing)?;
            let estimator = module
                .getattr("PoseEstimator")
                .and_then(|cls| {
                    cls.call1((
                        model_dir.to_string_lossy().to_string(),
                        cfg.max_people.max(1),
                        cfg.min_detection_confidence,
                        cfg.min_presence_confidence,
                        cfg.min_tracking_confidence,
                        cfg.recall_detection_confidence,
                    ))
                })
                .map_err(|e| PerceiveError::ModelBuild { reason: e.to_string() })?;
            Ok(estimator.unbind())
        })?;
        Ok(Self {
            estimator,
            intrinsics,
            min_visibility: cfg.min_landmark_visibility,
            box_margin: cfg.box_margin,
            max_people: cfg.max_people.max(1),
            recall_max_age: cfg.recall_max_age,
            recall_crop_margin: cfg.recall_crop_margin,
            tile_every_frames: cfg.tile_every_frames,
            recent: Vec::new(),
            video,
        })
    }

    /// Calls `method` on the estimator; returns each person's 33 × 7 values.
    fn call(&self, frame: &VideoFrame, method: &str, regions: Option<Vec<[i64; 4]>>) -> Result<Vec<Vec<f64>>, PerceiveError> {
        let fail = |reason: String| PerceiveError::Frame { video: self.video.clone(), frame: frame.index, backend: "mediapipe".into(), reason };
        let (count, values): (usize, Vec<f64>) = Python::attach(|py| {
            let rgb = PyBytes::new(py, &frame.rgb);
            let est = self.estimator.bind(py);
            match regions {
                None => est.call_method1(method, (rgb, frame.width, frame.height, frame.time_s)),
                Some(r) => est.call_method1(method, (rgb, frame.width, frame.height, r)),
            }
            .and_then(|r| r.extract())
        })
        .map_err(|e| fail(format!("{method}: {e}")))?;
        if values.len() != count * LANDMARKS * COLUMNS || values.iter().any(|v| !v.is_finite()) {
            return Err(fail(format!("{method} returned {} values for {count} people (expected {} each, all finite)", values.len(), LANDMARKS * COLUMNS)));
        }
        Ok(values.chunks(LANDMARKS * COLUMNS).map(<[f64]>::to_vec).collect())
    }

    /// Crops to search again: around each recent person not found now, and the tiles.
    fn recall_regions(&self, found: &[PersonObservation], frame: &VideoFrame) -> Vec<[i64; 4]> {
        let (w, h) = (frame.width as f64, frame.height as f64);
        let clamp = |x1: f64, y1: f64, x2: f64, y2: f64| [x1.max(0.0) as i64, y1.max(0.0) as i64, x2.min(w) as i64, y2.min(h) as i64];
        let mut regions: Vec<[i64; 4]> = Vec::new();
        if self.recall_max_age > 0 {
            // the most recently seen first, no more than max_people in all
            let mut lost: Vec<&(PixelBox, usize)> = self.recent.iter().filter(|(b, _)| !found.iter().any(|p| p.bbox.iou(b) >= SAME_PERSON_IOU)).collect();
            lost.sort_by_key(|(_, age)| *age);
            for (b, _) in lost.into_iter().take(self.max_people.saturating_sub(found.len())) {
                let m = self.recall_crop_margin * (b.x2 - b.x1).max(b.y2 - b.y1);
                regions.push(clamp(b.x1 - m, b.y1 - m, b.x2 + m, b.y2 + m));
            }
        }
        if self.tile_every_frames > 0 && frame.index.is_multiple_of(self.tile_every_frames) {
            // two tiles of 60 % of the long side, overlapping by 20 %
            if w >= h {
                regions.extend([clamp(0.0, 0.0, 0.6 * w, h), clamp(0.4 * w, 0.0, w, h)]);
            } else {
                regions.extend([clamp(0.0, 0.0, w, 0.6 * h), clamp(0.0, 0.4 * h, w, h)]);
            }
        }
        regions
    }

    /// Ages the recent boxes and takes this frame's.
    fn remember(&mut self, found: &[PersonObservation]) {
        let max_age = self.recall_max_age;
        self.recent.retain(|(b, _)| !found.iter().any(|p| p.bbox.iou(b) >= SAME_PERSON_IOU));
        for entry in &mut self.recent {
            entry.1 += 1;
        }
        self.recent.retain(|(_, age)| *age <= max_age);
        self.recent.extend(found.iter().map(|p| (p.bbox, 0)));
    }

    /// One person from its 33 × 7 values; `None` when too few landmarks are visible to place it.
    fn person(&self, values: &[f64]) -> Option<PersonObservation> {
        let row = |j: usize| &values[j * COLUMNS..(j + 1) * COLUMNS];
        let keypoints_px: Vec<Vector2<f64>> = (0..LANDMARKS).map(|j| Vector2::new(row(j)[0], row(j)[1])).collect();
        let confidence: Vec<f64> = (0..LANDMARKS).map(|j| row(j)[2].clamp(0.0, 1.0)).collect();
        let body: Vec<Vector3<f64>> = (0..LANDMARKS).map(|j| Vector3::new(row(j)[4], row(j)[5], row(j)[6])).collect();
        let weights: Vec<f64> = confidence.iter().map(|&c| if c >= self.min_visibility { c } else { 0.0 }).collect();
        let placement = place_in_camera(&body, &keypoints_px, &weights, &self.intrinsics)?;
        let visible: Vec<&Vector2<f64>> = keypoints_px.iter().zip(&weights).filter(|(_, w)| **w > 0.0).map(|(p, _)| p).collect();
        let (mut x1, mut y1, mut x2, mut y2) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for p in &visible {
            (x1, y1, x2, y2) = (x1.min(p.x), y1.min(p.y), x2.max(p.x), y2.max(p.y));
        }
        let (mx, my) = ((x2 - x1) * self.box_margin, (y2 - y1) * self.box_margin);
        let score = (0..LANDMARKS).map(|j| row(j)[3]).sum::<f64>() / LANDMARKS as f64;
        Some(PersonObservation {
            bbox: PixelBox { x1: x1 - mx, y1: y1 - my, x2: x2 + mx, y2: y2 + my },
            score,
            keypoints_px,
            keypoint_confidence: confidence,
            keypoints_in_camera: body.iter().map(|p| p + placement.translation_m).collect(),
            placement_rms_px: placement.rms_px,
            track_id: None,
        })
    }
}

impl PoseBackend for MediapipePose {
    fn name(&self) -> &'static str {
        "mediapipe"
    }

    fn keypoint_set(&self) -> KeypointSet {
        KeypointSet::Mediapipe33
    }

    fn observe(&mut self, frame: &VideoFrame) -> Result<Vec<PersonObservation>, PerceiveError> {
        let mut candidates: Vec<PersonObservation> = self.call(frame, "detect", None)?.iter().filter_map(|v| self.person(v)).collect();
        let regions = self.recall_regions(&candidates, frame);
        if !regions.is_empty() {
            candidates.extend(self.call(frame, "detect_regions", Some(regions))?.iter().filter_map(|v| self.person(v)));
        }
        // one detection per person: the better of any twins, full-frame ones first on ties
        let mut people: Vec<PersonObservation> = Vec::with_capacity(candidates.len());
        for p in candidates {
            match people.iter().position(|q| same_person(q, &p)) {
                Some(i) if quality(&p, self.min_visibility) > quality(&people[i], self.min_visibility) => people[i] = p,
                Some(_) => {}
                None => people.push(p),
            }
        }
        people.truncate(self.max_people);
        self.remember(&people);
        Ok(people)
    }
}
