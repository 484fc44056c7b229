//! `mimic validate` end to end: a mocap clip and a short real video, every output read back
//! (report.json against its golden structure, the MCAP log with the mcap crate, report.html in
//! headless Chromium), and bad inputs that must exit 2 leaving no output folder.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn mimic_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_mimic"))
}

fn shared() -> PathBuf {
    crate::common::paths().shared_data().expect("shared data (set MIMIC_SHARED_DATA)")
}

fn validate(input: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(mimic_bin()).arg("validate").arg(input).arg("--out").arg(out).args(extra).output().unwrap()
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// One validated mocap clip shared by the tests that read its outputs.
fn mocap_run() -> &'static (tempfile::TempDir, PathBuf, Output) {
    static RUN: OnceLock<(tempfile::TempDir, PathBuf, Output)> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("walk");
        let o = validate(&shared().join("mocap/bandai_namco/dataset-1_walk_normal_002.bvh"), &out, &[]);
        (dir, out, o)
    })
}

fn report(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap()
}

#[test]
fn a_mocap_walk_validates_end_to_end_and_passes() {
    let (_, out, o) = mocap_run();
    assert_eq!(o.status.code(), Some(0), "{}", text(o));
    let r = report(out);
    assert_eq!(r["schema"], "mimic.report.v1");
    assert_eq!(r["input"]["kind"], "mocap");
    assert_eq!(r["input"]["frames"], 31);
    assert_eq!(r["verdict"], "pass");
    let t = &r["tracks"][0];
    assert!(t["checks"].as_array().unwrap().iter().all(|c| c["pass"] == true), "{}", t["checks"]);
    assert_eq!(t["fidelity"]["root_jumps"]["frames"].as_array().unwrap().len(), 0);
    // every file the report lists is there, and nothing is left staged beside the folder
    for f in r["files"].as_array().unwrap() {
        assert!(out.join(f.as_str().unwrap()).is_file(), "{f} missing");
    }
    for f in ["report.json", "report.html", "preview.mp4", "dataset-1_walk_normal_002.mcap", "track_0/g1_motion.csv", "track_0/g1_motion_unitree.csv", "track_0/retarget.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let siblings: Vec<String> = std::fs::read_dir(out.parent().unwrap()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(siblings, vec!["walk".to_string()]);
    // the summary table names the track and its verdict
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("verdict PASS") && stdout.lines().any(|l| l.trim_start().starts_with('0') && l.ends_with("PASS")), "{stdout}");
    // both CSVs hold the same motion as the report's frames
    let joints = crate::common::g1_config().joints;
    let (a, _) = mimic::io::g1_csv::read_robot_csv(&out.join("track_0/g1_motion.csv"), &joints, 30.0).unwrap();
    let (b, _) = mimic::io::g1_csv::read_robot_csv(&out.join("track_0/g1_motion_unitree.csv"), &joints, 30.0).unwrap();
    assert_eq!((a.n_frames(), b.n_frames()), (31, 31));
    assert!((0..31).all(|f| (a.root_in_world[f] - b.root_in_world[f]).norm() < 1e-6));
}

#[test]
fn validate_report_json_keeps_its_golden_structure() {
    let (_, out, o) = mocap_run();
    assert_eq!(o.status.code(), Some(0), "{}", text(o));
    let r = report(out);
    let mut keys = Vec::new();
    crate::common::key_paths(&r, "", &["joint_rmse_rad", "by_joint", "position_error_mm", "jerk_ratio_by_link", "stage1_drift_max_by_task_m", "files"], &mut keys);
    // redacted: timings, versions, the engines' gains and the config (each documented elsewhere)
    keys.retain(|k| !["engines.", "timing_s.", "versions.", "config.", "thresholds."].iter().any(|p| k.starts_with(p)));
    keys.sort();
    let golden_path = crate::common::paths().root.join("tests/golden/validate_report_keys.txt");
    let golden = std::fs::read_to_string(&golden_path).unwrap_or_default();
    let golden: Vec<String> = golden.lines().filter(|l| !l.is_empty()).map(String::from).collect();
    if keys != golden {
        std::fs::write(crate::common::paths().root.join("target/validate_report_keys.actual.txt"), keys.join("\n") + "\n").unwrap();
    }
    assert_eq!(keys, golden, "report.json keys changed (actual list in target/validate_report_keys.actual.txt); if intended, update {}", golden_path.display());
    // the config and the thresholds are the ones used, and every stage has a time
    assert_eq!(r["config"]["robot"]["name"], "unitree_g1");
    assert_eq!(r["thresholds"], r["config"]["validate"]);
    let stages: Vec<&str> = r["stages_s"].as_array().unwrap().iter().map(|s| s["stage"].as_str().unwrap()).collect();
    assert_eq!(stages, ["read", "load_engines", "retarget", "validate", "write_motions", "mcap", "preview", "report"]);
    assert!(r["versions"]["mujoco"].as_str().unwrap().starts_with(|c: char| c.is_ascii_digit()), "{}", r["versions"]);
}

#[test]
fn the_mcap_log_holds_every_frame_on_every_channel_with_foxglove_schemas() {
    let (_, out, o) = mocap_run();
    assert_eq!(o.status.code(), Some(0), "{}", text(o));
    let bytes = std::fs::read(out.join("dataset-1_walk_normal_002.mcap")).unwrap();
    let mut counts: BTreeMap<String, (usize, String, String)> = BTreeMap::new();
    let mut tf_children = 0;
    let mut last_time = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().map(|s| (s.name.clone(), s.encoding.clone())).unwrap_or_default();
        let e = counts.entry(m.channel.topic.clone()).or_insert((0, schema.0, schema.1));
        e.0 += 1;
        // log times step by one frame (1/30 s) per channel
        if let Some(prev) = last_time.insert(m.channel.topic.clone(), m.log_time) {
            assert!((m.log_time - prev).abs_diff(33_333_333) <= 1, "{}: {} ns", m.channel.topic, m.log_time - prev);
        }
        if m.channel.topic == "/tf" && tf_children == 0 {
            use prost::Message;
            let tf = foxglove::messages::FrameTransforms::decode(&m.data[..]).unwrap();
            tf_children = tf.transforms.len();
            assert!(tf.transforms.iter().any(|t| t.child_frame_id == "track_0/g1/pelvis"));
            assert!(tf.transforms.iter().any(|t| t.child_frame_id.starts_with("track_0/human/")));
            for t in &tf.transforms {
                let q = t.rotation.as_ref().unwrap();
                assert!((q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w - 1.0).abs() < 1e-9);
            }
        }
        if m.channel.topic == "/track_0/human_skeleton" && counts[&m.channel.topic].0 == 1 {
            use prost::Message;
            let scene = foxglove::messages::SceneUpdate::decode(&m.data[..]).unwrap();
            let lines = &scene.entities[0].lines[0];
            // a line list: two points per bone of the human skeleton
            assert_eq!(lines.points.len() % 2, 0);
            assert!(lines.points.len() >= 2 * 15, "{} points", lines.points.len());
            assert_eq!(scene.entities[0].frame_id, "world");
        }
        if m.channel.topic == "/track_0/joint_states" {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert_eq!(v["position"].as_array().unwrap().len(), 29);
        }
    }
    let model = crate::common::g1_model();
    assert!(tf_children > model.links.len(), "{tf_children} transforms: every link and the human joints");
    assert_eq!(counts["/tf"], (31, "foxglove.FrameTransforms".to_string(), "protobuf".to_string()));
    assert_eq!(counts["/track_0/human_skeleton"], (31, "foxglove.SceneUpdate".to_string(), "protobuf".to_string()));
    for (topic, schema) in [("/track_0/joint_states", "mimic.JointStates"), ("/track_0/contacts", "mimic.FootContacts"), ("/track_0/metrics", "mimic.FrameMetrics")] {
        assert_eq!(counts[topic], (31, schema.to_string(), "jsonschema".to_string()), "{topic}");
    }
}

/// Runs headless Chromium offline on a file (FACTS §5 flags) with the console on stderr.
fn chromium(args: &[&str], url: &str) -> Output {
    let profile = tempfile::tempdir().unwrap();
    Command::new("chromium")
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--enable-logging=stderr", "--v=0"])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .args(args)
        .arg(url)
        .output()
        .expect("chromium runs (scripts/setup installs Debian's chromium)")
}

#[test]
fn report_html_renders_in_chromium_with_every_plot_and_no_console_error() {
    let (_, out, o) = mocap_run();
    assert_eq!(o.status.code(), Some(0), "{}", text(o));
    let url = format!("file://{}", out.join("report.html").display());
    let dom = chromium(&["--dump-dom"], &url);
    let html = String::from_utf8_lossy(&dom.stdout);
    let log = String::from_utf8_lossy(&dom.stderr);
    let console: Vec<&str> = log.lines().filter(|l| l.contains("CONSOLE")).collect();
    assert!(console.is_empty(), "console messages: {console:?}");
    // the page is self-contained: nothing is fetched
    for fetch in ["<script", "<link", "src=", "url(", "href=\"http", "@import"] {
        assert!(!html.contains(fetch), "the page fetches something: {fetch}");
    }
    // every plot is there and has drawn something
    let plots = ["foot_height", "contact_probability", "sliding", "penetration", "joint_limit_margin", "pelvis_acceleration", "assist_force", "tracking_error", "contact_strip"];
    for p in plots {
        let start = html.find(&format!("data-plot=\"{p}\"")).unwrap_or_else(|| panic!("plot {p} missing"));
        let end = start + html[start..].find("</figure>").unwrap();
        let fig = &html[start..end];
        let marks = fig.matches("<polyline").count() + fig.matches("<rect").count().saturating_sub(1);
        assert!(fig.contains("<svg") && marks >= 2, "plot {p} is empty");
    }
    assert!(html.contains("Track 0: <span class=\"pass\">PASS</span>"));
    // a screenshot for a person to look at
    let shot_dir = crate::common::paths().root.join("reports/out");
    std::fs::create_dir_all(&shot_dir).unwrap();
    let shot = shot_dir.join("validate_report_screenshot.png");
    let _ = std::fs::remove_file(&shot);
    let s = chromium(&[&format!("--screenshot={}", shot.display()), "--window-size=1000,2600"], &url);
    assert!(shot.is_file() && std::fs::metadata(&shot).unwrap().len() > 20_000, "no screenshot: {}", String::from_utf8_lossy(&s.stderr));
}

#[test]
fn a_short_real_video_with_two_people_validates_one_track_each() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("two");
    let o = validate(&shared().join("videos/videomimic_multihuman_example.mp4"), &out, &[]);
    // the verdict depends on the reconstruction's quality; the run must complete either way
    assert!(matches!(o.status.code(), Some(0) | Some(1)), "{}", text(&o));
    let r = report(&out);
    assert_eq!(r["input"]["kind"], "video");
    assert_eq!(r["input"]["frames"], 101);
    assert_eq!(r["tracks"].as_array().unwrap().len(), 2, "{}", r["tracks"]);
    assert_eq!(r["verdict"], if o.status.code() == Some(0) { "pass" } else { "fail" });
    assert!(r["ground"]["camera_height_m"].as_f64().unwrap() > 0.3);
    for t in r["tracks"].as_array().unwrap() {
        let id = t["id"].as_u64().unwrap();
        assert!(out.join(format!("track_{id}/g1_motion.csv")).is_file());
        assert!(t["placement"]["depth_shift"].is_number());
        // a failed per-frame check names frames inside the track
        for f in t["verdict"]["failed"].as_array().unwrap() {
            assert!(f["frames"].as_array().unwrap().iter().all(|x| x.as_u64().unwrap() < t["frames"].as_u64().unwrap()));
        }
    }
    // the preview is a real video: input beside two robot panels, at most 10 fps
    let probe = Command::new("ffprobe").args(["-v", "error", "-count_frames", "-show_entries", "stream=width,height,nb_read_frames", "-of", "csv=p=0"]).arg(out.join("preview.mp4")).output().unwrap();
    let dims: Vec<u64> = String::from_utf8_lossy(&probe.stdout).trim().split(',').map(|v| v.parse().unwrap()).collect();
    assert_eq!(dims[1], 240);
    assert!(dims[0] > 2 * 320, "{dims:?}");
    assert_eq!(dims[2], 101usize.div_ceil(3) as u64, "{dims:?}");
}

fn assert_exit_2_and_nothing_written(o: &Output, out: &Path, expect: &[&str]) {
    assert_eq!(o.status.code(), Some(2), "{}", text(o));
    let stderr = String::from_utf8_lossy(&o.stderr);
    for e in expect {
        assert!(stderr.contains(e), "{e:?} not in {stderr}");
    }
    assert!(!out.exists(), "{} was written", out.display());
    let parent = out.parent().unwrap();
    let left: Vec<_> = std::fs::read_dir(parent).unwrap().map(|e| e.unwrap().file_name()).filter(|n| n.to_string_lossy().contains(".partial")).collect();
    assert!(left.is_empty(), "staging left behind: {left:?}");
}

#[test]
fn an_unreadable_file_exits_2_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.bvh");
    std::fs::write(&bad, "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0").unwrap();
    let out = dir.path().join("out");
    assert_exit_2_and_nothing_written(&validate(&bad, &out, &[]), &out, &["broken.bvh"]);
    let missing = dir.path().join("nothing_here.mp4");
    assert_exit_2_and_nothing_written(&validate(&missing, &out, &[]), &out, &["nothing_here.mp4", "no such file"]);
}

#[test]
fn a_video_without_a_person_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let clip = dir.path().join("empty_room.mp4");
    let ff = Command::new("ffmpeg").args(["-loglevel", "error", "-f", "lavfi", "-i", "testsrc=size=320x240:rate=10:duration=1", "-pix_fmt", "yuv420p"]).arg(&clip).status().unwrap();
    assert!(ff.success());
    let out = dir.path().join("out");
    assert_exit_2_and_nothing_written(&validate(&clip, &out, &["--no-preview"]), &out, &["empty_room.mp4", "no person found"]);
}

#[test]
fn a_clip_too_short_to_smooth_exits_2() {
    // the first three frames of a real BVH
    let dir = tempfile::tempdir().unwrap();
    let src = std::fs::read_to_string(shared().join("mocap/bandai_namco/dataset-1_walk_normal_002.bvh")).unwrap();
    let (head, motion) = src.split_at(src.find("MOTION").unwrap());
    let mut lines = motion.lines();
    let mut short = format!("{head}{}\nFrames: 3\n", lines.next().unwrap());
    let _frames = lines.next();
    short.push_str(lines.next().unwrap());
    short.push('\n');
    for l in lines.take(3) {
        short.push_str(l);
        short.push('\n');
    }
    let clip = dir.path().join("blink.bvh");
    std::fs::write(&clip, short).unwrap();
    let out = dir.path().join("out");
    assert_exit_2_and_nothing_written(&validate(&clip, &out, &[]), &out, &["blink.bvh", "too short"]);
}

#[test]
fn a_missing_venv_exits_2_naming_the_setup_command() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("checkout");
    std::fs::create_dir_all(root.join("sim")).unwrap();
    let real = crate::common::paths().root;
    std::os::unix::fs::symlink(real.join("robots"), root.join("robots")).unwrap();
    std::os::unix::fs::symlink(real.join("sim/mimic_sim"), root.join("sim/mimic_sim")).unwrap();
    let out = dir.path().join("out");
    let o = Command::new(mimic_bin())
        .env("MIMIC_ROOT", &root)
        .args(["validate"])
        .arg(shared().join("mocap/bandai_namco/dataset-1_walk_normal_002.bvh"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_exit_2_and_nothing_written(&o, &out, &["scripts/setup"]);
}
