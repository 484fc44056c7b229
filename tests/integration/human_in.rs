//! Human motion in: real 3DB outputs and real mocap, checked against numbers computed here
//! independently from the raw files.

use std::path::{Path, PathBuf};

use mimic::body::{BodyJoint, bone_lengths, lock_bones, mhr, rig};
use mimic::config::InputSection;
use mimic::io::{MotionInput, Sam3dPerson, Sam3dSequence, Sam3dDetection, asf_amc, read_input, sam3d};

pub fn shared() -> PathBuf {
    crate::common::paths()
        .shared_data()
        .expect("the shared test data folder (../shared/data) is missing; set MIMIC_SHARED_DATA=/path/to/shared/data")
}

fn samples() -> Vec<Sam3dPerson> {
    (0..4).map(|i| Sam3dPerson::read_npz(&shared().join(format!("sam3d_body/img_subj0{i}.npz"))).unwrap()).collect()
}

fn mocap(path: &Path) -> mimic::body::HumanMotion {
    match read_input(&[path.to_path_buf()], &InputSection::default()).unwrap() {
        MotionInput::Mocap(m) => m,
        _ => panic!("not mocap"),
    }
}

#[test]
fn the_four_3db_samples_load_as_one_frame_with_four_people() {
    let files: Vec<PathBuf> = (0..4).map(|i| shared().join(format!("sam3d_body/img_subj0{i}.npz"))).collect();
    match read_input(&files, &InputSection::default()).unwrap() {
        MotionInput::Sam3d(seq) => {
            assert_eq!(seq.n_frames, 1);
            assert_eq!(seq.detections.len(), 4);
            assert_eq!(seq.tracks().len(), 4);
        }
        _ => panic!("expected 3DB observations"),
    }
}

#[test]
fn rig_fk_from_each_3db_sample_reproduces_its_body_joint_coords_within_1mm() {
    let skeleton = mhr::skeleton();
    for (i, person) in samples().iter().enumerate() {
        let joints = person.points("pred_joint_coords");
        let rots = person.joint_rotations_in_camera();
        let pose = rig::local_pose(&skeleton, &joints, &rots);
        // FK from the root's pose with the recovered locals and offsets only
        let (fk, _) = rig::forward(&skeleton, &pose);
        let mut worst: f64 = 0.0;
        for j in (0..skeleton.len()).filter(|&j| mhr::is_body_joint(&skeleton, j)) {
            worst = worst.max((fk[j] - joints[j]).norm());
        }
        assert!(worst < 1e-3, "subject {i}: FK error {worst} m");
        // and the local rotations are proper: the flipped-frame positions agree with the
        // unflipped rotations only under F = diag(1,-1,-1); without it the legs would not chain.
        let pelvis = skeleton.require("root").unwrap();
        let hip = skeleton.require("l_upleg").unwrap();
        let off = pose.offsets[hip];
        assert!(off.norm() > 0.05 && off.norm() < 0.2, "subject {i}: pelvis-hip offset {} m", off.norm());
        assert!(pose.offsets[pelvis].norm() > 0.5, "pelvis sits ~0.9 m above body_world");
    }
}

#[test]
fn recovered_local_offsets_agree_across_the_four_subjects_up_to_scale() {
    // Independent of any one subject: the rest skeleton is shared, so the direction of each leg
    // bone in its parent frame is the same for all four people.
    let skeleton = mhr::skeleton();
    let people = samples();
    for name in ["l_lowleg", "l_foot", "r_lowleg", "r_foot", "c_spine1", "c_neck"] {
        let j = skeleton.require(name).unwrap();
        let dirs: Vec<_> = people
            .iter()
            .map(|p| rig::local_pose(&skeleton, &p.points("pred_joint_coords"), &p.joint_rotations_in_camera()).offsets[j].normalize())
            .collect();
        for d in &dirs[1..] {
            assert!(d.dot(&dirs[0]) > 0.999, "{name}: directions differ ({})", d.dot(&dirs[0]));
        }
    }
}

#[test]
fn keypoints_3d_plus_cam_t_project_onto_keypoints_2d_with_one_shared_camera() {
    // Focal length and image size are absent from the samples. Assumption (FACTS §1): pinhole,
    // square pixels, principal point at the image centre, one camera for the four people of the
    // image. The intrinsics are recovered by least squares; a wrong frame convention (e.g.
    // applying F again) cannot be fitted and leaves residuals of tens of pixels.
    let people = samples();
    let refs: Vec<&Sam3dPerson> = people.iter().collect();
    let k = sam3d::recover_intrinsics(&refs).unwrap();
    eprintln!("recovered f = {:.1} px, principal point ({:.1}, {:.1}) px, rms {:.3} px", k.focal_px, k.cx_px, k.cy_px, k.rms_px);
    assert!(k.rms_px < 0.5, "reprojection rms {} px", k.rms_px);
    for p in &people {
        let cam: Vec<_> = p.points("pred_keypoints_3d").into_iter().map(|x| x + p.cam_t()).collect();
        let uv = sam3d::project(&cam, k.focal_px, 2.0 * k.cx_px, 2.0 * k.cy_px);
        let kp2 = p.get("pred_keypoints_2d");
        for (i, q) in uv.iter().enumerate() {
            assert!((q[0] - kp2[2 * i]).abs() < 2.0 && (q[1] - kp2[2 * i + 1]).abs() < 2.0, "keypoint {i}");
        }
        // the wrong convention (F applied to the stored points) does not fit
        let flipped: Vec<_> = p.points("pred_keypoints_3d").into_iter().map(|x| nalgebra::Vector3::new(x.x, -x.y, -x.z) + p.cam_t()).collect();
        let bad = sam3d::project(&flipped, k.focal_px, 2.0 * k.cx_px, 2.0 * k.cy_px);
        let err: f64 = bad.iter().enumerate().map(|(i, q)| (q[1] - kp2[2 * i + 1]).abs()).sum::<f64>() / 70.0;
        assert!(err > 20.0, "flipped convention should not fit ({err} px)");
    }
}

/// Hips translation straight from the raw BVH text (cm), frame by frame.
fn raw_bvh_hips_cm(path: &Path) -> Vec<[f64; 3]> {
    let text = std::fs::read_to_string(path).unwrap();
    let motion = text.split("Frame Time:").nth(1).unwrap();
    motion
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            // joint_Root (6 channels, X Y Z pos first) then Hips: its X Y Z position
            [v[0] + v[6], v[1] + v[7], v[2] + v[8]]
        })
        .collect()
}

#[test]
fn bandai_walk_speed_height_and_floor_contact_match_the_raw_file() {
    let path = shared().join("mocap/bandai_namco/dataset-1_walk_normal_001.bvh");
    let m = mocap(&path);
    let raw = raw_bvh_hips_cm(&path);
    // independent: horizontal Hips path from the raw text (cm, Y up → X/Z horizontal), 30 fps
    let raw_dist: f64 = raw.windows(2).map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][2] - w[0][2]).powi(2)).sqrt() / 100.0).sum();
    let raw_speed = raw_dist / ((raw.len() - 1) as f64 / 30.0);
    let speed = m.distance_travelled_m() / m.duration_s();
    eprintln!("Bandai walk: raw {raw_speed:.3} m/s, mimic {speed:.3} m/s");
    assert!((1.0..=1.6).contains(&raw_speed), "raw walk speed {raw_speed}");
    assert!((speed - raw_speed).abs() / raw_speed < 0.01);
    // pelvis height equals the raw Hips Y channel (cm → m, Y up → Z up)
    let pelvis0 = m.canonical_position(0, BodyJoint::Pelvis).unwrap();
    assert!((pelvis0.z - raw[0][1] / 100.0).abs() < 1e-6, "{} vs {}", pelvis0.z, raw[0][1] / 100.0);
    let h = m.stature_estimate_m(Some(0.0)).unwrap();
    assert!((1.5..=1.95).contains(&h), "height {h}");
    // feet near the floor in stance: frames where a toe moves < 1 cm/frame have it below 8 cm
    let mut stance = Vec::new();
    for f in 1..m.n_frames {
        for toe in [BodyJoint::LeftToe, BodyJoint::RightToe] {
            let a = m.canonical_position(f - 1, toe).unwrap();
            let b = m.canonical_position(f, toe).unwrap();
            if (b - a).norm() < 0.01 { stance.push(b.z); }
        }
    }
    assert!(stance.len() > m.n_frames / 3, "stance frames found: {}", stance.len());
    let mut s = stance.clone();
    let med = mimic::body::median(&mut s).unwrap();
    assert!((0.0..0.08).contains(&med), "median stance toe height {med} m");
}

#[test]
fn cmu_walk_distance_and_height_match_the_raw_amc() {
    let amc = shared().join("mocap/cmu/02_01.amc");
    let m = mocap(&amc);
    // independent: root TX/TZ lines of the AMC, every 4th frame (120 → 30 fps), times the ASF scale
    let text = std::fs::read_to_string(&amc).unwrap();
    let roots: Vec<(f64, f64)> = text
        .lines()
        .filter(|l| l.starts_with("root "))
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().skip(1).map(|x| x.parse().unwrap()).collect();
            (v[0], v[2])
        })
        .collect();
    let scale = (1.0 / 0.45) * 0.0254;
    let raw: f64 = roots.iter().step_by(4).collect::<Vec<_>>().windows(2)
        .map(|w| ((w[1].0 - w[0].0).powi(2) + (w[1].1 - w[0].1).powi(2)).sqrt() * scale).sum();
    eprintln!("CMU 02_01: raw path {raw:.3} m, mimic {:.3} m", m.distance_travelled_m());
    assert!((m.distance_travelled_m() - raw).abs() / raw < 0.01);
    assert!((3.0..4.0).contains(&raw), "data README: ~3.5 m of travel");
    let h = m.stature_estimate_m(Some(0.0)).unwrap();
    assert!((1.5..=1.95).contains(&h), "height {h}");
    // bone lengths straight from the ASF: femur 7.59371 units
    let lb = bone_lengths(&m);
    let knee = m.skeleton.require("ltibia").unwrap();
    assert!((lb[knee][0] - 7.59371 * scale).abs() < 1e-9, "femur length {}", lb[knee][0]);
}

#[test]
fn every_bvh_and_amc_clip_gives_a_plausible_height() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(shared().join("mocap/bandai_namco")).unwrap().flatten().map(|e| e.path()).filter(|p| p.extension().map(|e| e == "bvh").unwrap_or(false)).collect();
    files.extend(["02_01", "02_03", "02_05", "02_06"].iter().map(|s| shared().join(format!("mocap/cmu/{s}.amc"))));
    for f in files {
        let h = mocap(&f).stature_estimate_m(Some(0.0)).unwrap();
        assert!((1.5..=1.95).contains(&h), "{}: {h}", f.display());
    }
}

#[test]
fn locking_gives_every_bone_zero_spread_and_reports_the_displacement() {
    // a real 3DB "track" made of the four sample people: different bone lengths per frame
    let people = samples();
    let dets: Vec<Sam3dDetection> = people.into_iter().enumerate().map(|(i, person)| Sam3dDetection { frame_index: i, time_s: i as f64 / 30.0, person_index: 0, track_id: Some(0), person }).collect();
    let refs: Vec<&Sam3dDetection> = dets.iter().collect();
    let motion = sam3d::track_motion(&refs, 30.0).unwrap();
    let before = bone_lengths(&motion);
    let thigh = motion.skeleton.require("l_lowleg").unwrap();
    let spread_before = before[thigh].iter().cloned().fold(f64::MIN, f64::max) - before[thigh].iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread_before > 0.005, "the four people differ in thigh length ({spread_before} m)");
    let (locked, report) = lock_bones(&motion).unwrap();
    for (j, l) in bone_lengths(&locked).iter().enumerate() {
        let spread = l.iter().cloned().fold(f64::MIN, f64::max) - l.iter().cloned().fold(f64::MAX, f64::min);
        assert!(spread < 1e-9, "bone {} spread {spread}", motion.skeleton.names[j]);
    }
    eprintln!("locking the 4-person track moved joints by {:.1} mm on average", report.mean_joint_displacement_m * 1e3);
    assert!(report.mean_joint_displacement_m > 0.001);
    assert!(report.bone_length_spread_after_m < 1e-9);
    // identity: the mean shape/scale over the track, checked against a direct mean
    let id = sam3d::track_identity(&refs).unwrap();
    let direct: f64 = dets.iter().map(|d| d.person.get("shape_params")[3]).sum::<f64>() / 4.0;
    assert!((id.shape_params[3] - direct).abs() < 1e-12);
    assert_eq!(id.mhr_scales.len(), 68);
    assert_eq!(id.scale_params.len(), 28);
}

#[test]
fn position_only_locking_aims_each_bone_at_its_seen_joint_and_fixes_lengths() {
    let m = mocap(&shared().join("mocap/bandai_namco/dataset-1_walk_normal_001.bvh"));
    let mut noisy = m.clone();
    noisy.rotations = None;
    // stretch every bone by a per-frame factor ±3 % (like 3DB's bone-length wobble, FACTS §7)
    let n = m.n_joints();
    for f in 0..m.n_frames {
        let k = 1.0 + 0.03 * ((f as f64) * 0.7).sin();
        for j in 0..n {
            if let Some(p) = m.skeleton.parents[j] {
                let d = m.position(f, j) - m.position(f, p);
                noisy.positions[f * n + j] = noisy.positions[f * n + p] + d * k;
            }
        }
    }
    let (locked, report) = lock_bones(&noisy).unwrap();
    assert!(report.bone_length_spread_after_m < 1e-9);
    assert!(report.bone_length_cv_before > 0.01);
    // each bone points from its locked parent at the joint as seen, so the joint's error is
    // its own bone's length mismatch and no more
    for f in [10, 40] {
        for j in 0..n {
            if let Some(p) = m.skeleton.parents[j] {
                let a = (noisy.position(f, j) - locked.position(f, p)).try_normalize(1e-9);
                let b = (locked.position(f, j) - locked.position(f, p)).try_normalize(1e-9);
                if let (Some(a), Some(b)) = (a, b) {
                    assert!(a.dot(&b) > 1.0 - 1e-9, "frame {f} joint {j}");
                }
                let seen = (noisy.position(f, j) - locked.position(f, p)).norm();
                let length = (locked.position(f, j) - locked.position(f, p)).norm();
                assert!(((locked.position(f, j) - noisy.position(f, j)).norm() - (seen - length).abs()).abs() < 1e-9);
            }
        }
    }
}

#[test]
fn sequence_file_round_trips_every_key() {
    let people = samples();
    let dets: Vec<Sam3dDetection> = people.into_iter().enumerate().map(|(i, person)| Sam3dDetection { frame_index: i / 2, time_s: (i / 2) as f64 / 25.0, person_index: i % 2, track_id: None, person }).collect();
    let seq = Sam3dSequence { fps: 25.0, n_frames: 3, image_width_px: 1920, image_height_px: 890, detections: dets };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("seq.npz");
    seq.write(&path).unwrap();
    let back = Sam3dSequence::read(&path).unwrap();
    assert_eq!(back.n_frames, 3);
    assert_eq!(back.detections.len(), 4);
    assert_eq!(back.detections[3].frame_index, 1);
    for (a, b) in seq.detections.iter().zip(&back.detections) {
        assert_eq!(a.person.arrays.keys().collect::<Vec<_>>(), b.person.arrays.keys().collect::<Vec<_>>());
        for (k, arr) in &a.person.arrays {
            assert_eq!(arr, &b.person.arrays[k], "key {k}");
        }
    }
    assert!(!dir.path().join("seq.npz.partial").exists());
}

#[test]
fn asf_is_found_beside_the_amc() {
    let amc = shared().join("mocap/cmu/02_03.amc");
    assert_eq!(asf_amc::default_asf_for(&amc).unwrap(), shared().join("mocap/cmu/02.asf"));
}

#[test]
fn sam3d_dump_writer_output_is_read_back_by_mimic() {
    // tools/sam3d_dump.py's writing path with a stand-in estimator returning the real samples.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("seq.npz");
    let tools = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tools");
    let script = format!(
        r#"
import sys, numpy as np
sys.path.insert(0, r'{tools}')
from sam3d_dump import SequenceWriter
people = [dict(np.load(r'{data}/sam3d_body/img_subj0%d.npz' % i)) for i in range(4)]
class StandIn:
    def process_one_image(self, img):
        return people[:2] if img == 0 else ([] if img == 1 else people)
est = StandIn()
w = SequenceWriter(24.0, (1920, 890))
for f in range(3):
    w.add_frame(f, est.process_one_image(f))
w.write(r'{out}')
"#,
        tools = tools.display(),
        data = shared().display(),
        out = out.display()
    );
    let py = crate::common::paths().venv_dir().join("bin/python");
    let status = std::process::Command::new(py).arg("-c").arg(script).status().unwrap();
    assert!(status.success());
    let seq = Sam3dSequence::read(&out).unwrap();
    assert_eq!((seq.n_frames, seq.detections.len()), (3, 6));
    assert_eq!(seq.detections.iter().filter(|d| d.frame_index == 1).count(), 0, "frame 1 had nobody");
    assert_eq!((seq.image_width_px, seq.image_height_px), (1920, 890));
    assert!((seq.fps - 24.0).abs() < 1e-12);
    let original = Sam3dPerson::read_npz(&shared().join("sam3d_body/img_subj03.npz")).unwrap();
    let last = &seq.detections[5];
    assert_eq!((last.frame_index, last.person_index), (2, 3));
    assert_eq!(last.person.get("pred_joint_coords"), original.get("pred_joint_coords"));
    assert!(!last.person.arrays.contains_key("pred_vertices"), "vertices are dropped by default");
}
