//! What tracking found, for people and for tests: per track its frames, span and coverage.

use serde::Serialize;

use super::Tracks;

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TrackSpan {
    pub id: usize,
    /// Frames the track holds a detection in.
    pub frames: usize,
    pub first_frame: usize,
    pub last_frame: usize,
    /// `frames` / the video's frame count.
    pub coverage: f64,
    /// Frames inside [first, last] without a detection (occlusions, misses).
    pub gap_frames: usize,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TrackSummary {
    pub video_frames: usize,
    /// Frames with at least one tracked person.
    pub frames_covered: usize,
    /// Longest first.
    pub tracks: Vec<TrackSpan>,
}

impl TrackSummary {
    pub fn of(tracks: &Tracks, video_frames: usize) -> Self {
        let mut spans: Vec<TrackSpan> = tracks
            .by_track
            .iter()
            .map(|(&id, dets)| {
                let (first, last) = (dets.first().map(|d| d.0).unwrap_or(0), dets.last().map(|d| d.0).unwrap_or(0));
                TrackSpan { id, frames: dets.len(), first_frame: first, last_frame: last, coverage: dets.len() as f64 / video_frames.max(1) as f64, gap_frames: last + 1 - first - dets.len() }
            })
            .collect();
        spans.sort_by(|a, b| b.frames.cmp(&a.frames).then(a.id.cmp(&b.id)));
        Self { video_frames, frames_covered: tracks.frames.iter().filter(|f| !f.is_empty()).count(), tracks: spans }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_count_frames_gaps_and_coverage() {
        let mut tracks = Tracks::default();
        tracks.by_track.insert(1, vec![(0, 0), (1, 0), (4, 0)]);
        tracks.by_track.insert(2, vec![(2, 1), (3, 1), (4, 1), (5, 0)]);
        tracks.frames = vec![vec![(1, 0)], vec![(1, 0)], vec![(2, 1)], vec![(2, 1)], vec![(1, 0), (2, 1)], vec![(2, 0)], vec![], vec![]];
        let s = TrackSummary::of(&tracks, 8);
        assert_eq!(s.frames_covered, 6);
        assert_eq!(s.tracks[0], TrackSpan { id: 2, frames: 4, first_frame: 2, last_frame: 5, coverage: 0.5, gap_frames: 0 });
        assert_eq!(s.tracks[1], TrackSpan { id: 1, frames: 3, first_frame: 0, last_frame: 4, coverage: 3.0 / 8.0, gap_frames: 2 });
    }
}
