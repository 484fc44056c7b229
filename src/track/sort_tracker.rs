//! SORT tracking (Bewley et al. 2016): per frame, predict every track's box (`KalmanBox`),
//! assign detections to tracks by the Hungarian method on IoU (pathfinding's Kuhn–Munkres, the
//! total IoU maximised), drop pairs under `iou_threshold`, update the matched tracks, start a
//! track at every unmatched detection, and end tracks unmatched for more than `max_age` frames.
//! A track is reported once it has had `min_hits` consecutive matches, and from then on in
//! every frame it is matched (SORT waits for `min_hits` again after every miss, which cut two
//! frames out of every occlusion); in a clip's first `min_hits` frames every match is reported.

use std::collections::BTreeMap;

use pathfinding::prelude::{Matrix, kuhn_munkres};
use serde::Serialize;

use super::kalman_box::{KalmanBox, PixelBox};
use crate::config::TrackSection;

/// IoU is scaled to integers for the assignment (Kuhn–Munkres needs an ordered sum).
const IOU_SCALE: f64 = 1e6;

struct Track {
    id: usize,
    filter: KalmanBox,
    since_update: usize,
    hit_streak: usize,
    /// Reached `min_hits` consecutive matches once.
    confirmed: bool,
}

/// The tracker's state between frames.
pub struct SortTracker {
    cfg: TrackSection,
    tracks: Vec<Track>,
    next_id: usize,
    frames_seen: usize,
}

/// The track ids per frame and each track's detections.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct Tracks {
    /// Per frame: (track id, detection index) of every reported track.
    pub frames: Vec<Vec<(usize, usize)>>,
    /// Per track id: (frame, detection index), in frame order.
    pub by_track: BTreeMap<usize, Vec<(usize, usize)>>,
}

/// Matches of detections to predicted boxes: (detection, prediction) pairs with IoU at least
/// `threshold`, maximising the total IoU.
pub fn associate(detections: &[PixelBox], predicted: &[PixelBox], threshold: f64) -> Vec<(usize, usize)> {
    if detections.is_empty() || predicted.is_empty() {
        return Vec::new();
    }
    // Kuhn–Munkres wants rows ≤ columns: the shorter side as rows
    let transposed = detections.len() > predicted.len();
    let (rows, cols) = if transposed { (predicted, detections) } else { (detections, predicted) };
    let weights = Matrix::from_fn(rows.len(), cols.len(), |(r, c)| (rows[r].iou(&cols[c]) * IOU_SCALE).round() as i64);
    let (_, assignment) = kuhn_munkres(&weights);
    assignment
        .iter()
        .enumerate()
        .map(|(r, &c)| if transposed { (c, r) } else { (r, c) })
        .filter(|&(d, p)| detections[d].iou(&predicted[p]) >= threshold)
        .collect()
}

impl SortTracker {
    pub fn new(cfg: &TrackSection) -> Self {
        Self { cfg: cfg.clone(), tracks: Vec::new(), next_id: 1, frames_seen: 0 }
    }

    /// One frame: returns (track id, detection index) for every reported track.
    pub fn step(&mut self, detections: &[PixelBox]) -> Vec<(usize, usize)> {
        self.frames_seen += 1;
        let predicted: Vec<PixelBox> = self.tracks.iter_mut().map(|t| t.filter.predict()).collect();
        let matches = associate(detections, &predicted, self.cfg.iou_threshold);
        let mut matched_track = vec![None; self.tracks.len()];
        let mut detection_used = vec![false; detections.len()];
        for &(d, t) in &matches {
            matched_track[t] = Some(d);
            detection_used[d] = true;
        }
        for (t, m) in self.tracks.iter_mut().zip(&matched_track) {
            match m {
                Some(d) => {
                    t.filter.update(&detections[*d]);
                    t.since_update = 0;
                    t.hit_streak += 1;
                }
                None => {
                    t.since_update += 1;
                    t.hit_streak = 0;
                }
            }
        }
        // births, then deaths
        let mut detection_of: Vec<Option<usize>> = matched_track;
        for (d, used) in detection_used.iter().enumerate() {
            if !used {
                self.tracks.push(Track { id: self.next_id, filter: KalmanBox::new(&detections[d]), since_update: 0, hit_streak: 1, confirmed: false });
                detection_of.push(Some(d));
                self.next_id += 1;
            }
        }
        let max_age = self.cfg.max_age;
        let mut out = Vec::new();
        let mut kept = Vec::with_capacity(self.tracks.len());
        for (mut t, d) in std::mem::take(&mut self.tracks).into_iter().zip(detection_of) {
            t.confirmed |= t.hit_streak >= self.cfg.min_hits;
            if let Some(d) = d
                && (t.confirmed || self.frames_seen <= self.cfg.min_hits)
            {
                out.push((t.id, d));
            }
            if t.since_update <= max_age {
                kept.push(t);
            }
        }
        self.tracks = kept;
        out.sort_unstable();
        out
    }
}

/// The tracking stage: every frame's detections → tracks.
pub fn run(frames: &[Vec<PixelBox>], cfg: &TrackSection) -> Tracks {
    let mut tracker = SortTracker::new(cfg);
    let mut tracks = Tracks::default();
    for (f, detections) in frames.iter().enumerate() {
        let assigned = tracker.step(detections);
        for &(id, d) in &assigned {
            tracks.by_track.entry(id).or_default().push((f, d));
        }
        tracks.frames.push(assigned);
    }
    tracks
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bx(x: f64, y: f64, w: f64, h: f64) -> PixelBox {
        PixelBox { x1: x, y1: y, x2: x + w, y2: y + h }
    }

    #[test]
    fn assignment_on_hand_made_boxes_maximises_total_iou() {
        // detection 0 overlaps both predictions, detection 1 only the first: the best total
        // gives detection 1 to prediction 0 and detection 0 to prediction 1
        let predicted = [bx(0.0, 0.0, 10.0, 10.0), bx(6.0, 0.0, 10.0, 10.0)];
        let detections = [bx(4.0, 0.0, 10.0, 10.0), bx(-1.0, 0.0, 10.0, 10.0)];
        let mut m = associate(&detections, &predicted, 0.3);
        m.sort_unstable();
        assert_eq!(m, vec![(0, 1), (1, 0)]);
    }

    #[test]
    fn pairs_under_the_threshold_and_extra_detections_stay_unmatched() {
        let predicted = [bx(0.0, 0.0, 10.0, 10.0)];
        let detections = [bx(8.0, 0.0, 10.0, 10.0), bx(100.0, 100.0, 10.0, 10.0), bx(1.0, 0.0, 10.0, 10.0)];
        assert_eq!(associate(&detections, &predicted, 0.3), vec![(2, 0)]);
        assert!(associate(&detections[..2], &predicted, 0.3).is_empty());
        assert!(associate(&[], &predicted, 0.3).is_empty());
    }

    #[test]
    fn a_track_is_reported_after_min_hits_and_ends_after_max_age() {
        let cfg = TrackSection { min_hits: 3, max_age: 2, iou_threshold: 0.3, ..TrackSection::default() };
        let mut t = SortTracker::new(&cfg);
        let b = bx(0.0, 0.0, 10.0, 20.0);
        // the first min_hits frames report at once
        for _ in 0..3 {
            assert_eq!(t.step(&[b]), vec![(1, 0)]);
        }
        // missed for 2 frames: kept, not reported; matched again, reported at once (confirmed)
        assert!(t.step(&[]).is_empty());
        assert!(t.step(&[]).is_empty());
        assert_eq!(t.step(&[b]), vec![(1, 0)]);
        // missed for 3 frames (> max_age): the track ends and a new one starts
        for _ in 0..3 {
            t.step(&[]);
        }
        assert!(t.step(&[b]).is_empty(), "a new track waits for min_hits");
        t.step(&[b]);
        assert_eq!(t.step(&[b]), vec![(2, 0)]);
    }

    #[test]
    fn boxes_that_cross_occlude_and_leave_keep_their_ids() {
        // A walks right, B left; they cross at frame 30, B hidden behind A over frames 27..=33;
        // C appears at frame 40 and stands; A leaves the picture after frame 54
        let a = |t: usize| bx(10.0 + 6.0 * t as f64, 50.0, 40.0, 100.0);
        let b = |t: usize| bx(370.0 - 6.0 * t as f64, 60.0, 40.0, 100.0);
        let c = bx(200.0, 300.0, 30.0, 80.0);
        let frames: Vec<Vec<PixelBox>> = (0..70)
            .map(|t| {
                let mut d = Vec::new();
                if t < 55 {
                    d.push(a(t));
                }
                if !(27..=33).contains(&t) {
                    d.push(b(t));
                }
                if t >= 40 {
                    d.push(c);
                }
                d
            })
            .collect();
        let tracks = run(&frames, &TrackSection::default());
        // ids in order of appearance: A 1, B 2, C 3, and no other track ever
        assert_eq!(tracks.by_track.keys().copied().collect::<Vec<_>>(), vec![1, 2, 3]);
        let id_of = |t: usize, target: &PixelBox| tracks.frames[t].iter().find(|(_, d)| frames[t][*d] == *target).map(|(id, _)| *id);
        for t in 0..70 {
            if t < 55 {
                assert_eq!(id_of(t, &a(t)), Some(1), "A at frame {t}");
            }
            if !(27..=33).contains(&t) {
                assert_eq!(id_of(t, &b(t)), Some(2), "B at frame {t}");
            }
            if t >= 42 {
                assert_eq!(id_of(t, &c), Some(3), "C at frame {t}");
            }
        }
    }
}
