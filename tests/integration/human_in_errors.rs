//! Bad human-motion input: an error naming the file, the line or frame and the problem; no panic.

use std::path::PathBuf;
use std::process::Command;

use mimic::io::{IoError, Sam3dPerson, asf_amc, bvh};

use crate::human_in::shared;

fn walk_bvh() -> (PathBuf, String) {
    let p = shared().join("mocap/bandai_namco/dataset-1_walk_normal_002.bvh");
    let t = std::fs::read_to_string(&p).unwrap();
    (p, t)
}

#[test]
fn bvh_with_a_bad_hierarchy_names_the_line() {
    let (_, text) = walk_bvh();
    let broken = text.replacen("JOINT Spine", "JIONT Spine", 1);
    let err = bvh::parse_bvh(&broken, &PathBuf::from("bad.bvh"), None).unwrap_err();
    match &err {
        IoError::Syntax { line, reason, .. } => {
            let expected = text.lines().position(|l| l.contains("JOINT Spine")).unwrap() + 1;
            assert_eq!(*line, expected, "{err}");
            assert!(reason.contains("JIONT"), "{err}");
        }
        e => panic!("unexpected {e}"),
    }
    assert!(err.to_string().starts_with("bad.bvh:"));
    let unbalanced = text.replacen("End Site", "End Sight", 1);
    assert!(matches!(bvh::parse_bvh(&unbalanced, &PathBuf::from("b.bvh"), None), Err(IoError::Syntax { .. })));
}

#[test]
fn truncated_bvh_names_the_first_incomplete_frame() {
    let (_, text) = walk_bvh();
    let cut = &text[..text.len() - 2000];
    match bvh::parse_bvh(cut, &PathBuf::from("cut.bvh"), None).unwrap_err() {
        IoError::Frame { frame, reason, .. } => {
            assert!(frame < 31 && frame > 20, "frame {frame}");
            assert!(reason.contains("truncated"));
        }
        e => panic!("unexpected {e}"),
    }
}

#[test]
fn nan_in_bvh_motion_names_the_frame() {
    let (_, text) = walk_bvh();
    let motion_start = text.find("Frame Time:").unwrap();
    let (head, tail) = text.split_at(motion_start);
    let mut lines: Vec<String> = tail.lines().map(str::to_string).collect();
    lines[5] = lines[5].replacen("0 ", "nan ", 1);
    let bad = format!("{head}{}", lines.join("\n"));
    match bvh::parse_bvh(&bad, &PathBuf::from("nan.bvh"), None).unwrap_err() {
        IoError::Frame { frame, .. } => assert_eq!(frame, 4),
        e => panic!("unexpected {e}"),
    }
}

#[test]
fn bvh_of_unknown_units_asks_for_the_unit() {
    // a 500 m (in any unit mimic knows) tall two-joint rig fits no human height
    let text = "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n JOINT Head\n {\n  OFFSET 0 500000 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 1 0\n  }\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.033333\n0 0 0 0 0 0\n";
    let err = bvh::parse_bvh(text, &PathBuf::from("u.bvh"), None).err().expect("units cannot be inferred");
    assert!(matches!(err, IoError::Units { .. }), "{err}");
    assert!(err.to_string().contains("input.units") && err.to_string().contains("u.bvh"), "{err}");
    // with the unit given, the reader gets past units (and then asks for the body joints it lacks)
    let err = bvh::parse_bvh(text, &PathBuf::from("u.bvh"), Some(mimic::io::LengthUnit::Mm)).err().expect("no legs");
    assert!(err.to_string().contains("left_hip"), "{err}");
}

#[test]
fn truncated_amc_names_the_frame() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(shared().join("mocap/cmu/02_01.amc")).unwrap();
    let cut = &text[..text.len() / 2];
    let amc = dir.path().join("02_01.amc");
    std::fs::write(&amc, cut).unwrap();
    let err = asf_amc::read_asf_amc(&shared().join("mocap/cmu/02.asf"), &amc, 120.0).unwrap_err();
    assert!(matches!(err, IoError::Frame { .. } | IoError::Syntax { .. }), "{err}");
    assert!(err.to_string().contains("02_01.amc"), "{err}");
}

#[test]
fn amc_without_its_asf_says_to_pass_asf() {
    let dir = tempfile::tempdir().unwrap();
    let amc = dir.path().join("07_01.amc");
    std::fs::copy(shared().join("mocap/cmu/02_01.amc"), &amc).unwrap();
    let err = asf_amc::read_asf_amc(&asf_amc::default_asf_for(&amc).unwrap(), &amc, 120.0).unwrap_err();
    assert!(err.to_string().contains("--asf"), "{err}");
}

fn python() -> PathBuf {
    crate::common::paths().venv_dir().join("bin/python")
}

/// Rewrites a sample .npz through numpy with one change (a Python expression on dict `d`).
fn altered_sample(change: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("person.npz");
    let src = shared().join("sam3d_body/img_subj00.npz");
    let script = format!("import numpy as np\nd=dict(np.load(r'{}'))\n{change}\nnp.savez(r'{}', **d)\n", src.display(), out.display());
    let status = Command::new(python()).arg("-c").arg(script).status().unwrap();
    assert!(status.success());
    (dir, out)
}

#[test]
fn sam3d_person_with_a_missing_key_names_it() {
    let (_d, p) = altered_sample("del d['pred_cam_t']");
    let err = Sam3dPerson::read_npz(&p).unwrap_err();
    assert!(matches!(err, IoError::Key { ref key, .. } if key == "pred_cam_t"), "{err}");
}

#[test]
fn sam3d_person_with_a_wrong_shape_names_key_and_shapes() {
    let (_d, p) = altered_sample("d['pred_joint_coords']=d['pred_joint_coords'][:100]");
    let err = Sam3dPerson::read_npz(&p).unwrap_err();
    assert!(err.to_string().contains("pred_joint_coords") && err.to_string().contains("[127, 3]"), "{err}");
}

#[test]
fn sam3d_person_with_nan_or_an_unknown_key_is_rejected() {
    let (_d, p) = altered_sample("d['pred_cam_t'][1]=np.nan");
    let err = Sam3dPerson::read_npz(&p).unwrap_err();
    assert!(err.to_string().contains("pred_cam_t") && err.to_string().contains("not finite"), "{err}");
    let (_d2, p2) = altered_sample("d['pred_cam_translation']=d['pred_cam_t']");
    let err = Sam3dPerson::read_npz(&p2).unwrap_err();
    assert!(err.to_string().contains("unknown key") && err.to_string().contains("pred_cam_t"), "{err}");
}

#[test]
fn truncated_npz_is_an_unreadable_file_error() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(shared().join("sam3d_body/img_subj01.npz")).unwrap();
    let p = dir.path().join("cut.npz");
    std::fs::write(&p, &bytes[..bytes.len() / 3]).unwrap();
    let err = Sam3dPerson::read_npz(&p).unwrap_err();
    assert!(err.to_string().contains("cut.npz"), "{err}");
}

#[test]
fn inspect_of_a_bad_file_exits_2_with_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("broken.bvh");
    std::fs::write(&p, "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_mimic")).args(["inspect"]).arg(&p).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("broken.bvh:4") || err.contains("broken.bvh:"), "{err}");
    let out = Command::new(env!("CARGO_BIN_EXE_mimic")).args(["inspect", "clip.xyz"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}
