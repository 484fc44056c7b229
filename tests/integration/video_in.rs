//! Video decoding through ffmpeg on clips made by ffmpeg itself (known size, rate, frame count,
//! timestamps, rotation), the shared real clips, and broken files.

use std::path::{Path, PathBuf};
use std::process::Command;

use mimic::io::{VideoInfo, VideoReader};

/// Makes a clip from ffmpeg's test pattern: `seconds` at `fps`, `w`×`h`, with `codec_args`.
fn make_clip(dir: &Path, name: &str, w: usize, h: usize, fps: u32, frames: usize, codec_args: &[&str], extra_in: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let src = format!("testsrc=size={w}x{h}:rate={fps}");
    let o = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-f", "lavfi", "-i", &src])
        .args(extra_in)
        .args(["-frames:v", &frames.to_string()])
        .args(codec_args)
        .arg(&out)
        .output()
        .expect("ffmpeg runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

fn decode_all(path: &Path) -> (VideoInfo, Vec<(usize, f64, usize, usize, u64)>) {
    let mut r = VideoReader::open(path).unwrap();
    let mut frames = Vec::new();
    while let Some(f) = r.next_frame().unwrap() {
        assert_eq!(f.rgb.len(), f.width * f.height * 3);
        frames.push((f.index, f.time_s, f.width, f.height, f.rgb.iter().map(|&b| b as u64).sum()));
    }
    (r.info.clone(), frames)
}

#[test]
fn h264_vp9_avi_and_mov_decode_with_their_size_rate_and_frame_count() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[&str]); 4] = [
        ("a.mp4", &["-c:v", "libx264", "-pix_fmt", "yuv420p"]),
        ("b.webm", &["-c:v", "libvpx-vp9", "-b:v", "200k"]),
        ("c.avi", &["-c:v", "mjpeg"]),
        ("d.mov", &["-c:v", "libx264", "-pix_fmt", "yuv420p"]),
    ];
    for (name, codec) in cases {
        let clip = make_clip(dir.path(), name, 160, 96, 25, 30, codec, &[]);
        let (info, frames) = decode_all(&clip);
        assert_eq!((info.width, info.height), (160, 96), "{name}");
        assert!((info.fps - 25.0).abs() < 1e-6, "{name}: {}", info.fps);
        assert_eq!(info.frame_count(), 30, "{name}");
        assert_eq!(frames.len(), 30, "{name}");
        // timestamps at 1/25 s steps from 0
        for (k, (_, t, ..)) in frames.iter().enumerate() {
            assert!((t - k as f64 / 25.0).abs() < 1e-3, "{name}: frame {k} at {t}");
        }
        // the test pattern moves: frames differ
        assert_ne!(frames[0].4, frames[29].4, "{name}");
    }
}

#[test]
fn a_variable_frame_rate_keeps_its_timestamps() {
    let dir = tempfile::tempdir().unwrap();
    // 20 frames at 30 fps with a 0.5 s pause after frame 9
    let clip = make_clip(dir.path(), "vfr.mp4", 64, 64, 30, 20, &["-fps_mode", "vfr", "-c:v", "libx264", "-pix_fmt", "yuv420p"], &["-vf", "setpts='(N/30+gte(N\\,10)*0.5)/TB'"]);
    let (_, frames) = decode_all(&clip);
    assert_eq!(frames.len(), 20);
    // against ffprobe's decoded frames' own timestamps (a second path: decode, not packets)
    let o = Command::new("ffprobe").args(["-v", "error", "-select_streams", "v:0", "-show_entries", "frame=best_effort_timestamp_time", "-of", "csv=p=0"]).arg(&clip).output().unwrap();
    let decoded: Vec<f64> = String::from_utf8_lossy(&o.stdout).lines().filter_map(|l| l.trim().trim_end_matches(',').parse().ok()).collect();
    assert_eq!(decoded.len(), 20);
    for (k, (_, t, ..)) in frames.iter().enumerate() {
        assert!((t - (decoded[k] - decoded[0])).abs() < 1e-6, "frame {k}: {t} vs {}", decoded[k] - decoded[0]);
    }
    // the pause is kept (the muxer may round its first frame by a tick), every other step is
    // one frame
    let steps: Vec<f64> = frames.windows(2).map(|w| w[1].1 - w[0].1).collect();
    assert!(steps[9] > 0.45 && (steps[9] + steps[10] - (0.5 + 2.0 / 30.0)).abs() < 1e-3, "{steps:?}");
    assert!(steps.iter().enumerate().filter(|(k, _)| *k != 9 && *k != 10).all(|(_, d)| (d - 1.0 / 30.0).abs() < 1e-3), "{steps:?}");
}

#[test]
fn rotation_metadata_is_applied() {
    let dir = tempfile::tempdir().unwrap();
    let clip = make_clip(dir.path(), "plain.mp4", 160, 96, 25, 5, &["-c:v", "libx264", "-pix_fmt", "yuv420p"], &[]);
    let rotated = dir.path().join("rotated.mp4");
    let o = Command::new("ffmpeg").args(["-v", "error", "-y", "-i"]).arg(&clip).args(["-c", "copy", "-metadata:s:v:0", "rotate=90"]).arg(&rotated).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (info, frames) = decode_all(&rotated);
    assert!((info.rotation_deg.abs() - 90.0).abs() < 1e-6, "{}", info.rotation_deg);
    assert_eq!((info.width, info.height), (96, 160));
    assert_eq!((frames[0].2, frames[0].3), (96, 160));
}

#[test]
fn broken_empty_and_non_video_files_are_refused_with_the_file_named() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.mp4");
    std::fs::write(&empty, b"").unwrap();
    let noise = dir.path().join("noise.mp4");
    std::fs::write(&noise, (0..100_000u32).map(|i| (i.wrapping_mul(2654435761) >> 24) as u8).collect::<Vec<_>>()).unwrap();
    let text = dir.path().join("notes.mp4");
    std::fs::write(&text, "not a video\n").unwrap();
    let good = make_clip(dir.path(), "good.mp4", 64, 64, 25, 50, &["-c:v", "libx264", "-pix_fmt", "yuv420p"], &[]);
    let cut = dir.path().join("cut.mp4");
    let bytes = std::fs::read(&good).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    for bad in [&empty, &noise, &text, &cut, &dir.path().join("missing.mp4")] {
        let message = match VideoReader::open(bad) {
            Err(e) => e.to_string(),
            Ok(mut r) => loop {
                match r.next_frame() {
                    Err(e) => break e.to_string(),
                    Ok(None) => panic!("{} decoded to the end", bad.display()),
                    Ok(Some(_)) => continue,
                }
            },
        };
        println!("{message}");
        assert!(message.contains(bad.file_name().unwrap().to_str().unwrap()), "{message}");
    }
}

#[test]
fn the_shared_clips_probe_with_their_documented_size_and_rate() {
    let videos = crate::human_in::shared().join("videos");
    // (file, width, height, fps) from the shared data's README
    for (name, w, h, fps) in [
        ("phalp_vid.mp4", 1920, 1088, 30.0),
        ("sam2_05_default_juggle.mp4", 1280, 720, 24.0),
        ("sports2d_demo.mp4", 1768, 994, 30.0),
        ("videomimic_multihuman_example.mp4", 960, 540, 30.0),
        ("glamr_pexels-walking-dynamic-5738706.mp4", 960, 540, 23.976),
    ] {
        let info = VideoInfo::probe(&videos.join(name)).unwrap();
        assert_eq!((info.width, info.height), (w, h), "{name}");
        assert!((info.fps - fps).abs() < 0.01, "{name}: {}", info.fps);
        println!("{name}: {} {}x{} {:.3} fps {} frames {:.2} s", info.codec, info.width, info.height, info.fps, info.frame_count(), info.timestamps_s.last().unwrap());
    }
    // the VP9 one decodes frame by frame
    let mut r = VideoReader::open(&videos.join("sports2d_demo.mp4")).unwrap();
    let f = r.next_frame().unwrap().unwrap();
    assert_eq!((f.width, f.height), (1768, 994));
}

#[test]
fn inspect_reports_a_video_and_refuses_a_broken_one_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let clip = make_clip(dir.path(), "clip.webm", 128, 72, 24, 36, &["-c:v", "libvpx-vp9", "-b:v", "100k"], &[]);
    let bin = env!("CARGO_BIN_EXE_mimic");
    let o = Command::new(bin).args(["inspect", "--json"]).arg(&clip).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!((v["kind"].as_str(), v["frames"].as_u64(), v["codec"].as_str()), (Some("video"), Some(36), Some("vp9")));
    assert_eq!(v["size_px"], serde_json::json!([128, 72]));
    assert!((v["duration_s"].as_f64().unwrap() - 35.0 / 24.0).abs() < 1e-3);
    let junk = dir.path().join("junk.mov");
    std::fs::write(&junk, "nothing to see").unwrap();
    let o = Command::new(bin).arg("inspect").arg(&junk).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("junk.mov") && err.contains("fix:"), "{err}");
}
