//! `mimic validate`'s pipeline: `run(input, &Config) -> ValidateRun`. Phases: read the input
//! (video → perceive + track; observation / 3DB file; mocap), place people in the world,
//! retarget each track to the robot, validate each robot motion in MuJoCo and rapier.
//! Nothing is written here (see `report::OutputFolder`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::PipelineError;
use crate::body::HumanMotion;
use crate::config::Config;
use crate::ground::GroundPlane;
use crate::io::{MotionInput, VideoInfo, read_input};
use crate::perceive::{Observations, assign_tracks, from_sam3d_sequence, is_observations_file};
use crate::project::ProjectPaths;
use crate::retarget::RetargetOutput;
use crate::validate::{TrackReport, Validator};

/// Fewest frames a clip may have: the jitter and jerk figures take third differences (4 frames).
pub const MIN_FRAMES: usize = 4;

/// File extensions read as video (through ffmpeg).
pub const VIDEO_EXTENSIONS: [&str; 7] = ["mp4", "m4v", "mov", "mkv", "webm", "avi", "mpg"];

/// Whether `path` names a video by its extension.
pub fn is_video_path(path: &Path) -> bool {
    path.extension().and_then(|e| e.to_str()).map(|e| VIDEO_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str())).unwrap_or(false)
}

/// What the input was.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InputKind {
    Video,
    Observations,
    Sam3dSequence,
    Mocap,
}

/// Hears about each stage's progress (the CLI draws bars; tests ignore it).
pub trait StageProgress {
    /// A stage begins; `total` units of work (frames, tracks), 0 when unknown.
    fn start(&mut self, stage: &str, total: usize);
    fn advance(&mut self, done: usize, total: usize);
    fn finish(&mut self, stage: &str);
}

/// Progress that goes nowhere.
pub struct NoProgress;

impl StageProgress for NoProgress {
    fn start(&mut self, _: &str, _: usize) {}
    fn advance(&mut self, _: usize, _: usize) {}
    fn finish(&mut self, _: &str) {}
}

/// One person, from the human motion to its verdict.
pub struct TrackRun {
    pub id: usize,
    /// The input frame of the motion's first frame (0 for mocap).
    pub first_frame: usize,
    /// World frame, Z up, as retargeted.
    pub human: HumanMotion,
    /// The world stage's per-frame contact probabilities (left, right); `None` for mocap.
    pub contact_probability: Option<Vec<[f64; 2]>>,
    /// The world stage's placement (video and observation inputs).
    pub placement: Option<Placement>,
    pub retarget: RetargetOutput,
    pub report: TrackReport,
}

/// How the world stage placed a person (world.json's fields).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Placement {
    pub depth_shift: f64,
    pub interpolated_frames: usize,
    pub dropped_frames: usize,
    pub root_offset_max_m: f64,
    /// The noise the smoother read on the person's bone directions and the latent weight it set
    /// (`WorldPerson`; null where smoothing is off).
    pub smoothing_noise: Option<f64>,
    pub smoothing_latent_weight: Option<f64>,
    /// The person's mean balance axis from the ground's normal (degrees; `WorldPerson`).
    pub mean_lean_deg: f64,
}

impl Placement {
    /// How the world stage placed `person` (report.json's `placement`, world.json's people).
    pub fn of(person: &crate::ground::WorldPerson) -> Self {
        Self {
            depth_shift: person.depth_shift,
            interpolated_frames: person.interpolated_frames,
            dropped_frames: person.dropped_frames,
            root_offset_max_m: person.root_offset_max_m,
            smoothing_noise: person.smoothing_noise,
            smoothing_latent_weight: person.smoothing_latent_weight,
            mean_lean_deg: person.mean_lean_deg,
        }
    }
}

/// Everything `mimic validate` learned about one input.
pub struct ValidateRun {
    pub input: PathBuf,
    pub kind: InputKind,
    pub fps: f64,
    pub frames: usize,
    pub video: Option<VideoInfo>,
    /// The tracked observations (video and observation inputs), for the preview's skeletons.
    pub observations: Option<Observations>,
    pub ground: Option<GroundPlane>,
    /// The video camera in the world (OpenCV axes: z forward), where people were placed.
    pub world_from_camera: Option<nalgebra::Isometry3<f64>>,
    pub tracks: Vec<TrackRun>,
    /// Wall time per stage, in order (s).
    pub stages_s: Vec<(String, f64)>,
    pub engines: crate::validate::EngineInfo,
    /// Kept open for the preview's renders and the versions in the report.
    pub validator: Validator,
}

/// Runs every stage on `input`.
pub fn run(input: &Path, config: &Config, paths: &ProjectPaths, progress: &mut dyn StageProgress) -> Result<ValidateRun, PipelineError> {
    if !input.exists() {
        return Err(PipelineError::Missing { path: input.to_path_buf() });
    }
    let mut stages = Vec::new();
    let source = read_source(input, config, paths, progress, &mut stages)?;
    let (people, ground, world_from_camera) = place_people(input, &source, config, progress, &mut stages)?;
    let t = Instant::now();
    progress.start("load", 0);
    let validator = Validator::open(paths, config).map_err(|e| PipelineError::Validate { path: input.to_path_buf(), track: 0, source: e })?;
    progress.finish("load");
    stages.push(("load_engines".to_string(), t.elapsed().as_secs_f64()));
    let retargeted = retarget_people(input, people, &validator, config, progress, &mut stages)?;
    let tracks = validate_people(input, retargeted, &validator, config, progress, &mut stages)?;
    let engines = validator.engine_info(&config.validate, tracks.first().map(|t| t.report.physics_dt_s).unwrap_or(0.0));
    let (fps, frames) = match &source {
        Source::Observed { obs, .. } => (obs.fps, obs.frames.len()),
        Source::Mocap(h) => (h.fps, h.n_frames),
    };
    let (kind, video, observations) = match source {
        Source::Observed { obs, video, kind } => (kind, video, Some(obs)),
        Source::Mocap(_) => (InputKind::Mocap, None, None),
    };
    Ok(ValidateRun { input: input.to_path_buf(), kind, fps, frames, video, observations, ground, world_from_camera, tracks, stages_s: stages, engines, validator })
}

/// What the input gave: camera-frame observations with track ids (placed in the world later),
/// or world motion. One value per run, so its variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
pub(crate) enum Source {
    Observed { obs: Observations, video: Option<VideoInfo>, kind: InputKind },
    Mocap(Box<HumanMotion>),
}

/// Phase 1: the input read; a video goes through the pose backend, and observations without
/// track ids (every video, some files) through the tracker.
pub(crate) fn read_source(input: &Path, config: &Config, paths: &ProjectPaths, progress: &mut dyn StageProgress, stages: &mut Vec<(String, f64)>) -> Result<Source, PipelineError> {
    let t = Instant::now();
    if is_video_path(input) {
        progress.start("perceive", 0);
        let perceived = crate::perceive::run(input, &config.perceive, paths, &mut |done, total| progress.advance(done, total))?;
        progress.finish("perceive");
        stages.push(("perceive".to_string(), t.elapsed().as_secs_f64()));
        return tracked(input, perceived.observations, Some(perceived.info), InputKind::Video, config, stages);
    }
    progress.start("read", 0);
    let read = if is_observations_file(input) {
        Ok((Observations::read(input)?, InputKind::Observations))
    } else {
        match read_input(&[input.to_path_buf()], &config.input)? {
            MotionInput::Mocap(h) => Err(Box::new(h)),
            MotionInput::Sam3d(seq) => Ok((from_sam3d_sequence(&seq), InputKind::Sam3dSequence)),
        }
    };
    progress.finish("read");
    stages.push(("read".to_string(), t.elapsed().as_secs_f64()));
    match read {
        Ok((obs, kind)) => tracked(input, obs, None, kind, config, stages),
        Err(human) => Ok(Source::Mocap(human)),
    }
}

/// Observations with people, given track ids where they have none.
fn tracked(input: &Path, mut obs: Observations, video: Option<VideoInfo>, kind: InputKind, config: &Config, stages: &mut Vec<(String, f64)>) -> Result<Source, PipelineError> {
    if obs.people_count() == 0 {
        let backend = if kind == InputKind::Video { config.perceive.backend.clone() } else { obs.backend.clone() };
        return Err(PipelineError::NoPerson { path: input.to_path_buf(), frames: obs.frames.len(), backend });
    }
    if obs.frames.iter().flat_map(|f| &f.people).all(|p| p.track_id.is_none()) {
        let t = Instant::now();
        assign_tracks(&mut obs, &config.track);
        stages.push(("track".to_string(), t.elapsed().as_secs_f64()));
    }
    Ok(Source::Observed { obs, video, kind })
}

/// One person on its way to the robot: its world motion and, from video, contacts and placement.
pub(crate) struct Person {
    pub id: usize,
    pub first_frame: usize,
    pub human: HumanMotion,
    pub contact: Option<Vec<[f64; 2]>>,
    pub placement: Option<Placement>,
}

/// The people in the world, the ground and the video camera (for observations).
pub(crate) type Placed = (Vec<Person>, Option<GroundPlane>, Option<nalgebra::Isometry3<f64>>);

/// Phase 2: observations → one world motion per track on a shared ground (mocap is already there).
pub(crate) fn place_people(input: &Path, source: &Source, config: &Config, progress: &mut dyn StageProgress, stages: &mut Vec<(String, f64)>) -> Result<Placed, PipelineError> {
    let (people, ground, camera) = match source {
        Source::Mocap(h) => (vec![Person { id: 0, first_frame: 0, human: (**h).clone(), contact: None, placement: None }], None, None),
        Source::Observed { obs, .. } => {
            let t = Instant::now();
            progress.start("world", 0);
            let world = crate::ground::run(obs, &config.ground, &config.smooth, &input.display().to_string())?;
            progress.finish("world");
            stages.push(("world".to_string(), t.elapsed().as_secs_f64()));
            let people = world
                .people
                .into_iter()
                .map(|p| Person {
                    id: p.track_id,
                    first_frame: p.first_frame,
                    placement: Some(Placement::of(&p)),
                    contact: Some(p.contact),
                    human: p.motion,
                })
                .collect();
            (people, Some(world.plane), Some(world.world_from_camera))
        }
    };
    for p in &people {
        if p.human.n_frames < MIN_FRAMES {
            return Err(PipelineError::TooShort { path: input.to_path_buf(), frames: p.human.n_frames, min: MIN_FRAMES });
        }
    }
    Ok((people, ground, camera))
}

/// Phase 3: every person retargeted to the robot.
pub(crate) fn retarget_people(input: &Path, people: Vec<Person>, v: &Validator, config: &Config, progress: &mut dyn StageProgress, stages: &mut Vec<(String, f64)>) -> Result<Vec<(Person, RetargetOutput)>, PipelineError> {
    let t = Instant::now();
    progress.start("retarget", people.len());
    let mut out = Vec::new();
    let total = people.len();
    for (i, p) in people.into_iter().enumerate() {
        let r = crate::retarget::run_with_contacts(&p.human, p.contact.as_deref(), &v.robot, &v.model, &config.retarget)
            .map_err(|e| PipelineError::Retarget { path: input.to_path_buf(), track: p.id, source: e })?;
        out.push((p, r));
        progress.advance(i + 1, total);
    }
    progress.finish("retarget");
    stages.push(("retarget".to_string(), t.elapsed().as_secs_f64()));
    Ok(out)
}

/// Phase 4: every robot motion validated.
pub(crate) fn validate_people(input: &Path, people: Vec<(Person, RetargetOutput)>, v: &Validator, config: &Config, progress: &mut dyn StageProgress, stages: &mut Vec<(String, f64)>) -> Result<Vec<TrackRun>, PipelineError> {
    let t = Instant::now();
    progress.start("validate", people.len());
    let total = people.len();
    let mut out = Vec::new();
    for (i, (p, r)) in people.into_iter().enumerate() {
        let report = v.run(&r.motion, &config.validate, p.id).map_err(|e| PipelineError::Validate { path: input.to_path_buf(), track: p.id, source: e })?;
        out.push(TrackRun { id: p.id, first_frame: p.first_frame, human: p.human, contact_probability: p.contact, placement: p.placement, retarget: r, report });
        progress.advance(i + 1, total);
    }
    progress.finish("validate");
    stages.push(("validate".to_string(), t.elapsed().as_secs_f64()));
    Ok(out)
}
