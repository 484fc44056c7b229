//! The holosoma demo motions (OMOMO torch tensors, climbing .npy), checked against the raw bytes,
//! the subject heights holosoma ships (`height_dict.pkl`, read here by Python's own pickle), and
//! rigid-bone and speed plausibility.

use std::io::Write;
use std::path::PathBuf;
use std::process::Command;

use mimic::body::{BodyJoint, bone_lengths};
use mimic::io::{IoError, holosoma, torch_tensor};

fn demo() -> PathBuf {
    let d = crate::common::paths().root.join("data/holosoma_demo");
    assert!(d.join(".fetched").is_file(), "{} is missing; run `bash scripts/setup`", d.display());
    d
}

fn omomo_files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(demo().join("OMOMO_new")).unwrap().map(|e| e.unwrap().path()).collect();
    v.sort();
    assert_eq!(v.len(), 2);
    v
}

fn climb_files() -> Vec<PathBuf> {
    let mut v = Vec::new();
    for seq in std::fs::read_dir(demo().join("climb")).unwrap() {
        for f in std::fs::read_dir(seq.unwrap().path()).unwrap() {
            let p = f.unwrap().path();
            if p.extension().is_some_and(|e| e == "npy") {
                v.push(p);
            }
        }
    }
    v.sort();
    assert_eq!(v.len(), 5);
    v
}

/// The raw float32 storage of a single-tensor torch file, straight from the zip entry.
fn raw_storage(path: &PathBuf) -> Vec<f32> {
    let mut z = zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap();
    let name = z.file_names().find(|n| n.ends_with("/data/0")).unwrap().to_string();
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(&mut z.by_name(&name).unwrap(), &mut bytes).unwrap();
    bytes.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect()
}

#[test]
fn omomo_joints_are_columns_162_to_318_of_the_raw_tensor() {
    for f in omomo_files() {
        let raw = raw_storage(&f);
        let m = holosoma::read_omomo_pt(&f, 30.0).unwrap();
        assert_eq!(m.n_joints(), 52);
        // the tensor has 591 columns (SMPL-H params, joints, object state); rows follow from it
        assert_eq!(raw.len() % 591, 0);
        assert_eq!(m.n_frames, raw.len() / 591);
        for frame in [0, m.n_frames / 2, m.n_frames - 1] {
            for j in 0..52 {
                let p = m.position(frame, j);
                for k in 0..3 {
                    assert_eq!(p[k], raw[frame * 591 + 162 + 3 * j + k] as f64);
                }
            }
        }
    }
}

#[test]
fn omomo_subject_heights_match_holosomas_height_table_within_5_percent() {
    let table = demo().join("height_dict.pkl");
    let py = crate::common::paths().venv_dir().join("bin/python");
    let out = Command::new(py)
        .arg("-c")
        .arg(format!("import pickle,json;d=pickle.load(open(r'{}','rb'));print(json.dumps({{k:float(v) for k,v in d.items()}}))", table.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let heights: serde_json::Map<String, serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap();
    for f in omomo_files() {
        let subject = f.file_name().unwrap().to_str().unwrap().split('_').next().unwrap().to_string();
        let truth = heights[&subject].as_f64().unwrap();
        let m = holosoma::read_omomo_pt(&f, 30.0).unwrap();
        let est = m.stature_estimate_m(Some(0.0)).unwrap();
        println!("{subject}: estimated {est:.3} m, table {truth:.3} m");
        assert!((est - truth).abs() / truth < 0.05, "{subject}: {est} vs {truth}");
    }
}

#[test]
fn demo_skeleton_trees_give_rigid_bones_on_every_file() {
    // the trees are ours; if a parent were wrong its "bone" would stretch as the body moves
    for f in omomo_files().into_iter().chain(climb_files()) {
        let m = if f.extension().unwrap() == "pt" { holosoma::read_omomo_pt(&f, 30.0) } else { holosoma::read_joint_npy(&f, 120.0) }.unwrap();
        let n = m.n_joints();
        for j in 0..n {
            let Some(p) = m.skeleton.parents[j] else { continue };
            let lens: Vec<f64> = (0..m.n_frames).map(|t| (m.position(t, j) - m.position(t, p)).norm()).collect();
            let (lo, hi) = lens.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
            assert!(hi - lo < 1e-5, "{}: bone {} spreads {:.2e} m", f.display(), m.skeleton.names[j], hi - lo);
        }
        assert_eq!(bone_lengths(&m).len(), n);
    }
}

#[test]
fn climbing_sequences_have_human_speeds_and_touch_the_ground() {
    for f in climb_files() {
        let m = holosoma::read_joint_npy(&f, 120.0).unwrap();
        assert_eq!(m.n_joints(), 53);
        // pelvis speed: a climbing human moves at well under 3 m/s
        let pelvis = m.skeleton.index("Hips").unwrap();
        let mut speeds: Vec<f64> = (1..m.n_frames).map(|t| (m.position(t, pelvis) - m.position(t - 1, pelvis)).norm() * m.fps).collect();
        speeds.sort_by(f64::total_cmp);
        let p95 = speeds[speeds.len() * 95 / 100];
        assert!(p95 > 0.05 && p95 < 3.0, "{}: pelvis p95 speed {p95} m/s", f.display());
        // climbers stand on the floor at some point: the lowest toe of the sequence is within 10 cm of z = 0
        let low = (0..m.n_frames)
            .flat_map(|t| [BodyJoint::LeftToe, BodyJoint::RightToe].map(|j| m.canonical_position(t, j).unwrap().z))
            .fold(f64::INFINITY, f64::min);
        assert!(low.abs() < 0.10, "{}: lowest toe {low} m", f.display());
        let h = m.stature_estimate_m(Some(0.0)).unwrap();
        assert!((1.5..2.0).contains(&h), "{}: height {h}", f.display());
    }
}

/// A zip holding `name/data.pkl` = `pickle` (and optionally a storage `name/data/0`).
fn torch_zip(pickle: &[u8], storage: Option<&[u8]>) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("clip.pt");
    let mut z = zip::ZipWriter::new(std::fs::File::create(&p).unwrap());
    let opt = zip::write::FileOptions::default().compression_method(zip::CompressionMethod::Stored);
    z.start_file("clip/data.pkl", opt).unwrap();
    z.write_all(pickle).unwrap();
    if let Some(s) = storage {
        z.start_file("clip/data/0", opt).unwrap();
        z.write_all(s).unwrap();
    }
    z.finish().unwrap();
    (dir, p)
}

#[test]
fn a_torch_pickle_that_calls_an_arbitrary_function_is_refused() {
    // GLOBAL 'os system', ('echo pwned',), REDUCE, STOP
    let pickle = b"\x80\x02cos\nsystem\nX\x0a\x00\x00\x00echo pwned\x85R.";
    let (_d, p) = torch_zip(pickle, None);
    let err = torch_tensor::read_torch_tensor(&p).unwrap_err();
    assert!(err.to_string().contains("refusing to call 'os.system'") && err.to_string().contains("clip.pt"), "{err}");
}

#[test]
fn truncated_or_foreign_pt_files_name_the_file_and_problem() {
    let src = &omomo_files()[0];
    let bytes = std::fs::read(src).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let cut = dir.path().join("cut.pt");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let err = holosoma::read_omomo_pt(&cut, 30.0).unwrap_err();
    assert!(err.to_string().contains("cut.pt"), "{err}");
    // a tensor of the wrong width is not an OMOMO clip
    let pickle = b"\x80\x02ctorch._utils\n_rebuild_tensor_v2\n((X\x07\x00\x00\x00storagectorch\nFloatStorage\nX\x01\x00\x00\x00\x30X\x03\x00\x00\x00cpuK\x06tQK\x00K\x02K\x03\x86K\x03K\x01\x86\x89)tR.";
    let storage: Vec<u8> = (0..6).flat_map(|i| (i as f32).to_le_bytes()).collect();
    let (_d, p) = torch_zip(pickle, Some(&storage));
    let t = torch_tensor::read_torch_tensor(&p).unwrap();
    assert_eq!((t.shape.clone(), t.data.clone()), (vec![2, 3], vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]));
    let err = holosoma::read_omomo_pt(&p, 30.0).unwrap_err();
    assert!(err.to_string().contains("[2, 3]") && err.to_string().contains("162"), "{err}");
}

#[test]
fn npy_of_unknown_shape_or_with_nan_is_rejected_with_file_and_frame() {
    let dir = tempfile::tempdir().unwrap();
    let py = crate::common::paths().venv_dir().join("bin/python");
    let bad_shape = dir.path().join("shape.npy");
    let nan = dir.path().join("nan.npy");
    let src = &climb_files()[0];
    let script = format!(
        "import numpy as np\na=np.load(r'{}')\nnp.save(r'{}', a[:, :20])\na[7, 3, 2]=np.nan\nnp.save(r'{}', a)\n",
        src.display(),
        bad_shape.display(),
        nan.display()
    );
    assert!(Command::new(py).arg("-c").arg(script).status().unwrap().success());
    let err = holosoma::read_joint_npy(&bad_shape, 120.0).unwrap_err();
    assert!(err.to_string().contains("shape.npy") && err.to_string().contains("(frames, 53, 3)"), "{err}");
    let err = mimic::io::read_input(&[nan.clone()], &mimic::config::InputSection::default()).unwrap_err();
    assert!(matches!(err, IoError::Body { .. }) && err.to_string().contains("nan.npy") && err.to_string().contains("frame 7"), "{err}");
}
