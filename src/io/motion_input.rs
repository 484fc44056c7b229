//! Reading any supported input by its file name into one typed value.

use std::path::{Path, PathBuf};

use super::{IoError, LengthUnit, Sam3dPerson, Sam3dSequence, Sam3dDetection, asf_amc, bvh};
use crate::body::HumanMotion;
use crate::config::InputSection;

/// What an input file holds.
#[derive(Debug, Clone)]
pub enum MotionInput {
    /// World-space motion (mocap), Z up, metres, resampled to `input.fps`.
    Mocap(HumanMotion),
    /// Camera-space per-frame observations (3DB outputs).
    Sam3d(Sam3dSequence),
}

/// The input kinds mimic reads, by file name ending.
pub const KINDS: [&str; 6] = [".bvh", ".amc (with .asf)", ".pt (OMOMO, torch.save)", ".npy (T, 53|52, 3) joint positions", ".npz (3DB person or mimic.sam3d_sequence)", "several 3DB person .npz (one frame)"];

/// Reads one input (or several single-person 3DB files forming one frame).
pub fn read_input(paths: &[PathBuf], options: &InputSection) -> Result<MotionInput, IoError> {
    let first = paths.first().ok_or_else(|| IoError::Content { path: PathBuf::new(), reason: "no input file given".into() })?;
    for p in paths {
        if !p.exists() {
            return Err(IoError::Unreadable { path: p.clone(), reason: "file does not exist".into() });
        }
    }
    let ext = first.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let units = parse_units(first, &options.units)?;
    let resample = |m: HumanMotion, path: &Path| -> Result<MotionInput, IoError> {
        m.check_finite().map_err(|source| IoError::Body { path: path.to_path_buf(), source })?;
        let m = m.resampled(options.fps).map_err(|source| IoError::Body { path: path.to_path_buf(), source })?;
        Ok(MotionInput::Mocap(m))
    };
    match ext.as_str() {
        "bvh" => resample(bvh::read_bvh(first, units)?, first),
        "amc" => {
            let asf = if options.asf.is_empty() {
                asf_amc::default_asf_for(first).unwrap_or_default()
            } else {
                PathBuf::from(&options.asf)
            };
            resample(asf_amc::read_asf_amc(&asf, first, options.amc_fps)?, first)
        }
        "pt" => resample(super::holosoma::read_omomo_pt(first, options.omomo_fps)?, first),
        "npy" => resample(super::holosoma::read_joint_npy(first, options.npy_fps)?, first),
        "npz" => {
            // a sequence file carries its version key; decide by it so a bad sequence reports
            // its own error instead of a person-schema one
            let is_sequence = super::np_array::open_npz(first)?
                .array_names()
                .any(|n| n == "mimic_sam3d_sequence_version");
            if is_sequence {
                return Ok(MotionInput::Sam3d(Sam3dSequence::read(first)?));
            }
            let mut detections = Vec::new();
            for (i, p) in paths.iter().enumerate() {
                let person = Sam3dPerson::read_npz(p)?;
                detections.push(Sam3dDetection { frame_index: 0, time_s: 0.0, person_index: i, track_id: None, person });
            }
            Ok(MotionInput::Sam3d(Sam3dSequence { fps: options.fps, n_frames: 1, image_width_px: 0, image_height_px: 0, detections }))
        }
        other => Err(IoError::UnknownKind { path: first.clone(), ext: other.to_string(), valid: KINDS.join(", ") }),
    }
}

fn parse_units(path: &Path, units: &str) -> Result<Option<LengthUnit>, IoError> {
    match units {
        "auto" => Ok(None),
        "m" => Ok(Some(LengthUnit::M)),
        "cm" => Ok(Some(LengthUnit::Cm)),
        "mm" => Ok(Some(LengthUnit::Mm)),
        "inch" => Ok(Some(LengthUnit::Inch)),
        other => Err(IoError::Content { path: path.to_path_buf(), reason: format!("unknown input.units '{other}'; valid: auto, m, cm, mm, inch") }),
    }
}
