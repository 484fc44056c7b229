//! `mimic track` end to end: the mediapipe backend, SORT and the overlay on every shared video
//! (the per-clip expectations), the dump and sam3d backends, and bad videos.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use mimic::perceive::{KeypointSet, Observations};

fn videos() -> PathBuf {
    crate::human_in::shared().join("videos")
}

fn mimic(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mimic")).args(args).output().expect("mimic runs")
}

fn path_str(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Runs `mimic track` into a fresh folder; returns the output, the folder and tracks.json.
fn track(video: &Path, extra: &[&str]) -> (Output, tempfile::TempDir, Option<serde_json::Value>) {
    let dir = tempfile::tempdir().unwrap();
    let mut args = vec!["track", path_str(video), "--out", path_str(dir.path())];
    args.extend_from_slice(extra);
    let o = mimic(&args);
    let report = std::fs::read(dir.path().join("tracks.json")).ok().map(|b| serde_json::from_slice(&b).unwrap());
    (o, dir, report)
}

/// (frames, first, last) of each track, longest first, and the video's frame count.
fn spans(report: &serde_json::Value) -> (Vec<(u64, u64, u64)>, u64) {
    let s = &report["summary"];
    let tracks = s["tracks"].as_array().unwrap().iter().map(|t| (t["frames"].as_u64().unwrap(), t["first_frame"].as_u64().unwrap(), t["last_frame"].as_u64().unwrap())).collect();
    (tracks, s["video_frames"].as_u64().unwrap())
}

fn tracked(video: &str) -> (Vec<(u64, u64, u64)>, u64, tempfile::TempDir) {
    let (o, dir, report) = track(&videos().join(video), &["--no-overlay"]);
    assert_eq!(o.status.code(), Some(0), "{video}: {}", String::from_utf8_lossy(&o.stderr));
    println!("{}", String::from_utf8_lossy(&o.stdout));
    let (t, n) = spans(&report.expect("tracks.json written"));
    (t, n, dir)
}

/// Tracks of at least `min_frames` (shorter ones are flickers the summary still lists).
fn real(tracks: &[(u64, u64, u64)], min_frames: u64) -> Vec<(u64, u64, u64)> {
    tracks.iter().copied().filter(|t| t.0 >= min_frames).collect()
}

#[test]
fn phalp_runner_is_one_track_over_nine_tenths_of_the_clip() {
    let (t, n, _) = tracked("phalp_vid.mp4");
    assert!(t[0].0 as f64 >= 0.9 * n as f64, "{t:?} of {n}");
    assert_eq!(real(&t, 10).len(), 1, "{t:?}");
}

#[test]
fn juggler_is_one_track_through_the_kicks() {
    let (t, n, _) = tracked("sam2_05_default_juggle.mp4");
    assert!(t[0].0 as f64 >= 0.95 * n as f64, "{t:?} of {n}");
    assert_eq!(real(&t, 10).len(), 1, "{t:?}");
}

#[test]
fn two_walkers_passing_each_other_are_two_tracks() {
    let (t, n, dir) = tracked("videomimic_multihuman_example.mp4");
    let long = real(&t, 10);
    assert_eq!(long.len(), 2, "{t:?}");
    // both span the clip: the one who walks behind the other keeps its id across the gap
    for s in &long {
        assert!(s.1 <= 5 && s.2 + 5 >= n, "{long:?} of {n}");
    }
    // the file holds the same tracks, every detection's keypoints in front of the camera
    let obs = Observations::read(&dir.path().join("observations.npz")).unwrap();
    assert_eq!((obs.keypoint_set, obs.frames.len() as u64, obs.backend.as_str()), (KeypointSet::Mediapipe33, n, "mediapipe"));
    let ids: std::collections::BTreeSet<usize> = obs.frames.iter().flat_map(|f| f.people.iter().filter_map(|p| p.track_id)).collect();
    assert_eq!(ids.len(), t.len());
    for p in obs.frames.iter().flat_map(|f| &f.people) {
        assert!(p.keypoints_in_camera.iter().all(|k| k.z > 0.5), "a person behind or at the camera");
    }
}

#[test]
fn sports2d_walker_and_acrobat_are_each_one_track_through_the_flip() {
    // the acrobat's flip off the box (frames ~185–193) changes his box too fast for IoU; the
    // free detections through it bridge his track to the one after landing
    let (t, n, _) = tracked("sports2d_demo.mp4");
    let long = real(&t, 150);
    assert_eq!(long.len(), 2, "{t:?}");
    assert_eq!(real(&t, 10).len(), 2, "{t:?}");
    assert!(long.iter().any(|s| s.1 <= 5 && s.2 + 5 >= n), "the acrobat is tracked from start to end: {t:?}");
}

#[test]
fn pexels_walker_is_one_track() {
    let (t, n, _) = tracked("glamr_pexels-walking-dynamic-5738706.mp4");
    assert!(t[0].0 as f64 >= 0.9 * n as f64, "{t:?} of {n}");
    assert_eq!(real(&t, 10).len(), 1, "{t:?}");
}

#[test]
fn placed_landmarks_reproject_onto_the_image_landmarks() {
    // independent check of the camera placement on real mediapipe output: project the stored
    // 3D keypoints with the stored intrinsics and compare with the stored 2D keypoints
    let (_, _, dir) = tracked("videomimic_multihuman_example.mp4");
    let obs = Observations::read(&dir.path().join("observations.npz")).unwrap();
    let k = obs.intrinsics;
    assert!((k.focal_px - (960f64.powi(2) + 540f64.powi(2)).sqrt()).abs() < 1e-9);
    let mut errors = Vec::new();
    for p in obs.frames.iter().flat_map(|f| &f.people) {
        let h = p.bbox.y2 - p.bbox.y1;
        for ((x, uv), c) in p.keypoints_in_camera.iter().zip(&p.keypoints_px).zip(&p.keypoint_confidence) {
            if *c >= 0.5 {
                errors.push((k.project(x) - uv).norm() / h);
            }
        }
    }
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    println!("reprojection error / box height: median {median:.3}, p90 {:.3}", errors[errors.len() * 9 / 10]);
    assert!(median < 0.05, "{median}");
}

#[test]
fn overlay_has_every_frame_and_draws_inside_the_tracked_boxes() {
    let video = videos().join("videomimic_multihuman_example.mp4");
    let (o, dir, report) = track(&video, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, n) = spans(&report.unwrap());
    let overlay = dir.path().join("overlay.mp4");
    let info = mimic::io::VideoInfo::probe(&overlay).unwrap();
    assert_eq!((info.width, info.height, info.frame_count() as u64), (960, 540, n));
    // frame 0 of input and overlay: the pixels that changed lie on or near the people's boxes
    let obs = Observations::read(&dir.path().join("observations.npz")).unwrap();
    let (mut a, mut b) = (mimic::io::VideoReader::open(&video).unwrap(), mimic::io::VideoReader::open(&overlay).unwrap());
    let (fa, fb) = (a.next_frame().unwrap().unwrap(), b.next_frame().unwrap().unwrap());
    let (mut changed, mut near_box) = (0usize, 0usize);
    for y in 0..540 {
        for x in 0..960 {
            let i = (y * 960 + x) * 3;
            if (0..3).any(|c| (fa.rgb[i + c] as i32 - fb.rgb[i + c] as i32).abs() > 80) {
                changed += 1;
                let (xf, yf) = (x as f64, y as f64);
                if obs.frames[0].people.iter().any(|p| xf >= p.bbox.x1 - 8.0 && xf <= p.bbox.x2 + 40.0 && yf >= p.bbox.y1 - 40.0 && yf <= p.bbox.y2 + 8.0) {
                    near_box += 1;
                }
            }
        }
    }
    assert!(changed > 500, "nothing drawn ({changed} pixels changed)");
    assert!(near_box as f64 >= 0.97 * changed as f64, "{near_box} of {changed} changed pixels near a box");
}

#[test]
fn the_dump_backend_reads_back_what_mediapipe_wrote() {
    let video = videos().join("videomimic_multihuman_example.mp4");
    let (o, first, report) = track(&video, &["--no-overlay"]);
    assert_eq!(o.status.code(), Some(0));
    let obs_file = first.path().join("observations.npz");
    let (o, _, again) = track(&video, &["--no-overlay", "--backend", "dump", "--observations", path_str(&obs_file)]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(report.unwrap()["summary"], again.unwrap()["summary"]);
    // inspect reads the file
    let o = mimic(&["inspect", "--json", path_str(&obs_file)]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!((v["kind"].as_str(), v["backend"].as_str(), v["keypoint_set"].as_str()), (Some("observations"), Some("mediapipe"), Some("mediapipe33")));
    assert_eq!(v["tracks"].as_array().unwrap().len(), 2);
    // a dump made from another video is refused
    let other = videos().join("phalp_vid.mp4");
    let (o, dir, _) = track(&other, &["--no-overlay", "--backend", "dump", "--observations", path_str(&obs_file)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("frames"), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none(), "output written on failure");
}

#[test]
fn sam3d_without_its_install_exits_2_naming_what_is_missing() {
    let video = videos().join("videomimic_multihuman_example.mp4");
    let (o, dir, _) = track(&video, &["--backend", "sam3d"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("perceive.sam3d_checkpoint") && err.contains("fix:"), "{err}");
    assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none());
    // with files given, what is missing on this machine (PyTorch, a GPU or the package) is named
    let fake = dir.path().join("model.ckpt");
    std::fs::write(&fake, "x").unwrap();
    let ck = format!("perceive.sam3d_checkpoint={}", fake.display());
    let mhr = format!("perceive.sam3d_mhr_path={}", fake.display());
    let (o, _, _) = track(&video, &["--backend", "sam3d", "--set", &ck, "--set", &mhr]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("sam3d backend needs") && err.contains("fix:") && (err.contains("PyTorch") || err.contains("GPU") || err.contains("sam_3d_body")), "{err}");
}

#[test]
fn an_unknown_backend_lists_the_valid_ones() {
    let (o, _, _) = track(&videos().join("phalp_vid.mp4"), &["--backend", "openpose"]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("mediapipe, sam3d, dump"), "{err}");
}

#[test]
fn person_free_corrupt_empty_and_truncated_videos_exit_2_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    // a test pattern: no person
    let pattern = dir.path().join("pattern.mp4");
    let o = Command::new("ffmpeg").args(["-v", "error", "-y", "-f", "lavfi", "-i", "testsrc=size=320x240:rate=25", "-frames:v", "40", "-c:v", "libx264", "-pix_fmt", "yuv420p"]).arg(&pattern).output().unwrap();
    assert!(o.status.success());
    let junk = dir.path().join("junk.mp4");
    std::fs::write(&junk, b"this is not a video at all").unwrap();
    let empty = dir.path().join("empty.mp4");
    std::fs::write(&empty, b"").unwrap();
    // the juggling clip cut at 40 % of its bytes
    let whole = std::fs::read(videos().join("sam2_05_default_juggle.mp4")).unwrap();
    let cut = dir.path().join("cut.mp4");
    std::fs::write(&cut, &whole[..whole.len() * 2 / 5]).unwrap();
    for (clip, expect) in [(&pattern, "no person"), (&junk, "junk.mp4"), (&empty, "empty.mp4"), (&cut, "cut.mp4")] {
        let (o, out, _) = track(clip, &[]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{}: {err}", clip.display());
        assert!(err.contains(expect) && err.contains("fix:"), "{}: {err}", clip.display());
        assert!(std::fs::read_dir(out.path()).unwrap().next().is_none(), "{}: output written", clip.display());
    }
}
