//! `<stem>.mcap`: the run as a Foxglove log, one message per frame and channel, log time = the
//! frame's time. `/tf` carries `foxglove.FrameTransforms` (every G1 link and every human joint
//! under `world`; quaternions xyzw as Foxglove defines them); per track, the human skeleton as
//! `foxglove.SceneUpdate` lines (the 3D panel draws it) and JSON channels with their JSON
//! schemas: joint states, contact flags, per-frame metrics.

use std::path::Path;
use std::sync::Arc;

use foxglove::messages::{Color, FrameTransform, FrameTransforms, LinePrimitive, Point3, Quaternion, SceneEntity, SceneUpdate, Timestamp, Vector3};
use foxglove::{Context, PartialMetadata, RawChannel, Schema};
use nalgebra::Isometry3;
use serde_json::json;

use crate::pipeline::{TrackRun, ValidateRun};

/// Topic names, per track where they start with `/track_<id>`.
pub const TF_TOPIC: &str = "/tf";

#[derive(Debug, thiserror::Error)]
pub enum McapError {
    #[error("{path}: writing the MCAP log failed: {reason}")]
    Write { path: String, reason: String },
}

const JOINT_STATES_SCHEMA: &str = r#"{"type":"object","title":"mimic.JointStates","description":"Robot joint positions (rad) in MJCF order","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"name":{"type":"array","items":{"type":"string"}},"position":{"type":"array","items":{"type":"number"}}}}"#;
const CONTACTS_SCHEMA: &str = r#"{"type":"object","title":"mimic.FootContacts","description":"Per foot: in contact in the MuJoCo replay, in rapier, and the human contact retargeting planted","properties":{"mujoco":{"type":"object","additionalProperties":{"type":"boolean"}},"rapier":{"type":"object","additionalProperties":{"type":"boolean"}},"human":{"type":"object","additionalProperties":{"type":"number"}}}}"#;
const METRICS_SCHEMA: &str = r#"{"type":"object","title":"mimic.FrameMetrics","description":"Per-frame validation figures (units in the names)","properties":{"foot_height_mm":{"type":"object","additionalProperties":{"type":"number"}},"sliding_mm":{"type":"object","additionalProperties":{"type":["number","null"]}},"penetration_mm":{"type":"number"},"pelvis_acceleration_g":{"type":"number"},"assist_force_fraction":{"type":["number","null"]},"tracking_error_mm":{"type":["number","null"]},"failed":{"type":"boolean"}}}"#;

/// Writes the log to `path` (which must not exist).
pub fn write_mcap(run: &ValidateRun, path: &Path) -> Result<(), McapError> {
    let err = |e: &dyn std::fmt::Display| McapError::Write { path: path.display().to_string(), reason: e.to_string() };
    let ctx = Context::new();
    let writer = ctx.mcap_writer().create_new_buffered_file(path).map_err(|e| err(&e))?;
    let tf = ctx.channel_builder(TF_TOPIC).build::<FrameTransforms>();
    let json_channel = |topic: String, name: &str, schema: &'static str| -> Result<Arc<RawChannel>, McapError> {
        ctx.channel_builder(topic).message_encoding("json").schema(Schema::new(name, "jsonschema", schema.as_bytes())).build_raw().map_err(|e| err(&e))
    };
    let joint_names = &run.validator.robot.joints;
    let link_names: Vec<String> = run.validator.model.links.iter().map(|l| l.name.clone()).collect();
    for t in &run.tracks {
        let skeleton = ctx.channel_builder(format!("/track_{}/human_skeleton", t.id)).build::<SceneUpdate>();
        let joints = json_channel(format!("/track_{}/joint_states", t.id), "mimic.JointStates", JOINT_STATES_SCHEMA)?;
        let contacts = json_channel(format!("/track_{}/contacts", t.id), "mimic.FootContacts", CONTACTS_SCHEMA)?;
        let metrics = json_channel(format!("/track_{}/metrics", t.id), "mimic.FrameMetrics", METRICS_SCHEMA)?;
        let failed = failed_frames(t);
        let fps = t.retarget.motion.fps;
        for f in 0..t.retarget.motion.n_frames() {
            let time_s = (t.first_frame + f) as f64 / fps;
            let meta = PartialMetadata { log_time: Some((time_s * 1e9).round() as u64) };
            let stamp = Timestamp::new(time_s.floor() as u32, ((time_s.fract()) * 1e9) as u32);
            let poses = run.validator.model.forward_kinematics(&t.retarget.motion.world_from_root(f), &t.retarget.motion.q[f]).map_err(|e| err(&e))?;
            let mut transforms: Vec<FrameTransform> = poses.iter().zip(&link_names).map(|(p, name)| frame(stamp, &format!("track_{}/g1/{name}", t.id), p)).collect();
            for (j, name) in t.human.skeleton.names.iter().enumerate() {
                let p = t.human.position(f, j);
                transforms.push(frame(stamp, &format!("track_{}/human/{name}", t.id), &Isometry3::translation(p.x, p.y, p.z)));
            }
            tf.log_with_meta(&FrameTransforms { transforms }, meta);
            skeleton.log_with_meta(&skeleton_update(t, f, stamp), meta);
            let js = json!({ "timestamp": { "sec": stamp.sec(), "nsec": stamp.nsec() }, "name": joint_names, "position": t.retarget.motion.q[f] });
            joints.log_with_meta(js.to_string().as_bytes(), meta);
            contacts.log_with_meta(contact_message(t, f).to_string().as_bytes(), meta);
            metrics.log_with_meta(metric_message(t, f, failed.contains(&f)).to_string().as_bytes(), meta);
        }
    }
    writer.close().map_err(|e| err(&e))?;
    Ok(())
}

fn frame(stamp: Timestamp, child: &str, p: &Isometry3<f64>) -> FrameTransform {
    let q = p.rotation.quaternion();
    FrameTransform {
        timestamp: Some(stamp),
        parent_frame_id: "world".into(),
        child_frame_id: child.into(),
        translation: Some(Vector3 { x: p.translation.x, y: p.translation.y, z: p.translation.z }),
        rotation: Some(Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }),
    }
}

/// The human's bones at frame `f` as one line list in the world frame.
fn skeleton_update(t: &TrackRun, f: usize, stamp: Timestamp) -> SceneUpdate {
    let h = &t.human;
    let points: Vec<Point3> = h
        .skeleton
        .parents
        .iter()
        .enumerate()
        .filter_map(|(j, p)| p.map(|p| [h.position(f, p), h.position(f, j)]))
        .flatten()
        .map(|v| Point3 { x: v.x, y: v.y, z: v.z })
        .collect();
    let line = LinePrimitive {
        r#type: 2, // LINE_LIST: segments 0–1, 2–3, …
        pose: None,
        thickness: 0.02,
        scale_invariant: false,
        points,
        color: Some(Color { r: 1.0, g: 0.78, b: 0.24, a: 1.0 }),
        colors: Vec::new(),
        indices: Vec::new(),
    };
    SceneUpdate { deletions: Vec::new(), entities: vec![SceneEntity { timestamp: Some(stamp), frame_id: "world".into(), id: format!("human_{}", t.id), lines: vec![line], ..Default::default() }] }
}

/// Frames named by any failed per-frame check of the track.
pub fn failed_frames(t: &TrackRun) -> std::collections::BTreeSet<usize> {
    t.report.verdict.failed.iter().flat_map(|c| c.frames.iter().copied()).collect()
}

fn contact_message(t: &TrackRun, f: usize) -> serde_json::Value {
    let s = &t.report.series;
    let at = |m: &std::collections::BTreeMap<String, Vec<bool>>| m.iter().map(|(k, v)| (k.clone(), json!(v.get(f).copied().unwrap_or(false)))).collect::<serde_json::Map<_, _>>();
    let human: serde_json::Map<String, serde_json::Value> = match &t.contact_probability {
        Some(p) => [("left", p[f][0]), ("right", p[f][1])].into_iter().map(|(k, v)| (k.to_string(), json!(v))).collect(),
        None => [("left", 0), ("right", 1)].into_iter().map(|(k, i)| (k.to_string(), json!(if t.retarget.human_contact[i][f] { 1.0 } else { 0.0 }))).collect(),
    };
    json!({ "mujoco": at(&s.mujoco_contact), "rapier": at(&s.rapier_contact), "human": human })
}

fn metric_message(t: &TrackRun, f: usize, failed: bool) -> serde_json::Value {
    let s = &t.report.series;
    let num = |v: Option<f64>| v.filter(|x| x.is_finite()).map(|x| json!(x)).unwrap_or(serde_json::Value::Null);
    let per_foot = |m: &std::collections::BTreeMap<String, Vec<f64>>, k: f64| m.iter().map(|(n, v)| (n.clone(), num(v.get(f).map(|x| x * k)))).collect::<serde_json::Map<_, _>>();
    json!({
        "foot_height_mm": per_foot(&s.foot_height_m, 1000.0),
        "sliding_mm": per_foot(&s.sliding_mm, 1.0),
        "penetration_mm": s.penetration_mm.get(f).copied().unwrap_or(0.0),
        "pelvis_acceleration_g": s.pelvis_acceleration_g.get(f).copied().unwrap_or(0.0),
        "assist_force_fraction": num(s.assist_force_fraction.get(f).copied()),
        "tracking_error_mm": num(s.tracking_error_mm.get(f).copied()),
        "failed": failed,
    })
}
