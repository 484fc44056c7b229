//! The whole pipeline behind `mimic validate`: input → world motion → robot motion → verdict.

mod pipeline_error;
mod validate_run;

pub use pipeline_error::PipelineError;
pub(crate) use validate_run::{Person, Source, place_people, read_source, retarget_people, validate_people};
pub use validate_run::{InputKind, MIN_FRAMES, NoProgress, Placement, StageProgress, TrackRun, VIDEO_EXTENSIONS, ValidateRun, is_video_path, run};
