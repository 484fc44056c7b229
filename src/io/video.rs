//! Video in, streamed through Debian's `ffmpeg` and `ffprobe` as subprocesses (no codec code of
//! our own: ffmpeg reads H.264, VP9, MJPEG/AVI, MOV and the rest).
//!
//! `VideoReader::open` probes the stream (size, rate, frame count, rotation) and every frame's
//! presentation time (packet pts, sorted: variable frame rate kept); `next_frame` reads one
//! RGB24 frame at a time from ffmpeg's stdout, so a clip is never held whole in memory. The
//! display rotation is applied by ffmpeg (its autorotate), and `width`/`height` are the
//! rotated frame's.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};

use super::IoError;

/// What a video holds, after rotation.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct VideoInfo {
    pub path: PathBuf,
    pub codec: String,
    /// Frame size as displayed (px), the rotation applied.
    pub width: usize,
    pub height: usize,
    /// Average frame rate (Hz).
    pub fps: f64,
    /// Display rotation from the stream's metadata (degrees, counter-clockwise).
    pub rotation_deg: f64,
    /// Every frame's presentation time (s, from the first frame), in display order.
    pub timestamps_s: Vec<f64>,
}

impl VideoInfo {
    pub fn frame_count(&self) -> usize {
        self.timestamps_s.len()
    }
}

/// One decoded frame, RGB24 row-major.
#[derive(Debug, Clone)]
pub struct VideoFrame {
    pub index: usize,
    pub time_s: f64,
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

/// A running ffmpeg decode.
pub struct VideoReader {
    pub info: VideoInfo,
    child: Child,
    stdout: ChildStdout,
    /// What ffmpeg says on stderr, drained by a thread so a chatty decode cannot block (the
    /// first 8 KiB kept; the thread ends when ffmpeg closes stderr).
    said: Option<std::thread::JoinHandle<String>>,
    next: usize,
}

fn content(path: &Path, reason: impl Into<String>) -> IoError {
    IoError::Content { path: path.to_path_buf(), reason: reason.into() }
}

/// Runs a probe command, returning its stdout or an error carrying what it said.
fn run_probe(path: &Path, args: &[&str]) -> Result<String, IoError> {
    let out = Command::new("ffprobe").args(["-v", "error"]).args(args).arg(path).output().map_err(|e| IoError::Unreadable {
        path: path.to_path_buf(),
        reason: format!("cannot run ffprobe ({e}); fix: install ffmpeg (scripts/setup does: apt-get install ffmpeg)"),
    })?;
    let said = String::from_utf8_lossy(&out.stderr).trim().to_string();
    if !out.status.success() {
        let said = said.lines().map(str::trim).collect::<Vec<_>>().join("; ");
        return Err(content(path, format!("not a readable video; ffprobe said: {}; fix: pass a video file ffmpeg reads (mp4, mov, mkv, webm, avi)", if said.is_empty() { "nothing" } else { &said })));
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// "30000/1001" → 29.97.
fn rate(text: &str) -> Option<f64> {
    let (n, d) = text.split_once('/').unwrap_or((text, "1"));
    let (n, d): (f64, f64) = (n.trim().parse().ok()?, d.trim().parse().ok()?);
    (d != 0.0 && n > 0.0).then_some(n / d)
}

impl VideoInfo {
    pub fn probe(path: &Path) -> Result<Self, IoError> {
        if !path.is_file() {
            return Err(IoError::Unreadable { path: path.to_path_buf(), reason: "no such file".into() });
        }
        let json = run_probe(path, &["-select_streams", "v:0", "-show_entries", "stream=codec_name,width,height,avg_frame_rate,r_frame_rate:stream_side_data=rotation:stream_tags=rotate", "-of", "json"])?;
        let v: serde_json::Value = serde_json::from_str(&json).map_err(|e| content(path, format!("ffprobe's answer did not parse: {e}")))?;
        let Some(stream) = v["streams"].get(0) else {
            return Err(content(path, "has no video stream; fix: pass a video file (mp4, mkv, webm, avi, mov)"));
        };
        let (w, h) = (stream["width"].as_u64().unwrap_or(0) as usize, stream["height"].as_u64().unwrap_or(0) as usize);
        if w == 0 || h == 0 {
            return Err(content(path, "the video stream has no frame size"));
        }
        let rotation_deg = stream["side_data_list"]
            .as_array()
            .and_then(|l| l.iter().find_map(|s| s["rotation"].as_f64()))
            .or_else(|| stream["tags"]["rotate"].as_str().and_then(|r| r.parse::<f64>().ok()).map(|r| -r))
            .unwrap_or(0.0);
        let quarter_turn = (rotation_deg.rem_euclid(180.0) - 90.0).abs() < 1.0;
        let (width, height) = if quarter_turn { (h, w) } else { (w, h) };
        let fps = stream["avg_frame_rate"].as_str().and_then(rate).or_else(|| stream["r_frame_rate"].as_str().and_then(rate)).unwrap_or(0.0);
        // presentation times from the packets (no decode), sorted into display order
        let pts = run_probe(path, &["-select_streams", "v:0", "-show_entries", "packet=pts_time", "-of", "csv=p=0"])?;
        let mut times: Vec<f64> = pts.lines().filter_map(|l| l.trim().trim_end_matches(',').parse::<f64>().ok()).collect();
        times.sort_by(f64::total_cmp);
        if times.is_empty() {
            return Err(content(path, "the video stream holds no frames"));
        }
        let t0 = times[0];
        let timestamps_s = times.iter().map(|t| t - t0).collect();
        let fps = if fps > 0.0 { fps } else { 30.0 };
        Ok(Self { path: path.to_path_buf(), codec: stream["codec_name"].as_str().unwrap_or("?").to_string(), width, height, fps, rotation_deg, timestamps_s })
    }
}

impl VideoReader {
    pub fn open(path: &Path) -> Result<Self, IoError> {
        let info = VideoInfo::probe(path)?;
        // one frame out per frame in (passthrough: no frame dropped or duplicated for a
        // variable rate), rotated for display, RGB24 on stdout
        let child = Command::new("ffmpeg")
            .args(["-v", "error", "-nostdin", "-i"])
            .arg(path)
            .args(["-map", "0:v:0", "-fps_mode", "passthrough", "-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| IoError::Unreadable { path: path.to_path_buf(), reason: format!("cannot run ffmpeg ({e}); fix: install ffmpeg (scripts/setup does)") })?;
        let mut child = child;
        let stdout = child.stdout.take().ok_or_else(|| content(path, "ffmpeg gave no output pipe"))?;
        let said = child.stderr.take().map(|mut err| {
            std::thread::spawn(move || {
                let (mut said, mut buf) = (String::new(), [0u8; 4096]);
                while let Ok(k) = err.read(&mut buf) {
                    if k == 0 {
                        break;
                    }
                    if said.len() < 8192 {
                        said.push_str(&String::from_utf8_lossy(&buf[..k]));
                    }
                }
                said
            })
        });
        Ok(Self { info, child, stdout, said, next: 0 })
    }

    /// The next frame, `None` at the end; a decode that stops short names the frame and what
    /// ffmpeg said.
    pub fn next_frame(&mut self) -> Result<Option<VideoFrame>, IoError> {
        let (w, h) = (self.info.width, self.info.height);
        let mut rgb = vec![0u8; w * h * 3];
        let mut filled = 0;
        while filled < rgb.len() {
            match self.stdout.read(&mut rgb[filled..]) {
                Ok(0) => break,
                Ok(k) => filled += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(IoError::Frame { path: self.info.path.clone(), frame: self.next, reason: format!("reading ffmpeg's output: {e}") }),
            }
        }
        if filled == 0 {
            let status = self.child.wait().map_err(|e| IoError::Frame { path: self.info.path.clone(), frame: self.next, reason: e.to_string() })?;
            let said = self.said.take().and_then(|h| h.join().ok()).unwrap_or_default();
            if !status.success() || self.next == 0 {
                return Err(IoError::Frame { path: self.info.path.clone(), frame: self.next, reason: format!("ffmpeg stopped ({}): {}", status, if said.trim().is_empty() { "no frames decoded" } else { said.trim() }) });
            }
            return Ok(None);
        }
        if filled < rgb.len() {
            return Err(IoError::Frame { path: self.info.path.clone(), frame: self.next, reason: format!("truncated frame ({filled} of {} bytes)", rgb.len()) });
        }
        let index = self.next;
        self.next += 1;
        let time_s = self.info.timestamps_s.get(index).copied().unwrap_or(index as f64 / self.info.fps);
        Ok(Some(VideoFrame { index, time_s, width: w, height: h, rgb }))
    }
}

impl Drop for VideoReader {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
