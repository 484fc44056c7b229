//! Video → world motion → G1 on a real two-person clip: the world motions still match the
//! video (reprojected onto the image landmarks they came from), and `mimic retarget` writes one
//! robot motion per person.

use std::process::Command;

use nalgebra::{Point3, Vector3};

use mimic::body::BodyJoint;
use mimic::config::GroundSection;
use mimic::perceive::Observations;

fn tracked_observations(dir: &std::path::Path) -> std::path::PathBuf {
    let video = crate::human_in::shared().join("videos/videomimic_multihuman_example.mp4");
    let o = Command::new(env!("CARGO_BIN_EXE_mimic")).args(["track", video.to_str().unwrap(), "--out", dir.to_str().unwrap(), "--no-overlay"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    dir.join("observations.npz")
}

#[test]
fn world_motions_reproject_onto_the_landmarks_they_came_from_and_retarget_per_person() {
    let dir = tempfile::tempdir().unwrap();
    let file = tracked_observations(dir.path());
    let obs = Observations::read(&file).unwrap();
    let world = mimic::ground::run(&obs, &GroundSection::default(), &mimic::config::SmoothSection::default(), "clip").unwrap();
    assert_eq!(world.people.len(), 2);
    let camera_from_world = world.world_from_camera.inverse();
    let k = obs.intrinsics;
    let mut errors = Vec::new();
    for person in &world.people {
        let m = &person.motion;
        for f in 0..m.n_frames {
            let frame = &obs.frames[person.first_frame + f];
            let Some(seen) = frame.people.iter().find(|p| p.track_id == Some(person.track_id)) else { continue };
            let seen_2d: Vec<Vector3<f64>> = seen.keypoints_px.iter().map(|p| Vector3::new(p.x, p.y, 0.0)).collect();
            let canonical_2d = obs.keypoint_set.canonical(&seen_2d);
            let h = seen.bbox.y2 - seen.bbox.y1;
            for j in [BodyJoint::Pelvis, BodyJoint::Head, BodyJoint::LeftAnkle, BodyJoint::RightAnkle, BodyJoint::LeftWrist, BodyJoint::RightWrist] {
                let p = camera_from_world * Point3::from(m.canonical_position(f, j).unwrap());
                let uv = k.project(&p.coords);
                errors.push(((uv.x - canonical_2d[j.index()].x).powi(2) + (uv.y - canonical_2d[j.index()].y).powi(2)).sqrt() / h);
            }
        }
        // every frame's soles on or above the ground (the penetration term), contacts in [0, 1]
        let lowest = (0..m.n_frames).map(|f| [BodyJoint::LeftHeel, BodyJoint::LeftToe, BodyJoint::RightHeel, BodyJoint::RightToe].iter().map(|j| m.canonical_position(f, *j).unwrap().z).fold(f64::INFINITY, f64::min)).fold(f64::INFINITY, f64::min);
        assert!(lowest > -0.03, "track {}: a sole {lowest:.3} m under the ground", person.track_id);
        assert!(person.contact.iter().flatten().all(|p| (0.0..=1.0).contains(p)));
    }
    errors.sort_by(f64::total_cmp);
    let (median, p90) = (errors[errors.len() / 2], errors[errors.len() * 9 / 10]);
    println!("world motion reprojected vs image landmarks, / box height: median {median:.3}, p90 {p90:.3}; ground {:?}", world.plane);
    assert!(median < 0.1, "{median}");
    let g = &world.plane;
    assert!(g.camera_height_m > 0.3 && g.camera_height_m < 3.0, "{g:?}");

    let out = dir.path().join("g1");
    let o = Command::new(env!("CARGO_BIN_EXE_mimic")).args(["retarget", file.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("world.json")).unwrap()).unwrap();
    let people = report["people"].as_array().unwrap();
    assert_eq!(people.len(), 2);
    for p in people {
        let dir = out.join(format!("track_{}", p["track"]));
        let csv = std::fs::read_to_string(dir.join("g1_motion.csv")).unwrap();
        assert_eq!(csv.lines().count() as u64 - 1, p["frames"].as_u64().unwrap(), "{}", dir.display());
        assert!(dir.join("retarget.json").is_file());
    }
}

/// A foot is rigid: the world stage's foot lock holds heel and toe without pulling the foot
/// apart. On the reconstructed punch, every frame's heel-to-toe length stays within 2 cm of
/// what the unlocked estimate already errs from the truth's (the truth's own length changes as
/// its toe bends). Heel and toe locked apart once held a lunging heel's new place beside its
/// toe's old one: 1.4–15 cm on a 7 cm foot.
#[test]
fn the_foot_lock_does_not_pull_a_reconstructed_foot_apart() {
    let clip = crate::human_in::shared().join("mocap/bandai_namco/dataset-1_punch_normal_001.bvh");
    let mimic::io::MotionInput::Mocap(truth) = mimic::io::read_input(&[clip], &mimic::config::InputSection::default()).unwrap() else { panic!("not mocap") };
    let cfg = mimic::config::Config::default();
    let camera = mimic::recon::VirtualCamera::beside(&truth, &cfg.recon);
    let obs = mimic::recon::observe(&truth, &camera, &cfg.recon, 1);
    let world = |lock: bool| mimic::ground::run(&obs, &GroundSection { foot_lock: lock, ..cfg.ground.clone() }, &cfg.smooth, "punch").unwrap().people.remove(0).motion;
    let (locked, unlocked) = (world(true), world(false));
    let length = |m: &mimic::body::HumanMotion, f: usize, heel: BodyJoint, toe: BodyJoint| (m.canonical_position(f, toe).unwrap() - m.canonical_position(f, heel).unwrap()).norm();
    for (heel, toe) in [(BodyJoint::LeftHeel, BodyJoint::LeftToe), (BodyJoint::RightHeel, BodyJoint::RightToe)] {
        let worst = |m: &mimic::body::HumanMotion| (0..truth.n_frames).map(|f| (length(m, f, heel, toe) - length(&truth, f, heel, toe)).abs()).fold(0.0, f64::max);
        let (with, without) = (worst(&locked), worst(&unlocked));
        println!("{heel:?}–{toe:?}: largest length error {:.1} mm locked, {:.1} mm unlocked", 1000.0 * with, 1000.0 * without);
        assert!(with < without + 0.02, "{heel:?}–{toe:?}: the lock pulls the foot {:.0} mm further off its length", 1000.0 * (with - without));
    }
}
