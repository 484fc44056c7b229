//! `mimic inspect <file>...`: what an input holds (kind, rate, frames, people, joints, height,
//! duration, distance, and for 3DB the camera facts and per-track locking figures).

use std::path::PathBuf;

use clap::Args;
use serde_json::json;

use mimic::body::{BodyJoint, lock_bones};
use mimic::config::Config;
use mimic::io::{MotionInput, VideoInfo, read_input, sam3d};
use mimic::perceive::{Observations, is_observations_file};

use super::Outcome;

#[derive(Debug, Args)]
pub struct InspectArgs {
    /// Input file(s): a video (.mp4, .mov, .mkv, .webm, .avi), .bvh, .amc, a mimic 3DB sequence .npz, or 3DB person .npz files of one frame.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// ASF skeleton for an .amc input (default: NN.asf beside NN_MM.amc).
    #[arg(long, value_name = "FILE")]
    pub asf: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: InspectArgs, config: &Config) -> anyhow::Result<Outcome> {
    let mut input = config.input.clone();
    if let Some(asf) = &args.asf {
        input.asf = asf.to_string_lossy().into_owned();
    }
    let first = &args.inputs[0];
    let is_video = mimic::pipeline::is_video_path(first);
    let report = if is_video {
        video_report(first)?
    } else if is_observations_file(first) {
        observations_report(&Observations::read(first)?)
    } else { match read_input(&args.inputs, &input)? {
        MotionInput::Mocap(m) => {
            let (_, lock) = lock_bones(&m)?;
            let feet_min: Vec<f64> = (0..m.n_frames)
                .filter_map(|f| {
                    [BodyJoint::LeftToe, BodyJoint::RightToe, BodyJoint::LeftHeel, BodyJoint::RightHeel]
                        .iter()
                        .filter_map(|&j| m.canonical_position(f, j).map(|p| p.z))
                        .reduce(f64::min)
                })
                .collect();
            let mut sorted = feet_min.clone();
            json!({
                "kind": m.kind,
                "fps": m.fps,
                "frames": m.n_frames,
                "people": 1,
                "joints": m.n_joints(),
                "frame": "world, Z up, metres",
                "head_joint_height_m": m.head_joint_height_m(Some(0.0)),
                "subject_height_m": m.stature_estimate_m(Some(0.0)),
                "duration_s": m.duration_s(),
                "distance_travelled_m": m.distance_travelled_m(),
                "lowest_foot_point_median_m": mimic::body::median(&mut sorted),
                "locking": { "mean_joint_displacement_m": lock.mean_joint_displacement_m, "bone_length_cv_before": lock.bone_length_cv_before },
            })
        }
        MotionInput::Sam3d(seq) => {
            let tracks = seq.tracks();
            let all: Vec<&sam3d::Sam3dPerson> = seq.detections.iter().map(|d| &d.person).collect();
            let recovered = sam3d::recover_intrinsics(&all);
            let focal: Vec<f64> = seq.detections.iter().filter_map(|d| d.person.focal_length()).collect();
            let mut per_track = Vec::new();
            for (id, dets) in &tracks {
                let Some(motion) = sam3d::track_motion(dets, seq.fps) else { continue };
                let (_, lock) = lock_bones(&motion)?;
                let identity = sam3d::track_identity(dets);
                per_track.push(json!({
                    "track": id,
                    "frames": dets.len(),
                    "first_frame": dets[0].frame_index,
                    "camera_distance_m": dets[0].person.cam_t().norm(),
                    "head_joint_height_m": motion.head_joint_height_m(None),
                    "subject_height_m": motion.stature_estimate_m(None),
                    "distance_travelled_m": motion.distance_travelled_m(),
                    "locking": { "mean_joint_displacement_m": lock.mean_joint_displacement_m, "bone_length_cv_before": lock.bone_length_cv_before },
                    "identity_shape_params_norm": identity.map(|i| i.shape_params.iter().map(|v| v * v).sum::<f64>().sqrt()),
                }));
            }
            json!({
                "kind": "sam3d_body",
                "fps": seq.fps,
                "frames": seq.n_frames,
                "people": tracks.len(),
                "detections": seq.detections.len(),
                "joints": 127,
                "frame": "camera (OpenCV: x right, y down, z forward), metres",
                "duration_s": if seq.n_frames > 1 { (seq.n_frames - 1) as f64 / seq.fps } else { 0.0 },
                "camera": {
                    "image_size_px": if seq.image_width_px > 0 { json!([seq.image_width_px, seq.image_height_px]) } else { json!(null) },
                    "focal_length_px": focal.first(),
                    "recovered_from_keypoints": recovered,
                },
                "tracks": per_track,
            })
        }
    } };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_text(&report, 0);
    }
    Ok(Outcome::Pass)
}

/// What an observation file holds: backend, camera, people per frame, tracks.
fn observations_report(o: &Observations) -> serde_json::Value {
    let mut tracks: std::collections::BTreeMap<usize, (usize, usize, usize, f64, f64)> = Default::default();
    for (f, frame) in o.frames.iter().enumerate() {
        for p in &frame.people {
            let Some(id) = p.track_id else { continue };
            let pelvis = o.keypoint_set.canonical(&p.keypoints_in_camera)[BodyJoint::Pelvis.index()];
            let e = tracks.entry(id).or_insert((0, f, f, 0.0, 0.0));
            e.0 += 1;
            e.2 = f;
            e.3 += pelvis.norm();
            e.4 += p.placement_rms_px;
        }
    }
    let per_track: Vec<serde_json::Value> = tracks
        .iter()
        .map(|(id, (n, first, last, dist, rms))| {
            json!({ "track": id, "frames": n, "first_frame": first, "last_frame": last, "pelvis_distance_m_mean": dist / *n as f64, "placement_rms_px_mean": rms / *n as f64 })
        })
        .collect();
    let frames_with_people = o.frames.iter().filter(|f| !f.people.is_empty()).count();
    json!({
        "kind": "observations",
        "backend": o.backend,
        "keypoint_set": o.keypoint_set,
        "fps": o.fps,
        "frames": o.frames.len(),
        "frames_with_people": frames_with_people,
        "detections": o.people_count(),
        "most_people_in_a_frame": o.frames.iter().map(|f| f.people.len()).max().unwrap_or(0),
        "frame": "camera (OpenCV: x right, y down, z forward), metres",
        "duration_s": o.frames.last().map(|f| f.time_s).unwrap_or(0.0),
        "camera": { "image_size_px": [o.image_width_px, o.image_height_px], "focal_length_px": o.intrinsics.focal_px, "principal_point_px": [o.intrinsics.cx_px, o.intrinsics.cy_px] },
        "untracked_detections": o.frames.iter().flat_map(|f| &f.people).filter(|p| p.track_id.is_none()).count(),
        "tracks": per_track,
    })
}

/// What a video holds: codec, displayed size, rate, frames, duration, rotation.
fn video_report(path: &std::path::Path) -> anyhow::Result<serde_json::Value> {
    let info = VideoInfo::probe(path)?;
    let steps: Vec<f64> = info.timestamps_s.windows(2).map(|w| w[1] - w[0]).collect();
    let (shortest, longest) = steps.iter().fold((f64::INFINITY, 0.0f64), |(a, b), d| (a.min(*d), b.max(*d)));
    Ok(json!({
        "kind": "video",
        "codec": info.codec,
        "fps": info.fps,
        "frames": info.frame_count(),
        "size_px": [info.width, info.height],
        "rotation_deg": info.rotation_deg,
        "duration_s": info.timestamps_s.last(),
        "variable_frame_rate": !steps.is_empty() && longest - shortest > 0.25 / info.fps,
        "frame_interval_s": { "shortest": if steps.is_empty() { 0.0 } else { shortest }, "longest": longest },
    }))
}

fn print_text(v: &serde_json::Value, indent: usize) {
    let pad = " ".repeat(indent);
    if let Some(map) = v.as_object() {
        for (k, val) in map {
            match val {
                serde_json::Value::Object(_) => {
                    println!("{pad}{k}:");
                    print_text(val, indent + 2);
                }
                serde_json::Value::Array(items) if items.iter().any(|i| i.is_object()) => {
                    println!("{pad}{k}:");
                    for item in items {
                        println!("{pad}  -");
                        print_text(item, indent + 4);
                    }
                }
                serde_json::Value::Number(n) if n.as_f64().map(|x| x.fract() != 0.0).unwrap_or(false) => {
                    println!("{pad}{k}: {:.4}", n.as_f64().unwrap_or(0.0));
                }
                _ => println!("{pad}{k}: {val}"),
            }
        }
    }
}
