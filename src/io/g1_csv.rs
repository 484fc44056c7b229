//! Robot trajectories as CSV, in two layouts.
//! - mimic (with header): `frame, time_s, root_x, root_y, root_z, root_qw, root_qx, root_qy,
//!   root_qz`, then one column per joint named as in the MJCF. Quaternion order **wxyz**, named.
//! - unitree (no header; the Unitree/BeyondMimic layout): root x y z, root quaternion **xyzw**,
//!   then the joints in MJCF order. It stores no time: the rate comes from `--fps`.
//!
//! Metres and radians. Which layout a file has is decided by its first field (a number: unitree).

use std::path::Path;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::IoError;
use crate::robot::RobotMotion;

/// The two CSV layouts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CsvLayout {
    Mimic,
    Unitree,
}

impl CsvLayout {
    pub const NAMES: [&str; 2] = ["mimic", "unitree"];

    pub fn parse(name: &str) -> Result<Self, String> {
        match name {
            "mimic" => Ok(Self::Mimic),
            "unitree" => Ok(Self::Unitree),
            other => Err(format!("unknown CSV format '{other}'; valid: {}", Self::NAMES.join(", "))),
        }
    }
}

/// The mimic layout's header for the given joint names.
pub fn mimic_header(joints: &[String]) -> Vec<String> {
    let mut h: Vec<String> = ["frame", "time_s", "root_x", "root_y", "root_z", "root_qw", "root_qx", "root_qy", "root_qz"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    h.extend(joints.iter().cloned());
    h
}

/// Reads either layout. `joints` is the robot's joint order; `fps` is used for the unitree
/// layout (the mimic layout's `time_s` column gives the rate and must be uniform).
pub fn read_robot_csv(path: &Path, joints: &[String], fps: f64) -> Result<(RobotMotion, CsvLayout), IoError> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::Unreadable { path: path.to_path_buf(), reason: e.to_string() })?;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()).peekable();
    let Some((_, first)) = lines.peek().copied() else {
        return Err(IoError::Content { path: path.to_path_buf(), reason: "the file is empty".into() });
    };
    let first_field = first.split(',').next().unwrap_or("").trim();
    let layout = if first_field.parse::<f64>().is_ok() { CsvLayout::Unitree } else { CsvLayout::Mimic };
    let n = joints.len();
    // column index of each needed value: [x y z qw qx qy qz joints...]
    let (columns, time_col): (Vec<usize>, Option<usize>) = match layout {
        CsvLayout::Unitree => {
            let mut c = vec![0, 1, 2, 6, 3, 4, 5];
            c.extend(7..7 + n);
            (c, None)
        }
        CsvLayout::Mimic => {
            let (line_no, header) = lines.next().unwrap();
            let names: Vec<&str> = header.split(',').map(str::trim).collect();
            let expected = mimic_header(joints);
            let mut c = Vec::new();
            for want in expected.iter().skip(2) {
                let at = names.iter().position(|h| h == want).ok_or_else(|| IoError::Syntax {
                    path: path.to_path_buf(),
                    line: line_no + 1,
                    reason: format!("header has no column '{want}'; the mimic layout's columns are: {}", expected.join(", ")),
                })?;
                c.push(at);
            }
            let t = names.iter().position(|h| *h == "time_s");
            (c, t)
        }
    };
    let width = match layout {
        CsvLayout::Unitree => 7 + n,
        CsvLayout::Mimic => columns.iter().copied().max().unwrap_or(0) + 1,
    };
    let mut motion = RobotMotion { fps, root_in_world: vec![], world_from_root_rotation: vec![], q: vec![] };
    let mut times = Vec::new();
    for (line_no, line) in lines {
        let frame = motion.q.len();
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let bad = |reason: String| IoError::Frame { path: path.to_path_buf(), frame, reason: format!("line {}: {reason}", line_no + 1) };
        if fields.len() < width || (layout == CsvLayout::Unitree && fields.len() != width) {
            return Err(bad(format!(
                "{} fields, expected {width} ({} layout: root xyz, quaternion, {n} joints); the file may be truncated or for another robot",
                fields.len(),
                if layout == CsvLayout::Unitree { "unitree" } else { "mimic" }
            )));
        }
        let value = |col: usize| -> Result<f64, IoError> {
            fields[col].parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| bad(format!("field {} '{}' is not a finite number", col + 1, fields[col])))
        };
        let v: Vec<f64> = columns.iter().map(|&c| value(c)).collect::<Result<_, _>>()?;
        let quat = Quaternion::new(v[3], v[4], v[5], v[6]);
        let norm = quat.norm();
        if (norm - 1.0).abs() > 1e-3 {
            return Err(bad(format!("root quaternion has norm {norm:.4}, not 1; check the quaternion order (mimic: wxyz with header, unitree: xyzw)")));
        }
        motion.root_in_world.push(Vector3::new(v[0], v[1], v[2]));
        motion.world_from_root_rotation.push(UnitQuaternion::from_quaternion(quat));
        motion.q.push(v[7..].to_vec());
        if let Some(t) = time_col {
            times.push(value(t)?);
        }
    }
    if motion.q.is_empty() {
        return Err(IoError::Content { path: path.to_path_buf(), reason: "no frames".into() });
    }
    if times.len() >= 2 {
        let dt = (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64;
        if !(dt > 0.0) {
            return Err(IoError::Content { path: path.to_path_buf(), reason: "time_s does not increase".into() });
        }
        for (i, w) in times.windows(2).enumerate() {
            if ((w[1] - w[0]) - dt).abs() > 1e-3 * dt.max(1e-3) + 1e-6 {
                return Err(IoError::Frame { path: path.to_path_buf(), frame: i + 1, reason: format!("time_s step {:.6} s differs from the mean step {dt:.6} s; frames must be uniform", w[1] - w[0]) });
            }
        }
        let fps_file = 1.0 / dt;
        motion.fps = if (fps_file - fps_file.round()).abs() < 1e-3 { fps_file.round() } else { fps_file };
    }
    Ok((motion, layout))
}

/// Writes a trajectory in a layout (to a temporary name, then renamed).
pub fn write_robot_csv(path: &Path, motion: &RobotMotion, joints: &[String], layout: CsvLayout) -> Result<(), IoError> {
    let mut out = String::new();
    if layout == CsvLayout::Mimic {
        out.push_str(&mimic_header(joints).join(","));
        out.push('\n');
    }
    for f in 0..motion.n_frames() {
        let p = motion.root_in_world[f];
        let r = motion.world_from_root_rotation[f];
        let mut row: Vec<String> = Vec::with_capacity(9 + joints.len());
        if layout == CsvLayout::Mimic {
            row.push(f.to_string());
            row.push(format!("{:.6}", f as f64 / motion.fps));
        }
        row.extend([p.x, p.y, p.z].iter().map(|v| format!("{v:.9}")));
        let quat = match layout {
            CsvLayout::Mimic => [r.w, r.i, r.j, r.k],
            CsvLayout::Unitree => [r.i, r.j, r.k, r.w],
        };
        row.extend(quat.iter().map(|v| format!("{v:.9}")));
        row.extend(motion.q[f].iter().map(|v| format!("{v:.9}")));
        out.push_str(&row.join(","));
        out.push('\n');
    }
    let tmp = path.with_extension("csv.partial");
    std::fs::write(&tmp, out)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            IoError::Write { path: path.to_path_buf(), reason: e.to_string() }
        })
}
