//! Tracks onto observations, and the overlay a person looks at: every frame with each person's
//! box, track id and skeleton drawn (imageproc; text in DejaVu Sans from fonts-dejavu-core).

use std::path::{Path, PathBuf};

use ab_glyph::{FontVec, PxScale};
use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_circle_mut, draw_filled_rect_mut, draw_hollow_rect_mut, draw_line_segment_mut, draw_text_mut};
use imageproc::rect::Rect;

use super::{Observations, PerceiveError};
use crate::config::TrackSection;
use crate::io::{IoError, VideoReader, VideoWriter};
use crate::track::{self, PixelBox, Tracks};

/// Fonts tried in order (Debian's fonts-dejavu-core first).
const FONTS: [&str; 2] = ["/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf", "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"];
const PALETTE: [[u8; 3]; 8] = [[230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200], [245, 130, 48], [145, 30, 180], [70, 240, 240], [240, 50, 230]];
const UNTRACKED: [u8; 3] = [160, 160, 160];

/// Runs SORT (and the tracklet linking) on the observations' boxes and writes each person's track id (`None` for
/// detections no confirmed track took).
pub fn assign_tracks(observations: &mut Observations, cfg: &TrackSection) -> Tracks {
    let boxes: Vec<Vec<PixelBox>> = observations.frames.iter().map(|f| f.people.iter().map(|p| p.bbox).collect()).collect();
    let mut tracks = track::run(&boxes, cfg);
    track::link_tracklets(&mut tracks, &boxes, cfg);
    for (frame, assigned) in observations.frames.iter_mut().zip(&tracks.frames) {
        for p in &mut frame.people {
            p.track_id = None;
        }
        for &(id, d) in assigned {
            frame.people[d].track_id = Some(id);
        }
    }
    tracks
}

pub struct TrackOverlay {
    font: FontVec,
}

impl TrackOverlay {
    pub fn new() -> Result<Self, PerceiveError> {
        let bytes = FONTS.iter().find_map(|p| std::fs::read(p).ok()).ok_or_else(|| PerceiveError::Dump {
            path: PathBuf::from(FONTS[1]),
            reason: "no font for the overlay's track ids; fix: apt-get install fonts-dejavu-core (scripts/setup does)".into(),
        })?;
        let font = FontVec::try_from_vec(bytes).map_err(|e| PerceiveError::Dump { path: PathBuf::from(FONTS[1]), reason: format!("unreadable font: {e}") })?;
        Ok(Self { font })
    }

    /// Draws one frame's people onto `image`.
    pub fn draw(&self, image: &mut RgbImage, observations: &Observations, frame: usize) {
        let scale = (image.height() as f32 / 720.0).max(0.5);
        let thick = (2.0 * scale).round().max(1.0) as i32;
        let bones = observations.keypoint_set.bones();
        for p in &observations.frames[frame].people {
            let color = Rgb(p.track_id.map(|id| PALETTE[id % PALETTE.len()]).unwrap_or(UNTRACKED));
            for &(a, b) in bones {
                let visible = |i: usize| p.keypoint_confidence.get(i).copied().unwrap_or(0.0) >= 0.3;
                if visible(a) && visible(b) {
                    let (pa, pb) = (p.keypoints_px[a], p.keypoints_px[b]);
                    for o in -(thick / 2)..=(thick / 2) {
                        let o = o as f32;
                        draw_line_segment_mut(image, (pa.x as f32 + o, pa.y as f32), (pb.x as f32 + o, pb.y as f32), color);
                        draw_line_segment_mut(image, (pa.x as f32, pa.y as f32 + o), (pb.x as f32, pb.y as f32 + o), color);
                    }
                }
            }
            for (k, c) in p.keypoints_px.iter().zip(&p.keypoint_confidence) {
                if *c >= 0.3 {
                    draw_filled_circle_mut(image, (k.x as i32, k.y as i32), thick + 1, color);
                }
            }
            let (x1, y1) = (p.bbox.x1.max(0.0) as i32, p.bbox.y1.max(0.0) as i32);
            let (w, h) = ((p.bbox.x2 - p.bbox.x1).max(2.0) as u32, (p.bbox.y2 - p.bbox.y1).max(2.0) as u32);
            for o in 0..thick {
                draw_hollow_rect_mut(image, Rect::at(x1 + o, y1 + o).of_size(w.saturating_sub(2 * o as u32).max(1), h.saturating_sub(2 * o as u32).max(1)), color);
            }
            let label = p.track_id.map(|id| format!("{id}")).unwrap_or_else(|| "?".into());
            let px = PxScale::from(28.0 * scale);
            let label_h = (32.0 * scale) as u32;
            draw_filled_rect_mut(image, Rect::at(x1, (y1 - label_h as i32).max(0)).of_size(label_h * label.len() as u32 * 2 / 3 + 8, label_h), color);
            draw_text_mut(image, Rgb([0, 0, 0]), x1 + 4, (y1 - label_h as i32).max(0), px, &self.font, &label);
        }
    }

    /// Writes `text` with its top-left corner at (x, y), `size_px` tall.
    pub fn label(&self, image: &mut RgbImage, x: i32, y: i32, size_px: f32, text: &str, color: [u8; 3]) {
        draw_text_mut(image, Rgb(color), x, y, PxScale::from(size_px), &self.font, text);
    }

    /// Decodes `video` again and writes `out` with every frame drawn; `progress(done, total)`.
    pub fn render(&self, video: &Path, observations: &Observations, out: &Path, progress: &mut dyn FnMut(usize, usize)) -> Result<(), PerceiveError> {
        let mut reader = VideoReader::open(video)?;
        let (w, h) = (reader.info.width, reader.info.height);
        let total = reader.info.frame_count();
        let mut writer = VideoWriter::create(out, w, h, reader.info.fps)?;
        while let Some(frame) = reader.next_frame()? {
            if frame.index >= observations.frames.len() {
                return Err(PerceiveError::Video(IoError::Frame { path: video.to_path_buf(), frame: frame.index, reason: "more frames than the observations hold".into() }));
            }
            let mut image = RgbImage::from_raw(w as u32, h as u32, frame.rgb).expect("frame size matches");
            self.draw(&mut image, observations, frame.index);
            writer.write_frame(image.as_raw())?;
            progress(frame.index + 1, total);
        }
        writer.finish()?;
        Ok(())
    }
}
