//! Video out: RGB24 frames piped into Debian's `ffmpeg` (H.264, yuv420p, `.mp4`). Written to
//! `<name>.partial.mp4` and renamed by `finish`, so a failed run leaves no half-written video.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

use super::IoError;

pub struct VideoWriter {
    path: PathBuf,
    partial: PathBuf,
    /// `None` once finished.
    child: Option<Child>,
    stdin: Option<ChildStdin>,
    frame_bytes: usize,
}

impl VideoWriter {
    /// Starts an encode of `width` × `height` frames at `fps` into `path`.
    pub fn create(path: &Path, width: usize, height: usize, fps: f64) -> Result<Self, IoError> {
        let partial = path.with_extension("partial.mp4");
        let werr = |reason: String| IoError::Write { path: path.to_path_buf(), reason };
        let mut child = Command::new("ffmpeg")
            .args(["-v", "error", "-nostdin", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", &format!("{width}x{height}"), "-r", &format!("{fps}"), "-i", "-"])
            // even sizes for yuv420p; veryfast: the overlay is for looking at, not archiving
            .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-preset", "veryfast", "-crf", "23", "-pix_fmt", "yuv420p", "-f", "mp4"])
            .arg(&partial)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| werr(format!("cannot run ffmpeg ({e}); fix: install ffmpeg (scripts/setup does)")))?;
        let stdin = child.stdin.take();
        Ok(Self { path: path.to_path_buf(), partial, child: Some(child), stdin, frame_bytes: width * height * 3 })
    }

    pub fn write_frame(&mut self, rgb: &[u8]) -> Result<(), IoError> {
        if rgb.len() != self.frame_bytes {
            return Err(IoError::Write { path: self.path.clone(), reason: format!("frame of {} bytes, expected {}", rgb.len(), self.frame_bytes) });
        }
        let stdin = self.stdin.as_mut().expect("open until finish");
        stdin.write_all(rgb).map_err(|e| self.failure(format!("ffmpeg stopped taking frames ({e})")))
    }

    /// Ends the encode and moves the file into place.
    pub fn finish(mut self) -> Result<(), IoError> {
        drop(self.stdin.take());
        let child = self.child.take().expect("running until finish");
        let out = child
            .wait_with_output()
            .map_err(|e| IoError::Write { path: self.path.clone(), reason: e.to_string() })?;
        if !out.status.success() {
            return Err(self.failure(format!("ffmpeg failed ({}): {}", out.status, String::from_utf8_lossy(&out.stderr).trim())));
        }
        std::fs::rename(&self.partial, &self.path).map_err(|e| IoError::Write { path: self.path.clone(), reason: e.to_string() })
    }

    fn failure(&self, reason: String) -> IoError {
        let _ = std::fs::remove_file(&self.partial);
        IoError::Write { path: self.path.clone(), reason }
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        // an unfinished encode (error or early return) leaves nothing behind
        if let Some(mut child) = self.child.take() {
            drop(self.stdin.take());
            let _ = child.kill();
            let _ = child.wait();
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}
