//! ASF/AMC reader (Acclaim, as used by the CMU mocap database). Output: world-space
//! [`HumanMotion`], Z up, metres; joints are `root`, the start of every bone (turned with that
//! bone, so child offsets are constant in the parent's frame) and `<bone>_end` for leaf bones.
//!
//! Per bone b with axis rotation C_b (ASF `axis`, applied in its stated order) and motion
//! rotation M_b (AMC dof values, applied in `dof` order), the world rotation is
//! G_b = G_parent·C_b·M_b·C_b⁻¹ and the bone's end is p_b = p_parent + G_b·(direction_b·length_b).
//! Root: p = AMC root translation, G_root = C_root·M_root·C_root⁻¹. Lengths: metres =
//! value × (1 / ASF `units length`) × 0.0254. Y-up → Z-up as in the BVH reader.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{UnitQuaternion, Vector3};

use super::IoError;
use crate::body::{BodyJoint, CanonicalMap, HumanMotion, Skeleton};

struct Bone {
    name: String,
    direction: Vector3<f64>,
    length: f64,
    axis: UnitQuaternion<f64>,
    dofs: Vec<usize>,
    parent: Option<usize>,
}

/// Rotation applying the axes in `order` (e.g. "XYZ": X first) by `angles_deg` (given in x, y, z slots).
fn euler(order: &str, angles_deg: [f64; 3]) -> UnitQuaternion<f64> {
    let mut r = UnitQuaternion::identity();
    for ch in order.chars() {
        let a = match ch.to_ascii_uppercase() { 'X' => 0, 'Y' => 1, 'Z' => 2, _ => continue };
        r = UnitQuaternion::from_axis_angle(&Vector3::ith_axis(a), angles_deg[a].to_radians()) * r;
    }
    r
}

fn syntax(path: &Path, line: usize, reason: impl Into<String>) -> IoError {
    IoError::Syntax { path: path.to_path_buf(), line, reason: reason.into() }
}

fn nums(path: &Path, line: usize, words: &[&str]) -> Result<Vec<f64>, IoError> {
    words
        .iter()
        .map(|w| {
            w.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| syntax(path, line, format!("expected a finite number, found '{w}'")))
        })
        .collect()
}

struct Asf {
    bones: Vec<Bone>,
    root_order: Vec<(bool, usize)>, // (is_rotation, axis) per root AMC column
    root_axis_order: String,
    metres_per_unit: f64,
    degrees: bool,
}

fn read_asf(path: &Path) -> Result<Asf, IoError> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::Unreadable { path: path.to_path_buf(), reason: e.to_string() })?;
    let mut bones = vec![Bone { name: "root".into(), direction: Vector3::zeros(), length: 0.0, axis: UnitQuaternion::identity(), dofs: vec![], parent: None }];
    let mut root_order = Vec::new();
    let mut root_axis_order = "XYZ".to_string();
    let mut length_unit = 1.0;
    let mut degrees = true;
    let mut section = String::new();
    let mut current: Option<Bone> = None;
    let mut hierarchy: Vec<(usize, Vec<String>)> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let words: Vec<&str> = raw.split_whitespace().collect();
        if words.is_empty() || words[0].starts_with('#') {
            continue;
        }
        if words[0].starts_with(':') {
            section = words[0].to_ascii_lowercase();
            continue;
        }
        match section.as_str() {
            ":units" => match words[0] {
                "length" if words.len() > 1 => length_unit = nums(path, line, &words[1..2])?[0],
                "angle" if words.len() > 1 => degrees = !words[1].eq_ignore_ascii_case("rad"),
                _ => {}
            },
            ":root" => match words[0] {
                "order" => {
                    root_order.clear();
                    for w in &words[1..] {
                        let u = w.to_ascii_uppercase();
                        let axis = match u.chars().nth(1) { Some('X') => 0, Some('Y') => 1, Some('Z') => 2, _ => return Err(syntax(path, line, format!("bad root order entry '{w}'"))) };
                        root_order.push((u.starts_with('R'), axis));
                    }
                }
                "axis" if words.len() > 1 => root_axis_order = words[1].to_ascii_uppercase(),
                _ => {}
            },
            ":bonedata" => match words[0] {
                "begin" => current = Some(Bone { name: String::new(), direction: Vector3::zeros(), length: 0.0, axis: UnitQuaternion::identity(), dofs: vec![], parent: None }),
                "end" => {
                    let b = current.take().ok_or_else(|| syntax(path, line, "'end' without 'begin'"))?;
                    if b.name.is_empty() {
                        return Err(syntax(path, line, "bone without a name"));
                    }
                    bones.push(b);
                }
                key => {
                    let b = current.as_mut().ok_or_else(|| syntax(path, line, format!("'{key}' outside begin/end")))?;
                    match key {
                        "name" if words.len() > 1 => b.name = words[1].to_string(),
                        "direction" if words.len() >= 4 => {
                            let v = nums(path, line, &words[1..4])?;
                            // written to 6 digits; normalise so `length` is the bone length
                            b.direction = Vector3::new(v[0], v[1], v[2])
                                .try_normalize(1e-12)
                                .ok_or_else(|| syntax(path, line, "bone direction is zero"))?;
                        }
                        "length" if words.len() > 1 => b.length = nums(path, line, &words[1..2])?[0],
                        "axis" if words.len() >= 5 => {
                            let v = nums(path, line, &words[1..4])?;
                            b.axis = euler(words[4], [v[0], v[1], v[2]]);
                        }
                        "dof" => {
                            for w in &words[1..] {
                                let axis = match w.to_ascii_lowercase().as_str() {
                                    "rx" => 0, "ry" => 1, "rz" => 2,
                                    "l" => continue,
                                    other => return Err(syntax(path, line, format!("unsupported dof '{other}' (rx, ry, rz)"))),
                                };
                                b.dofs.push(axis);
                            }
                        }
                        _ => {}
                    }
                }
            },
            ":hierarchy" => {
                if words[0] == "begin" || words[0] == "end" {
                    continue;
                }
                hierarchy.push((line, words.iter().map(|w| w.to_string()).collect()));
            }
            _ => {}
        }
    }
    if bones.len() < 2 {
        return Err(IoError::Content { path: path.to_path_buf(), reason: "no bones in :bonedata".into() });
    }
    if root_order.is_empty() {
        return Err(IoError::Content { path: path.to_path_buf(), reason: ":root has no 'order'".into() });
    }
    let index: HashMap<String, usize> = bones.iter().enumerate().map(|(i, b)| (b.name.clone(), i)).collect();
    for (line, words) in &hierarchy {
        let p = *index.get(&words[0]).ok_or_else(|| syntax(path, *line, format!("unknown bone '{}' in :hierarchy", words[0])))?;
        for child in &words[1..] {
            let c = *index.get(child).ok_or_else(|| syntax(path, *line, format!("unknown bone '{child}' in :hierarchy")))?;
            if bones[c].parent.is_some() || c == 0 {
                return Err(syntax(path, *line, format!("bone '{child}' has two parents")));
            }
            bones[c].parent = Some(p);
        }
    }
    if let Some(orphan) = bones.iter().skip(1).find(|b| b.parent.is_none()) {
        return Err(IoError::Content { path: path.to_path_buf(), reason: format!("bone '{}' is not in :hierarchy", orphan.name) });
    }
    if !(length_unit > 0.0) {
        return Err(IoError::Content { path: path.to_path_buf(), reason: format!("units length {length_unit} must be positive") });
    }
    Ok(Asf { bones, root_order, root_axis_order, metres_per_unit: 0.0254 / length_unit, degrees })
}

/// The ASF beside an AMC: `NN.asf` for `NN_MM.amc`.
pub fn default_asf_for(amc: &Path) -> Option<PathBuf> {
    let stem = amc.file_stem()?.to_str()?;
    let subject = stem.split('_').next()?;
    Some(amc.with_file_name(format!("{subject}.asf")))
}

/// Reads an AMC motion with its ASF skeleton; `fps` is the capture rate (CMU: 120).
pub fn read_asf_amc(asf_path: &Path, amc_path: &Path, fps: f64) -> Result<HumanMotion, IoError> {
    if !asf_path.is_file() {
        return Err(IoError::Unreadable {
            path: asf_path.to_path_buf(),
            reason: format!("the skeleton file for {} is missing; fix: pass --asf FILE", amc_path.display()),
        });
    }
    let asf = read_asf(asf_path)?;
    let text = std::fs::read_to_string(amc_path).map_err(|e| IoError::Unreadable { path: amc_path.to_path_buf(), reason: e.to_string() })?;
    let index: HashMap<&str, usize> = asf.bones.iter().enumerate().map(|(i, b)| (b.name.as_str(), i)).collect();
    // order bones parent-first for FK and output
    let mut order = vec![0usize];
    let mut head = 0;
    while head < order.len() {
        let p = order[head];
        order.extend((0..asf.bones.len()).filter(|&c| asf.bones[c].parent == Some(p)));
        head += 1;
    }
    let position_of: HashMap<usize, usize> = order.iter().enumerate().map(|(k, &b)| (b, k)).collect();
    let leaves: Vec<usize> = order.iter().copied().filter(|&b| b != 0 && !asf.bones.iter().any(|c| c.parent == Some(b))).collect();
    let n = order.len() + leaves.len();
    let to_rad = if asf.degrees { 1.0 } else { 180.0 / std::f64::consts::PI };
    let s = asf.metres_per_unit;
    let zup = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);

    let mut frames: Vec<Vec<Option<Vec<f64>>>> = Vec::new();
    let mut frame_lines: Vec<usize> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let words: Vec<&str> = raw.split_whitespace().collect();
        if words.is_empty() || words[0].starts_with('#') || words[0].starts_with(':') {
            continue;
        }
        if words.len() == 1 && words[0].chars().all(|c| c.is_ascii_digit()) {
            frames.push(vec![None; asf.bones.len()]);
            frame_lines.push(line);
            continue;
        }
        let frame = frames.last_mut().ok_or_else(|| syntax(amc_path, line, "bone values before the first frame number"))?;
        let b = *index.get(words[0]).ok_or_else(|| syntax(amc_path, line, format!("unknown bone '{}' (not in {})", words[0], asf_path.display())))?;
        let expected = if b == 0 { asf.root_order.len() } else { asf.bones[b].dofs.len() };
        if words.len() - 1 != expected {
            return Err(syntax(amc_path, line, format!("bone '{}' has {} values, the ASF gives it {expected}", words[0], words.len() - 1)));
        }
        frame[b] = Some(nums(amc_path, line, &words[1..])?);
    }
    if frames.is_empty() {
        return Err(IoError::Content { path: amc_path.to_path_buf(), reason: "no frames".into() });
    }
    let bones_per_frame = frames[0].iter().filter(|v| v.is_some()).count();
    for (f, values) in frames.iter().enumerate() {
        let got = values.iter().filter(|v| v.is_some()).count();
        if got != bones_per_frame {
            return Err(IoError::Frame {
                path: amc_path.to_path_buf(),
                frame: f + 1,
                reason: format!("{got} bones given, the first frame gives {bones_per_frame} (line {}); the file may be truncated", frame_lines[f]),
            });
        }
    }
    let mut positions = Vec::with_capacity(frames.len() * n);
    let mut rotations = Vec::with_capacity(frames.len() * n);
    for (f, values) in frames.iter().enumerate() {
        if values[0].is_none() {
            return Err(IoError::Frame { path: amc_path.to_path_buf(), frame: f + 1, reason: format!("no root values (frame starts at line {}); the file may be truncated", frame_lines[f]) });
        }
        let mut g = vec![UnitQuaternion::identity(); asf.bones.len()];
        let mut p = vec![Vector3::zeros(); asf.bones.len()];
        let p_end = &mut p;
        for &b in &order {
            let bone = &asf.bones[b];
            if b == 0 {
                let v = values[0].as_ref().expect("checked");
                let mut t = Vector3::zeros();
                let mut ang = [0.0; 3];
                for (k, &(is_rot, axis)) in asf.root_order.iter().enumerate() {
                    if is_rot { ang[axis] = v[k] * to_rad; } else { t[axis] = v[k] * s; }
                }
                g[0] = bone.axis * euler(&asf.root_axis_order, ang) * bone.axis.inverse();
                p_end[0] = t;
                continue;
            }
            let parent = bone.parent.expect("non-root bones have parents");
            let mut ang = [0.0; 3];
            if let Some(v) = &values[b] {
                for (k, &axis) in bone.dofs.iter().enumerate() {
                    ang[axis] = v[k] * to_rad;
                }
            }
            let order_str: String = bone.dofs.iter().map(|a| ['X', 'Y', 'Z'][*a]).collect();
            let m = euler(&order_str, ang);
            g[b] = g[parent] * bone.axis * m * bone.axis.inverse();
            p_end[b] = p_end[parent] + g[b] * (bone.direction * bone.length * s);
        }
        let p = &*p_end;
        for &b in &order {
            // node of bone b sits at the bone's start (its parent's end), turned with the bone
            let start = asf.bones[b].parent.map(|q| p[q]).unwrap_or(p[0]);
            positions.push(zup * start);
            rotations.push(zup * g[b] * asf.bones[b].axis);
        }
        for &b in &leaves {
            positions.push(zup * p[b]);
            rotations.push(zup * g[b] * asf.bones[b].axis);
        }
    }
    let mut names: Vec<String> = order.iter().map(|&b| asf.bones[b].name.clone()).collect();
    let mut parents: Vec<Option<usize>> = order.iter().map(|&b| asf.bones[b].parent.map(|p| position_of[&p])).collect();
    for &b in &leaves {
        names.push(format!("{}_end", asf.bones[b].name));
        parents.push(Some(position_of[&b]));
    }
    let skeleton = Skeleton::new(names, parents).map_err(|source| IoError::Body { path: asf_path.to_path_buf(), source })?;
    let canonical = CanonicalMap::from_names(&skeleton, &CMU_CANONICAL)
        .map_err(|source| IoError::Body { path: asf_path.to_path_buf(), source })?;
    Ok(HumanMotion { skeleton, fps, n_frames: frames.len(), positions, rotations: Some(rotations), canonical, kind: "asf/amc".into() })
}

/// Canonical joints of the CMU ASF skeleton; each node is the start of the named bone.
pub const CMU_CANONICAL: [(BodyJoint, &str); 19] = [
    (BodyJoint::Pelvis, "root"),
    (BodyJoint::Spine, "upperback"),
    (BodyJoint::Chest, "thorax"),
    (BodyJoint::Neck, "lowerneck"),
    (BodyJoint::Head, "head"),
    (BodyJoint::LeftHip, "lfemur"),
    (BodyJoint::RightHip, "rfemur"),
    (BodyJoint::LeftKnee, "ltibia"),
    (BodyJoint::RightKnee, "rtibia"),
    (BodyJoint::LeftAnkle, "lfoot"),
    (BodyJoint::RightAnkle, "rfoot"),
    (BodyJoint::LeftToe, "ltoes"),
    (BodyJoint::RightToe, "rtoes"),
    (BodyJoint::LeftShoulder, "lhumerus"),
    (BodyJoint::RightShoulder, "rhumerus"),
    (BodyJoint::LeftElbow, "lradius"),
    (BodyJoint::RightElbow, "rradius"),
    (BodyJoint::LeftWrist, "lwrist"),
    (BodyJoint::RightWrist, "rwrist"),
];
