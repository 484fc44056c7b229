//! BVH reader: any channel order and rotation order, position channels on any joint, End Sites
//! kept as `<parent>_end` joints. Output: world-space [`HumanMotion`], Z up, metres.
//!
//! Local transform of a joint: translation = its position channels if it has them, else its
//! OFFSET; rotation = R_c1(a1)·R_c2(a2)·R_c3(a3) over its rotation channels in the listed order
//! (degrees). World: p = p_parent + R_parent·t, R = R_parent·R_local. The file's Y-up frame maps
//! to Z-up by a +90° rotation about X: (x, y, z) → (x, −z, y).

use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};

use super::{IoError, LengthUnit};
use crate::body::{BodyJoint, CanonicalMap, HumanMotion, Skeleton};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Channel {
    Pos(usize),
    Rot(usize),
}

struct BvhJoint {
    name: String,
    parent: Option<usize>,
    offset: Vector3<f64>,
    channels: Vec<Channel>,
}

struct Tokens<'a> {
    items: Vec<(usize, &'a str)>,
    at: usize,
    path: &'a Path,
}

impl<'a> Tokens<'a> {
    fn new(text: &'a str, path: &'a Path) -> Self {
        let items = text
            .lines()
            .enumerate()
            .flat_map(|(i, l)| l.split_whitespace().map(move |t| (i + 1, t)))
            .collect();
        Self { items, at: 0, path }
    }
    fn line(&self) -> usize {
        self.items.get(self.at).or(self.items.last()).map(|t| t.0).unwrap_or(1)
    }
    fn err(&self, reason: impl Into<String>) -> IoError {
        IoError::Syntax { path: self.path.to_path_buf(), line: self.line(), reason: reason.into() }
    }
    fn next(&mut self, what: &str) -> Result<&'a str, IoError> {
        let t = self.items.get(self.at).map(|t| t.1).ok_or_else(|| self.err(format!("file ends where {what} was expected")))?;
        self.at += 1;
        Ok(t)
    }
    fn expect(&mut self, word: &str) -> Result<(), IoError> {
        let t = self.next(word)?;
        if t.eq_ignore_ascii_case(word) { Ok(()) } else {
            self.at -= 1;
            Err(self.err(format!("expected '{word}', found '{t}'")))
        }
    }
    fn number(&mut self, what: &str) -> Result<f64, IoError> {
        let t = self.next(what)?;
        let v: f64 = t.parse().map_err(|_| {
            self.at -= 1;
            self.err(format!("expected a number for {what}, found '{t}'"))
        })?;
        if !v.is_finite() {
            self.at -= 1;
            return Err(self.err(format!("{what} is not finite ('{t}')")));
        }
        Ok(v)
    }
    fn peek(&self) -> Option<&'a str> {
        self.items.get(self.at).map(|t| t.1)
    }
}

fn parse_joint(tok: &mut Tokens<'_>, joints: &mut Vec<BvhJoint>, parent: Option<usize>, name: String) -> Result<(), IoError> {
    tok.expect("{")?;
    tok.expect("OFFSET")?;
    let offset = Vector3::new(tok.number("OFFSET x")?, tok.number("OFFSET y")?, tok.number("OFFSET z")?);
    tok.expect("CHANNELS")?;
    let count = tok.number("channel count")?;
    if !(0.0..=6.0).contains(&count) || count.fract() != 0.0 {
        return Err(tok.err(format!("joint '{name}' declares {count} channels (0..6 allowed)")));
    }
    let mut channels = Vec::new();
    for _ in 0..count as usize {
        let c = tok.next("channel name")?;
        let axis = match c.chars().next().map(|ch| ch.to_ascii_uppercase()) {
            Some('X') => 0,
            Some('Y') => 1,
            Some('Z') => 2,
            _ => return Err(tok.err(format!("unknown channel '{c}' on joint '{name}'"))),
        };
        let lower = c.to_ascii_lowercase();
        channels.push(if lower.ends_with("position") {
            Channel::Pos(axis)
        } else if lower.ends_with("rotation") {
            Channel::Rot(axis)
        } else {
            return Err(tok.err(format!("unknown channel '{c}' on joint '{name}'")));
        });
    }
    let me = joints.len();
    joints.push(BvhJoint { name: name.clone(), parent, offset, channels });
    loop {
        let t = tok.next("JOINT, End Site or '}'")?;
        match t.to_ascii_uppercase().as_str() {
            "JOINT" => {
                let child = tok.next("joint name")?.to_string();
                parse_joint(tok, joints, Some(me), child)?;
            }
            "END" => {
                tok.expect("Site")?;
                tok.expect("{")?;
                tok.expect("OFFSET")?;
                let offset = Vector3::new(tok.number("OFFSET x")?, tok.number("OFFSET y")?, tok.number("OFFSET z")?);
                tok.expect("}")?;
                joints.push(BvhJoint { name: format!("{name}_end"), parent: Some(me), offset, channels: vec![] });
            }
            "}" => return Ok(()),
            _ => {
                tok.at -= 1;
                return Err(tok.err(format!("expected JOINT, End Site or '}}' inside '{name}', found '{t}'")));
            }
        }
    }
}

/// Reads a BVH file. `units` overrides the unit inferred from the rest-pose height.
pub fn read_bvh(path: &Path, units: Option<LengthUnit>) -> Result<HumanMotion, IoError> {
    let text = std::fs::read_to_string(path).map_err(|e| IoError::Unreadable { path: path.to_path_buf(), reason: e.to_string() })?;
    parse_bvh(&text, path, units)
}

/// Parses BVH text; `path` names the source in errors.
pub fn parse_bvh(text: &str, path: &Path, units: Option<LengthUnit>) -> Result<HumanMotion, IoError> {
    let mut tok = Tokens::new(text, path);
    tok.expect("HIERARCHY")?;
    let mut joints = Vec::new();
    while tok.peek().map(|t| t.eq_ignore_ascii_case("ROOT")).unwrap_or(false) {
        tok.next("ROOT")?;
        let name = tok.next("root name")?.to_string();
        parse_joint(&mut tok, &mut joints, None, name)?;
    }
    if joints.is_empty() {
        return Err(tok.err("no ROOT joint in HIERARCHY"));
    }
    tok.expect("MOTION")?;
    tok.expect("Frames:")?;
    let frames = tok.number("frame count")?;
    if frames < 1.0 || frames.fract() != 0.0 {
        return Err(tok.err(format!("frame count {frames} must be a positive integer")));
    }
    let frames = frames as usize;
    tok.expect("Frame")?;
    tok.expect("Time:")?;
    let dt = tok.number("frame time")?;
    if dt <= 0.0 {
        return Err(tok.err(format!("frame time {dt} s must be positive")));
    }
    let n_channels: usize = joints.iter().map(|j| j.channels.len()).sum();
    let values_start = tok.at;
    let available = tok.items.len() - values_start;
    if available < frames * n_channels {
        let complete = available / n_channels.max(1);
        return Err(IoError::Frame {
            path: path.to_path_buf(),
            frame: complete,
            reason: format!(
                "file is truncated: {frames} frames declared, {complete} complete ({} of {} values); fix: re-export the file",
                available,
                frames * n_channels
            ),
        });
    }
    let mut values = Vec::with_capacity(frames * n_channels);
    for k in 0..frames * n_channels {
        let v = tok.number("channel value").map_err(|e| match e {
            IoError::Syntax { line, reason, .. } => IoError::Frame {
                path: path.to_path_buf(),
                frame: k / n_channels,
                reason: format!("line {line}: {reason}"),
            },
            other => other,
        })?;
        values.push(v);
    }

    // Units from the rest pose (offsets only), vertical = file Y.
    let mut rest = vec![Vector3::zeros(); joints.len()];
    for (i, j) in joints.iter().enumerate() {
        rest[i] = j.parent.map(|p| rest[p]).unwrap_or_else(Vector3::zeros) + j.offset;
    }
    let (lo, hi) = rest.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.y), b.max(p.y)));
    let height = hi - lo;
    let unit = match units {
        Some(u) => u,
        None => LengthUnit::infer_from_height(height).ok_or(IoError::Units { path: path.to_path_buf(), height })?,
    };
    let scale = unit.metres_per_unit();
    let zup_from_yup = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);

    let n = joints.len();
    let mut positions = Vec::with_capacity(frames * n);
    let mut rotations = Vec::with_capacity(frames * n);
    let mut world_p = vec![Vector3::zeros(); n];
    let mut world_r = vec![UnitQuaternion::identity(); n];
    for f in 0..frames {
        let mut k = f * n_channels;
        for (i, j) in joints.iter().enumerate() {
            let mut t = j.offset;
            let mut has_pos = false;
            let mut r = UnitQuaternion::identity();
            for c in &j.channels {
                let v = values[k];
                k += 1;
                match *c {
                    Channel::Pos(a) => {
                        if !has_pos {
                            t = Vector3::zeros();
                            has_pos = true;
                        }
                        t[a] = v;
                    }
                    Channel::Rot(a) => {
                        r *= UnitQuaternion::from_axis_angle(&Vector3::ith_axis(a), v.to_radians());
                    }
                }
            }
            let t = t * scale;
            match j.parent {
                None => {
                    world_p[i] = t;
                    world_r[i] = r;
                }
                Some(p) => {
                    world_p[i] = world_p[p] + world_r[p] * t;
                    world_r[i] = world_r[p] * r;
                }
            }
        }
        positions.extend(world_p.iter().map(|p| zup_from_yup * p));
        rotations.extend(world_r.iter().map(|r| zup_from_yup * r));
    }
    let mut names: Vec<String> = joints.iter().map(|j| j.name.clone()).collect();
    let mut parents: Vec<Option<usize>> = joints.iter().map(|j| j.parent).collect();
    // A root whose only child has its own position channels (Bandai's joint_Root above Hips) is
    // a placement frame, not a body joint: drop it so the child (in world pose) becomes the root.
    let children: Vec<usize> = (0..n).filter(|&i| parents[i] == Some(0)).collect();
    let child_translates = children.len() == 1 && joints[children[0]].channels.iter().any(|c| matches!(c, Channel::Pos(_)));
    if n > 1 && child_translates && parents.iter().filter(|p| p.is_none()).count() == 1 {
        names.remove(0);
        parents.remove(0);
        for p in parents.iter_mut() {
            *p = match *p { Some(0) | None => None, Some(i) => Some(i - 1) };
        }
        let (mut p2, mut r2) = (Vec::with_capacity(frames * (n - 1)), Vec::with_capacity(frames * (n - 1)));
        for f in 0..frames {
            p2.extend_from_slice(&positions[f * n + 1..(f + 1) * n]);
            r2.extend_from_slice(&rotations[f * n + 1..(f + 1) * n]);
        }
        positions = p2;
        rotations = r2;
    }
    let skeleton = Skeleton::new(names, parents).map_err(|source| IoError::Body { path: path.to_path_buf(), source })?;
    let canonical = canonical_by_alias(&skeleton, path)?;
    // Frame times are written rounded (0.0333333): snap rates within 0.01 % of an integer.
    let fps = if ((1.0 / dt) - (1.0 / dt).round()).abs() < 1e-4 * (1.0 / dt) { (1.0 / dt).round() } else { 1.0 / dt };
    Ok(HumanMotion { skeleton, fps, n_frames: frames, positions, rotations: Some(rotations), canonical, kind: "bvh".into() })
}

/// Joint-name aliases of common BVH rigs (Bandai Namco, Mixamo, CMU-BVH, SFU), first match wins.
const ALIASES: [(BodyJoint, &[&str]); 19] = [
    (BodyJoint::Pelvis, &["hips", "pelvis", "hip", "root"]),
    (BodyJoint::Spine, &["spine", "spine1", "abdomen"]),
    (BodyJoint::Chest, &["chest", "spine2", "spine1", "chest2"]),
    (BodyJoint::Neck, &["neck", "neck1"]),
    (BodyJoint::Head, &["head"]),
    (BodyJoint::LeftHip, &["upperleg_l", "leftupleg", "lefthip", "lthigh", "l_thigh", "leftthigh"]),
    (BodyJoint::RightHip, &["upperleg_r", "rightupleg", "righthip", "rthigh", "r_thigh", "rightthigh"]),
    (BodyJoint::LeftKnee, &["lowerleg_l", "leftleg", "leftknee", "lshin", "l_calf", "leftshin"]),
    (BodyJoint::RightKnee, &["lowerleg_r", "rightleg", "rightknee", "rshin", "r_calf", "rightshin"]),
    (BodyJoint::LeftAnkle, &["foot_l", "leftfoot", "leftankle", "l_foot"]),
    (BodyJoint::RightAnkle, &["foot_r", "rightfoot", "rightankle", "r_foot"]),
    (BodyJoint::LeftToe, &["toes_l", "lefttoebase", "lefttoe", "l_toe0", "lefttoes"]),
    (BodyJoint::RightToe, &["toes_r", "righttoebase", "righttoe", "r_toe0", "righttoes"]),
    (BodyJoint::LeftShoulder, &["upperarm_l", "leftarm", "leftshoulder_arm", "l_upperarm", "leftupperarm"]),
    (BodyJoint::RightShoulder, &["upperarm_r", "rightarm", "rightshoulder_arm", "r_upperarm", "rightupperarm"]),
    (BodyJoint::LeftElbow, &["lowerarm_l", "leftforearm", "leftelbow", "l_forearm", "leftlowerarm"]),
    (BodyJoint::RightElbow, &["lowerarm_r", "rightforearm", "rightelbow", "r_forearm", "rightlowerarm"]),
    (BodyJoint::LeftWrist, &["hand_l", "lefthand", "leftwrist", "l_hand"]),
    (BodyJoint::RightWrist, &["hand_r", "righthand", "rightwrist", "r_hand"]),
];

/// Maps a mocap skeleton onto the canonical joints by name (case-insensitive, rig prefixes such
/// as `mixamorig:` dropped); fails listing the joints it could not find.
pub fn canonical_by_alias(skeleton: &Skeleton, path: &Path) -> Result<CanonicalMap, IoError> {
    let norm: Vec<String> = skeleton
        .names
        .iter()
        .map(|n| n.rsplit(':').next().unwrap_or(n).to_ascii_lowercase())
        .collect();
    let mut pairs = Vec::new();
    let mut missing = Vec::new();
    let mut used = std::collections::HashSet::new();
    for (joint, aliases) in ALIASES {
        let found = aliases.iter().find_map(|a| norm.iter().position(|n| n == a).filter(|i| !used.contains(i)));
        match found {
            Some(i) => {
                used.insert(i);
                pairs.push((joint, skeleton.names[i].as_str()));
            }
            None if matches!(joint, BodyJoint::Spine | BodyJoint::Chest | BodyJoint::Neck) => {}
            None => missing.push(joint.name()),
        }
    }
    if !missing.is_empty() {
        return Err(IoError::Content {
            path: path.to_path_buf(),
            reason: format!(
                "cannot map the skeleton onto the body joints {}; joints in the file: {}",
                missing.join(", "),
                skeleton.names.join(", ")
            ),
        });
    }
    CanonicalMap::from_names(skeleton, &pairs).map_err(|source| IoError::Body { path: path.to_path_buf(), source })
}
