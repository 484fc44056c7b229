//! The world-frame human motion retargeting followed, as `.npz`: `joints_in_world_m` (frames ×
//! joints × 3, Z up, metres), `joint_names_utf8` (the joint names joined by newlines, as bytes),
//! `contact_probability` (frames × [left, right]; absent for mocap, where retargeting detects
//! contacts itself), `fps`.

use std::path::Path;

use super::IoError;
use super::np_array::{NpArray, write_npz_file};
use crate::body::HumanMotion;

/// Writes `human` (and its contacts, when given) to `path` atomically.
pub fn write_human_world(path: &Path, human: &HumanMotion, contact: Option<&[[f64; 2]]>) -> Result<(), IoError> {
    let joints = human.positions.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let mut arrays = vec![("joints_in_world_m".to_string(), NpArray::new(vec![human.n_frames, human.n_joints(), 3], joints)), ("fps".to_string(), NpArray::scalar(human.fps))];
    let names = human.skeleton.names.join("\n");
    arrays.push(("joint_names_utf8".to_string(), NpArray::new(vec![names.len()], names.bytes().map(f64::from).collect())));
    if let Some(c) = contact {
        arrays.push(("contact_probability".to_string(), NpArray::new(vec![c.len(), 2], c.iter().flat_map(|p| *p).collect())));
    }
    write_npz_file(path, &arrays, &[])
}
