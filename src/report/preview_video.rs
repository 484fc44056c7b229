//! preview.mp4: the input beside the robot. Left, the input frame with the tracked skeletons
//! (a video) or the human skeleton drawn from the same camera as the robot (mocap); right, one
//! MuJoCo render per track (offscreen, OSMesa). Frames where a per-frame check fails get a red
//! border and the check's name. Software rendering costs ~90 ms a frame at 320×240, so the
//! preview runs at most `MAX_FPS` frames a second (every k-th input frame).

use std::collections::BTreeSet;
use std::path::Path;

use image::imageops::FilterType;
use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_rect_mut, draw_hollow_rect_mut, draw_line_segment_mut};
use imageproc::rect::Rect;
use nalgebra::{Point3, Vector3};

use crate::io::{IoError, VideoReader, VideoWriter};
use crate::perceive::TrackOverlay;
use crate::pipeline::{TrackRun, ValidateRun};
use crate::project::ProjectPaths;
use crate::sim::{MotionRenderer, SimError};

/// Panel size (px) and the preview's highest frame rate (Hz).
pub const PANEL_W: u32 = 320;
pub const PANEL_H: u32 = 240;
pub const MAX_FPS: f64 = 10.0;
/// Robot panels shown side by side at most (the longest tracks).
pub const MAX_TRACKS: usize = 3;

#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    #[error(transparent)]
    Io(#[from] IoError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Perceive(#[from] crate::perceive::PerceiveError),
}

/// What the preview holds: its rate and the input frames it shows.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PreviewInfo {
    pub fps: f64,
    pub every_nth_frame: usize,
    pub frames: usize,
    pub width_px: u32,
    pub height_px: u32,
    pub tracks_shown: Vec<usize>,
}

/// Renders and encodes the preview into `out`; `progress(done, total)` per frame.
pub fn write_preview(run: &ValidateRun, paths: &ProjectPaths, out: &Path, progress: &mut dyn FnMut(usize, usize)) -> Result<PreviewInfo, PreviewError> {
    let stride = (run.fps / MAX_FPS).ceil().max(1.0) as usize;
    let shown_frames: Vec<usize> = (0..run.frames).step_by(stride).collect();
    let mut tracks: Vec<&TrackRun> = run.tracks.iter().collect();
    tracks.sort_by_key(|t| std::cmp::Reverse(t.retarget.motion.n_frames()));
    tracks.truncate(MAX_TRACKS);
    tracks.sort_by_key(|t| t.id);
    let overlay = TrackOverlay::new()?;

    // ---- robot renders, per track, of the input frames it covers
    // the video's own viewpoint where there is one, else a three-quarter view
    let forward = match run.world_from_camera {
        Some(c) => c.rotation * Vector3::z(),
        None => default_forward(),
    };
    let renderer = MotionRenderer::looking_along(PANEL_W, PANEL_H, forward);
    let mut renders: Vec<Vec<Option<RgbImage>>> = Vec::new();
    for t in &tracks {
        let n = t.retarget.motion.n_frames();
        let local: Vec<usize> = shown_frames.iter().filter(|f| **f >= t.first_frame && **f < t.first_frame + n).map(|f| f - t.first_frame).collect();
        let mut images = renderer.render(paths, &run.validator.robot, &t.retarget.motion, &local)?.into_iter();
        renders.push(shown_frames.iter().map(|f| if *f >= t.first_frame && *f < t.first_frame + n { images.next() } else { None }).collect());
    }
    let failed: Vec<BTreeSet<usize>> = tracks.iter().map(|t| super::mcap_log::failed_frames(t)).collect();
    let failed_names: Vec<Vec<(String, BTreeSet<usize>)>> =
        tracks.iter().map(|t| t.report.verdict.failed.iter().filter(|c| !c.frames.is_empty()).map(|c| (c.metric.clone(), c.frames.iter().copied().collect())).collect()).collect();

    // ---- left panel: the input frame with its skeletons, or the human from the robot's camera
    let left_w = match &run.video {
        Some(v) => ((v.width as f64 * PANEL_H as f64 / v.height as f64).round() as u32).max(2) & !1,
        None => PANEL_W,
    };
    let width = left_w + PANEL_W * tracks.len().max(1) as u32;
    let mut writer = VideoWriter::create(out, width as usize, PANEL_H as usize, run.fps / stride as f64)?;
    let mut reader = match &run.video {
        Some(v) => Some(VideoReader::open(&v.path)?),
        None => None,
    };
    for (k, &f) in shown_frames.iter().enumerate() {
        let mut canvas = RgbImage::from_pixel(width, PANEL_H, Rgb([24, 24, 24]));
        let left = match (&mut reader, &run.observations) {
            (Some(r), Some(obs)) => input_panel(r, obs, &overlay, f, left_w)?,
            _ => human_panel(&run.tracks[0], f),
        };
        image::imageops::overlay(&mut canvas, &left, 0, 0);
        for (i, t) in tracks.iter().enumerate() {
            let x = left_w + PANEL_W * i as u32;
            if let Some(img) = &renders[i][k] {
                image::imageops::overlay(&mut canvas, img, x as i64, 0);
            }
            let local = f.checked_sub(t.first_frame);
            let bad = local.is_some_and(|l| failed[i].contains(&l));
            let label = format!("track {} frame {f}", t.id);
            overlay.label(&mut canvas, x as i32 + 6, 4, 14.0, &label, [255, 255, 255]);
            if bad {
                for o in 0..4 {
                    draw_hollow_rect_mut(&mut canvas, Rect::at(x as i32 + o, o).of_size(PANEL_W - 2 * o as u32, PANEL_H - 2 * o as u32), Rgb([230, 30, 30]));
                }
                let names: Vec<&str> = failed_names[i].iter().filter(|(_, fr)| local.is_some_and(|l| fr.contains(&l))).map(|(n, _)| n.as_str()).collect();
                draw_filled_rect_mut(&mut canvas, Rect::at(x as i32 + 4, PANEL_H as i32 - 22).of_size(PANEL_W - 8, 18), Rgb([230, 30, 30]));
                overlay.label(&mut canvas, x as i32 + 8, PANEL_H as i32 - 21, 14.0, &format!("FAIL {}", names.join(", ")), [255, 255, 255]);
            }
        }
        writer.write_frame(canvas.as_raw())?;
        progress(k + 1, shown_frames.len());
    }
    writer.finish()?;
    Ok(PreviewInfo { fps: run.fps / stride as f64, every_nth_frame: stride, frames: shown_frames.len(), width_px: width, height_px: PANEL_H, tracks_shown: tracks.iter().map(|t| t.id).collect() })
}

/// The mocap preview's view: azimuth 135°, elevation −15° (MuJoCo's free-camera angles).
fn default_forward() -> Vector3<f64> {
    let (az, el): (f64, f64) = (135f64.to_radians(), (-15f64).to_radians());
    Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
}

/// Decodes up to input frame `f` and returns it with the tracked skeletons, scaled to the panel.
fn input_panel(reader: &mut VideoReader, obs: &crate::perceive::Observations, overlay: &TrackOverlay, f: usize, w: u32) -> Result<RgbImage, PreviewError> {
    loop {
        let Some(frame) = reader.next_frame()? else {
            return Ok(RgbImage::new(w, PANEL_H));
        };
        if frame.index < f {
            continue;
        }
        let mut image = RgbImage::from_raw(frame.width as u32, frame.height as u32, frame.rgb).expect("frame size matches");
        if f < obs.frames.len() {
            overlay.draw(&mut image, obs, f);
        }
        return Ok(image::imageops::resize(&image, w, PANEL_H, FilterType::Triangle));
    }
}

/// The human's skeleton at frame `f`, seen by the robot panels' camera (distance 3 m,
/// elevation −15°, azimuth 135°, looking 0.8 m above the floor, 45° vertical field of view) scaled
/// up by the retargeting scale, so the human fills its panel as the robot fills its own.
fn human_panel(t: &TrackRun, f: usize) -> RgbImage {
    let mut img = RgbImage::from_pixel(PANEL_W, PANEL_H, Rgb([40, 44, 52]));
    let Some(f) = f.checked_sub(t.first_frame).filter(|l| *l < t.human.n_frames) else { return img };
    // the robot's camera scaled up to the human (robot = human × s about the human's floor)
    let s = t.retarget.stats.scale.max(0.1);
    let pelvis = t.human.canonical_position(f, crate::body::BodyJoint::Pelvis).unwrap_or_else(|| t.human.position(f, 0));
    let forward = default_forward();
    let lookat = Point3::new(pelvis.x, pelvis.y, t.retarget.stats.human_floor_z_m + 0.8 / s);
    let eye = lookat - (3.0 / s) * forward;
    let right = forward.cross(&Vector3::z()).normalize();
    let up = right.cross(&forward);
    let focal = PANEL_H as f64 / 2.0 / (22.5f64.to_radians()).tan();
    let project = |p: Vector3<f64>| -> Option<(f32, f32)> {
        let d = Point3::from(p) - eye;
        let z = d.dot(&forward);
        (z > 0.05).then(|| ((PANEL_W as f64 / 2.0 + focal * d.dot(&right) / z) as f32, (PANEL_H as f64 / 2.0 - focal * d.dot(&up) / z) as f32))
    };
    for (j, parent) in t.human.skeleton.parents.iter().enumerate() {
        let Some(p) = parent else { continue };
        if let (Some(a), Some(b)) = (project(t.human.position(f, *p)), project(t.human.position(f, j))) {
            draw_line_segment_mut(&mut img, a, b, Rgb([255, 200, 60]));
            draw_line_segment_mut(&mut img, (a.0 + 1.0, a.1), (b.0 + 1.0, b.1), Rgb([255, 200, 60]));
        }
    }
    img
}
