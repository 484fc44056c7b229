//! Tracklet linking after SORT: a person hidden longer than `max_age` (walking behind another)
//! comes back as a new track. A track that ends is joined to one that starts later when the
//! gap is short, the new box is near where the old one's motion leads, and the box heights
//! agree. Greedy on the normalised distance; each track gets at most one successor.
//!
//! Predicted centre: c_end + v·gap, v the mean centre velocity over the last `VELOCITY_FRAMES`
//! of the ending track; accepted when |c_start − prediction| ≤ h·(base + per_frame·gap).
//! Otherwise the gap may be bridged by a chain of detections no track kept (a flip or a fall:
//! the boxes change too fast for IoU), each within `CHAIN_STEP_HEIGHTS` box heights per frame of
//! the last, with at least one detection every `CHAIN_MAX_SKIP` frames; the chain's detections
//! join the track.

use std::collections::BTreeMap;

use super::{PixelBox, Tracks};
use crate::config::TrackSection;

const VELOCITY_FRAMES: usize = 10;
/// Allowed miss distance in box heights: a fixed part and a growth per gap frame (motion the
/// constant-velocity guess does not capture: turns, stops).
const BASE_HEIGHTS: f64 = 0.5;
const PER_FRAME_HEIGHTS: f64 = 0.02;
/// Box heights of the two ends must agree within this ratio.
const MAX_HEIGHT_RATIO: f64 = 1.35;
/// A chain step may move the box centre this many box heights per frame (a sprinter moves
/// ~0.2 heights per frame at 30 fps; a tumbling person's box centre jumps with its shape).
const CHAIN_STEP_HEIGHTS: f64 = 0.35;
/// A chain has a detection at least every this many frames.
const CHAIN_MAX_SKIP: usize = 3;

fn height(b: &PixelBox) -> f64 {
    b.y2 - b.y1
}

fn distance(a: &PixelBox, b: &PixelBox) -> f64 {
    let (ca, cb) = (centre(a), centre(b));
    ((ca.0 - cb.0).powi(2) + (ca.1 - cb.1).powi(2)).sqrt()
}

/// A chain of free detections (frame, detection) from `start` (frame, box) to `end`, or `None`.
fn chain(start: (usize, PixelBox), end: (usize, PixelBox), boxes: &[Vec<PixelBox>], free: &dyn Fn(usize, usize) -> bool) -> Option<Vec<(usize, usize)>> {
    let mut head = start;
    let mut links = Vec::new();
    for (f, frame) in boxes.iter().enumerate().take(end.0).skip(start.0 + 1) {
        if f - head.0 > CHAIN_MAX_SKIP {
            return None;
        }
        let reach = |b: &PixelBox| CHAIN_STEP_HEIGHTS * height(b).max(height(&head.1)) * (f - head.0) as f64;
        let next = (0..frame.len()).filter(|&d| free(f, d) && distance(&frame[d], &head.1) <= reach(&frame[d])).min_by(|&x, &y| distance(&frame[x], &head.1).total_cmp(&distance(&frame[y], &head.1)));
        if let Some(d) = next {
            head = (f, frame[d]);
            links.push((f, d));
        }
    }
    let last_step_ok = end.0 - head.0 <= CHAIN_MAX_SKIP && distance(&end.1, &head.1) <= CHAIN_STEP_HEIGHTS * height(&end.1).max(height(&head.1)) * (end.0 - head.0) as f64;
    (last_step_ok && !links.is_empty()).then_some(links)
}

fn centre(b: &PixelBox) -> (f64, f64) {
    ((b.x1 + b.x2) / 2.0, (b.y1 + b.y2) / 2.0)
}

/// Relabels `tracks` so linked tracklets share the earlier one's id; returns the links made
/// (earlier id, later id).
pub fn link_tracklets(tracks: &mut Tracks, boxes: &[Vec<PixelBox>], cfg: &TrackSection) -> Vec<(usize, usize)> {
    if cfg.link_max_gap_frames == 0 {
        return Vec::new();
    }
    let ends: BTreeMap<usize, (usize, usize)> = tracks.by_track.iter().map(|(&id, d)| (id, (d[0].0, d.last().expect("non-empty").0))).collect();
    let bx = |f: usize, d: usize| boxes[f][d];
    // which track holds each detection; a track lying wholly inside a gap may be absorbed
    let owner: Vec<Vec<Option<usize>>> = boxes
        .iter()
        .zip(&tracks.frames)
        .map(|(frame, ids)| (0..frame.len()).map(|d| ids.iter().find(|(_, dd)| *dd == d).map(|(id, _)| *id)).collect())
        .collect();
    let mut candidates: Vec<(f64, usize, usize)> = Vec::new();
    let mut chains: BTreeMap<(usize, usize), Vec<(usize, usize)>> = BTreeMap::new();
    for (&a, da) in &tracks.by_track {
        let (_, a_last) = ends[&a];
        let tail = &da[da.len().saturating_sub(VELOCITY_FRAMES)..];
        let (f0, d0) = tail[0];
        let (f1, d1) = *tail.last().expect("non-empty");
        let (c0, c1) = (centre(&bx(f0, d0)), centre(&bx(f1, d1)));
        let span = (f1 - f0).max(1) as f64;
        let v = if f1 > f0 { ((c1.0 - c0.0) / span, (c1.1 - c0.1) / span) } else { (0.0, 0.0) };
        let ha = bx(f1, d1).y2 - bx(f1, d1).y1;
        for (&b, db) in &tracks.by_track {
            let (b_first, _) = ends[&b];
            if b == a || b_first <= a_last || b_first - a_last > cfg.link_max_gap_frames {
                continue;
            }
            let gap = (b_first - a_last) as f64;
            let first = bx(db[0].0, db[0].1);
            let hb = first.y2 - first.y1;
            if ha.max(hb) > MAX_HEIGHT_RATIO * ha.min(hb) {
                continue;
            }
            let cb = centre(&first);
            let miss = ((cb.0 - c1.0 - v.0 * gap).powi(2) + (cb.1 - c1.1 - v.1 * gap).powi(2)).sqrt();
            let allowed = ha.max(hb) * (BASE_HEIGHTS + PER_FRAME_HEIGHTS * gap);
            if miss <= allowed {
                candidates.push((miss / allowed, a, b));
            } else {
                let free = |f: usize, d: usize| owner[f][d].is_none_or(|id| ends[&id].0 > a_last && ends[&id].1 < b_first);
                if let Some(c) = chain((f1, bx(f1, d1)), (b_first, first), boxes, &free) {
                    candidates.push((1.0 + miss / allowed, a, b));
                    chains.insert((a, b), c);
                }
            }
        }
    }
    candidates.sort_by(|x, y| x.0.total_cmp(&y.0));
    let (mut has_next, mut has_prev) = (Vec::new(), Vec::new());
    let mut links = Vec::new();
    let mut absorbed: Vec<(usize, usize, usize)> = Vec::new();
    for (_, a, b) in candidates {
        if !has_next.contains(&a) && !has_prev.contains(&b) {
            has_next.push(a);
            has_prev.push(b);
            links.push((a, b));
            if let Some(c) = chains.get(&(a, b)) {
                absorbed.extend(c.iter().map(|&(f, d)| (f, d, a)));
            }
        }
    }
    // the chains' detections join the earlier track (a short track they belonged to ends)
    for &(f, d, a) in &absorbed {
        if let Some(old) = owner[f][d] {
            if let Some(dets) = tracks.by_track.get_mut(&old) {
                dets.retain(|&(ff, dd)| (ff, dd) != (f, d));
            }
            tracks.frames[f].retain(|&(_, dd)| dd != d);
        }
        tracks.by_track.entry(a).or_default().push((f, d));
        tracks.frames[f].push((a, d));
    }
    tracks.by_track.retain(|_, dets| !dets.is_empty());
    // follow chains to the first id of each
    let root = |mut id: usize| {
        while let Some(&(a, _)) = links.iter().find(|(_, b)| *b == id) {
            id = a;
        }
        id
    };
    let relabel: BTreeMap<usize, usize> = tracks.by_track.keys().map(|&id| (id, root(id))).collect();
    let mut by_track: BTreeMap<usize, Vec<(usize, usize)>> = BTreeMap::new();
    for (id, dets) in std::mem::take(&mut tracks.by_track) {
        by_track.entry(relabel[&id]).or_default().extend(dets);
    }
    for dets in by_track.values_mut() {
        dets.sort_unstable();
    }
    tracks.by_track = by_track;
    for frame in &mut tracks.frames {
        for (id, _) in frame.iter_mut() {
            *id = relabel[id];
        }
        frame.sort_unstable();
    }
    links
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bx(cx: f64, h: f64) -> PixelBox {
        PixelBox { x1: cx - h / 4.0, y1: 100.0, x2: cx + h / 4.0, y2: 100.0 + h }
    }

    /// Appends frame `f`'s boxes and (track id, box) pairs.
    fn record(tracks: &mut Tracks, boxes: &mut Vec<Vec<PixelBox>>, f: usize, frame: Vec<PixelBox>, ids: Vec<(usize, usize)>) {
        for &(id, d) in &ids {
            tracks.by_track.entry(id).or_default().push((f, d));
        }
        tracks.frames.push(ids);
        boxes.push(frame);
    }

    /// Two people: one walks right at 5 px/frame and vanishes for `gap` frames; the other
    /// stands still far away.
    fn scene(gap: usize, reappear_at: f64) -> (Tracks, Vec<Vec<PixelBox>>) {
        let mut boxes = Vec::new();
        let mut tracks = Tracks::default();
        for f in 0..(20 + gap + 20) {
            let mut frame = vec![bx(900.0, 200.0)];
            let mut ids = vec![(2, 0)];
            if f < 20 {
                frame.push(bx(100.0 + 5.0 * f as f64, 200.0));
                ids.push((1, 1));
            } else if f >= 20 + gap {
                frame.push(bx(reappear_at + 5.0 * (f - 20 - gap) as f64, 200.0));
                ids.push((3, 1));
            }
            record(&mut tracks, &mut boxes, f, frame, ids);
        }
        (tracks, boxes)
    }

    #[test]
    fn a_person_hidden_for_a_second_keeps_one_id_where_its_motion_leads() {
        let cfg = TrackSection::default();
        // last seen at x = 195 (frame 19); 30 hidden frames at 5 px/frame lead to ≈ 350
        let (mut tracks, boxes) = scene(30, 360.0);
        let links = link_tracklets(&mut tracks, &boxes, &cfg);
        assert_eq!(links, vec![(1, 3)]);
        assert_eq!(tracks.by_track.keys().copied().collect::<Vec<_>>(), vec![1, 2]);
        assert_eq!(tracks.by_track[&1].len(), 40);
    }

    #[test]
    fn a_new_person_far_from_where_the_lost_one_was_heading_gets_a_new_id() {
        let cfg = TrackSection::default();
        let (mut tracks, boxes) = scene(30, 800.0);
        assert!(link_tracklets(&mut tracks, &boxes, &cfg).is_empty());
        assert_eq!(tracks.by_track.len(), 3);
    }

    #[test]
    fn gaps_longer_than_the_limit_are_not_bridged() {
        let cfg = TrackSection { link_max_gap_frames: 20, ..TrackSection::default() };
        let (mut tracks, boxes) = scene(30, 350.0);
        assert!(link_tracklets(&mut tracks, &boxes, &cfg).is_empty());
    }

    /// A person tumbles between frames 20 and 30: free detections whose boxes change shape
    /// every frame (no IoU match), then a new track from frame 30 at a far lower place.
    fn tumble(step_px: f64) -> (Tracks, Vec<Vec<PixelBox>>) {
        let mut boxes = Vec::new();
        let mut tracks = Tracks::default();
        for f in 0..45usize {
            let (mut frame, mut ids) = (Vec::new(), Vec::new());
            if f < 20 {
                frame.push(bx(500.0, 200.0));
                ids.push((1, 0));
            } else if f < 30 {
                let k = (f - 19) as f64;
                let (w, h) = if f % 2 == 0 { (200.0, 80.0) } else { (70.0, 210.0) };
                let (cx, cy) = (500.0 + step_px * k, 200.0 + step_px * k);
                frame.push(PixelBox { x1: cx - w / 2.0, y1: cy - h / 2.0, x2: cx + w / 2.0, y2: cy + h / 2.0 });
            } else {
                // standing again where the tumble ended (centre 11 steps on), 200 px tall
                let (cx, cy) = (500.0 + step_px * 11.0, 200.0 + step_px * 10.0 + 30.0);
                frame.push(PixelBox { x1: cx - 50.0, y1: cy - 100.0, x2: cx + 50.0, y2: cy + 100.0 });
                ids.push((2, 0));
            }
            record(&mut tracks, &mut boxes, f, frame, ids);
        }
        (tracks, boxes)
    }

    #[test]
    fn a_tumble_bridged_by_free_detections_keeps_one_id_and_takes_them() {
        let (mut tracks, boxes) = tumble(30.0);
        let links = link_tracklets(&mut tracks, &boxes, &TrackSection::default());
        assert_eq!(links, vec![(1, 2)]);
        assert_eq!(tracks.by_track[&1].len(), 45, "the tumble's 10 detections join the track");
    }

    #[test]
    fn free_detections_that_jump_too_far_bridge_nothing() {
        let (mut tracks, boxes) = tumble(120.0);
        assert!(link_tracklets(&mut tracks, &boxes, &TrackSection::default()).is_empty());
    }
}
