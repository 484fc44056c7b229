//! `Config`: every tunable of mimic, one section per pipeline stage. Defaults are documented on
//! each field (unit, default, reason). Load order: defaults, then a TOML file, then `--set k=v`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("config file {path} could not be read: {reason}")]
    Unreadable { path: PathBuf, reason: String },
    #[error("config file {path} is invalid: {reason}")]
    Invalid { path: PathBuf, reason: String },
    #[error("override `{given}` is not of the form key=value (e.g. robot.name=unitree_g1)")]
    OverrideSyntax { given: String },
    #[error("unknown config key `{key}`; valid keys here: {valid}")]
    UnknownKey { key: String, valid: String },
    #[error("override `{key}={value}` does not fit: {reason}")]
    OverrideValue { key: String, value: String, reason: String },
}

/// Every tunable of mimic.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub robot: RobotSection,
    pub input: InputSection,
    pub validate: ValidateSection,
    pub retarget: RetargetSection,
    pub track: TrackSection,
    pub perceive: PerceiveSection,
    pub ground: GroundSection,
    pub smooth: SmoothSection,
    pub recon: ReconSection,
}

/// The reconstruction benchmark's virtual camera and degradation (`mimic bench recon`;
/// defaults follow the error profile of real 3DB output, FACTS §7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReconSection {
    /// Camera distance from the mean pelvis, across the travel (m; default 4) and height (m; 1.4).
    pub camera_distance_m: f64,
    pub camera_height_m: f64,
    /// Slow displacement of each bone's end across the ray, turning the bone (m per bone; trunk
    /// 0.010, legs 0.012, arms 0.022), its time scale (s; 0.4) and its factor along depth (2).
    /// Errors add up down the chain: these per-bone sizes give FACTS §7's per-joint slow RMS
    /// (trunk 30, legs 36, arms 51–58 mm), as `mimic bench recon`'s profile line shows.
    pub trunk_bias_m: f64,
    pub leg_bias_m: f64,
    pub arm_bias_m: f64,
    pub bias_time_s: f64,
    pub depth_factor: f64,
    /// Fast displacement per bone (m; trunk 0.005, legs 0.0075, arms 0.013) and its time scale
    /// (s; 0.07): FACTS §7's white RMS (measured at 10 fps) and a raw jitter 5–10× the truth's at
    /// 30 fps (3DB on every frame of a video is not white from frame to frame).
    pub trunk_jitter_m: f64,
    pub leg_jitter_m: f64,
    pub arm_jitter_m: f64,
    pub fast_time_s: f64,
    /// Root depth: slow drift (fraction of distance; 0.02 over 1 s) plus a fast part (0.008, FACTS
    /// §7's white at 10 fps, over `fast_time_s`).
    pub depth_drift_sigma: f64,
    pub depth_drift_time_s: f64,
    pub depth_white_sigma: f64,
    /// Shared bone-scale wobble (fraction; 0.015 over 0.5 s: two thirds of 3DB's 1.6–3 % CV) and
    /// each left/right pair of bones' own (fraction; 0.01, the same time scale).
    pub scale_sigma: f64,
    pub scale_time_s: f64,
    pub bone_length_sigma: f64,
    /// Shank length lost (fraction; 0.13: 3DB's shanks came out 13 % short).
    pub shank_shortening: f64,
    /// Frames with one elbow or wrist 150–250 mm off (fraction; 0.02).
    pub outlier_rate: f64,
}

impl Default for ReconSection {
    fn default() -> Self {
        Self {
            camera_distance_m: 4.0,
            camera_height_m: 1.4,
            trunk_bias_m: 0.010,
            leg_bias_m: 0.012,
            arm_bias_m: 0.022,
            bias_time_s: 0.4,
            depth_factor: 2.0,
            trunk_jitter_m: 0.005,
            leg_jitter_m: 0.0075,
            arm_jitter_m: 0.013,
            fast_time_s: 0.07,
            depth_drift_sigma: 0.02,
            depth_drift_time_s: 1.0,
            depth_white_sigma: 0.008,
            scale_sigma: 0.015,
            scale_time_s: 0.5,
            bone_length_sigma: 0.01,
            shank_shortening: 0.13,
            outlier_rate: 0.02,
        }
    }
}

/// World-coordinate motion from camera-frame observations: the ground plane, the people on
/// it, the contact-aware root optimisation (docs/config.md, docs/world_motion.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroundSection {
    /// Tracks shorter than this are not turned into motions (frames; default 15 = 0.5 s at
    /// 30 fps: shorter tracks are flickers or people passing the frame's edge).
    pub min_track_frames: usize,
    /// Gaps in a track up to this long are filled by linear interpolation; a longer gap splits
    /// it and the longest part is kept (frames; default 10).
    pub max_gap_frames: usize,
    /// Plane fit: the Cauchy scale of foot-point residuals (m; default 0.05: stance-foot noise
    /// is ~2 cm, swing feet are 5–30 cm up) and the body-axis prior's spread (m; default 0.05).
    pub robust_scale_m: f64,
    pub up_prior_m: f64,
    /// A person may be moved along its viewing ray by at most this fraction of its distance to
    /// stand on the shared ground (default 0.4: the default focal length puts people ~35 % too
    /// far, FACTS §7).
    pub max_depth_shift: f64,
    /// Soft contact: σ_h (m; default 0.05) and the softmax sharpness k (default 10).
    pub contact_sigma_m: f64,
    pub contact_softmax_k: f64,
    /// mimic's extension of the soft contact: w also falls with the foot's horizontal speed,
    /// σ_v (m/s; default 1.0: a swing toe passes within σ_h of the ground at 3–4 m/s, a stance
    /// foot seen from video moves ~0.3 m/s; 0 = height only, the paper's form).
    pub contact_speed_sigma_m_per_s: f64,
    /// Root optimisation weights (per frame, positions in m): slide (default 100), contact
    /// (default 100), penetration (default 1000), root acceleration (default 100: at 10 the
    /// contact terms put back frame-to-frame jitter the smoother had removed), the camera
    /// prior across the viewing ray (default 1) and along it (default 0.25: depth errs twice as
    /// much, so a quarter of the inverse variance), its floor under full contact (default 0.5:
    /// the camera still sees the root while a foot is down; at 0.05 the smoothing pulled a
    /// clean mocap root 48 mm off on average in `mimic bench recon`, at 0.5 33 mm).
    pub slide_weight: f64,
    /// The slide term trusts a contact's interior only: each step's weight is the least contact
    /// over this many frames beyond it on each side (frames; default 1: a sprint's touchdown
    /// and toe-off, blurred into its stance, dragged the root back and shortened the path 12 %;
    /// 0 = min(p_t, p_t+1), the paper's).
    pub slide_erode_frames: usize,
    pub contact_weight: f64,
    pub penetration_weight: f64,
    pub smooth_weight: f64,
    pub aux_across_view_weight: f64,
    pub aux_along_view_weight: f64,
    pub aux_floor: f64,
    /// Outer iterations (contacts and penetrating points re-found; default 3).
    pub iterations: usize,
    /// Ablation switches (default true): lock bone lengths per track; smooth each track in the
    /// rig's pose space (`[smooth]`); run the root optimisation.
    pub lock_bones: bool,
    pub smooth: bool,
    pub optimise_root: bool,
    /// Contact foot locking after the root optimisation (default true): a heel or toe in
    /// contact holds one point, the foot moved rigidly and the leg re-solved by two-bone IK.
    /// Contact is the cheapest contact/free segmentation of the likelihood w (the soft contact
    /// before its softmax, σ_h and σ_v as above; w, not p, so both feet of a double stance
    /// lock): free costs −ln `foot_lock_threshold` per frame (default 0.5: contact wherever
    /// w is likelier than not), each change `foot_lock_switch_cost` nats (default 4: a contact
    /// or a swing must be seen over a few frames). The root optimisation moves only the root,
    /// so per-joint noise and smoothing's blur of the foot's stops otherwise stay as sliding
    /// (docs/world_motion.md).
    pub foot_lock: bool,
    /// σ_h of the lock's contact likelihood (m; default 0.10: the estimate's stance heels and
    /// toes sit 0–14 cm up, each joint with its own bias; docs/world_motion.md step 7).
    pub foot_lock_sigma_m: f64,
    pub foot_lock_threshold: f64,
    pub foot_lock_switch_cost: f64,
    /// Between contacts a heel or toe follows its seen path shifted by the holds' offsets, each
    /// faded over this time (s; default 0.25: a walk's swing) instead of snapping back.
    pub foot_lock_spread_s: f64,
    /// A contact whose point goes from one place to another at least this far away within
    /// `foot_lock_step_s` is two contacts with a step between them (m; default 0.10: a stance
    /// point seen from video wanders ±8 cm, slowly; a shuffle step or a pivot moves its heel or
    /// toe 15–30 cm in a few frames while barely lifting it). 0 = never split.
    pub foot_lock_step_m: f64,
    /// The longest a step may take to count as one (s; default 0.5: a quick re-placement of the
    /// foot; a slower move is the estimate drifting).
    pub foot_lock_step_s: f64,
    /// A flat contact (heel and toe down) whose seen heel → toe heading turns by at least this
    /// over the contact turns with it, about its least-moving point, instead of holding one pose
    /// (rad; default 0.5 ≈ 30°: a stance's heading wanders a few degrees; a spin on one foot
    /// turns it by hundreds). 0 = always hold.
    pub foot_lock_turn_rad: f64,
}

/// The sliding-window smoother (src/smooth/, docs/world_motion.md): weights of its energy,
/// Charbonnier scales, windows. Residuals are in SI units (m/s, m/s², rad/s, rad/s²).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SmoothSection {
    /// Frames per window (default 60 = 2 s at 30 fps: longer than a gait cycle) and how many
    /// frames consecutive windows share (default 10), stitched by `bound_weight`.
    pub window_frames: usize,
    pub overlap_frames: usize,
    /// Gauss–Newton iterations per window (default 4; each reweights the Charbonnier terms).
    pub iterations: usize,
    /// λ_lat per rad² of a bone's turn from its per-frame estimate (default 10) at the reference
    /// noise, and λ_root per m² of the root's move (default 50): how far smoothing may move the
    /// estimate.
    pub latent_weight: f64,
    pub root_latent_weight: f64,
    /// The input's own noise sets λ_lat: λ_lat·(ref/σ̂)², σ̂ the median over bones and frames of
    /// the bone directions' fourth difference |Δ⁴d|, clamped to [λ_lat/100, 100·λ_lat]
    /// (default ref 0.10: `mimic bench recon`'s 3DB-like input measures 0.096–0.125, mediapipe on
    /// the shared videos 0.20–0.76); 0 = λ_lat as set.
    pub latent_noise_ref: f64,
    /// λ_bound (default 100): overlap frames stay at the previous window's answer.
    pub bound_weight: f64,
    /// λ of the Charbonnier terms on the root's velocity (default 0) and acceleration (default
    /// 0.05), and on each bone's angular velocity (default 0) and angular acceleration (default
    /// 0.01) × the joint's stiffness (trunk 1 … wrists 0.15). Chosen on `mimic bench recon`'s
    /// mean over the 15 shared mocap clips (docs/world_motion.md gives the sweep).
    pub velocity_weight: f64,
    pub acceleration_weight: f64,
    pub angular_velocity_weight: f64,
    pub angular_acceleration_weight: f64,
    /// ρ(x) = sqrt(β|x|² + s²): β (default 1) and each term's scale s, below which ρ is
    /// quadratic and above which it grows linearly (defaults: 1 m/s, 10 m/s², 3 rad/s,
    /// 30 rad/s²: about what a person's joints reach, so real motion is not flattened).
    pub charbonnier_beta: f64,
    pub velocity_scale_m_per_s: f64,
    pub acceleration_scale_m_per_s2: f64,
    pub angular_velocity_scale_rad_s: f64,
    pub angular_acceleration_scale_rad_s2: f64,
}

impl Default for SmoothSection {
    fn default() -> Self {
        Self {
            window_frames: 60,
            overlap_frames: 10,
            iterations: 4,
            latent_weight: 10.0,
            root_latent_weight: 50.0,
            latent_noise_ref: 0.10,
            bound_weight: 100.0,
            velocity_weight: 0.0,
            acceleration_weight: 0.05,
            angular_velocity_weight: 0.0,
            angular_acceleration_weight: 0.01,
            charbonnier_beta: 1.0,
            velocity_scale_m_per_s: 1.0,
            acceleration_scale_m_per_s2: 10.0,
            angular_velocity_scale_rad_s: 3.0,
            angular_acceleration_scale_rad_s2: 30.0,
        }
    }
}

impl Default for GroundSection {
    fn default() -> Self {
        Self {
            min_track_frames: 15,
            max_gap_frames: 10,
            robust_scale_m: 0.05,
            up_prior_m: 0.05,
            max_depth_shift: 0.4,
            contact_sigma_m: 0.05,
            contact_softmax_k: 10.0,
            contact_speed_sigma_m_per_s: 1.0,
            slide_weight: 100.0,
            slide_erode_frames: 1,
            contact_weight: 100.0,
            penetration_weight: 1000.0,
            smooth_weight: 100.0,
            aux_across_view_weight: 1.0,
            aux_along_view_weight: 0.25,
            aux_floor: 0.5,
            iterations: 3,
            lock_bones: true,
            smooth: true,
            optimise_root: true,
            foot_lock: true,
            foot_lock_sigma_m: 0.1,
            foot_lock_threshold: 0.5,
            foot_lock_switch_cost: 4.0,
            foot_lock_spread_s: 0.25,
            foot_lock_step_m: 0.1,
            foot_lock_step_s: 0.5,
            foot_lock_turn_rad: 1.0,
        }
    }
}

/// Perception: the pose backend and its settings (docs/config.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerceiveSection {
    /// The pose backend (default "mediapipe": offline, CPU; "sam3d" needs SAM 3D Body and a GPU;
    /// "dump" reads `observations`).
    pub backend: String,
    /// Focal length (px; default 0 = √(W² + H²), 3DB's own default for an uncalibrated camera).
    pub focal_px: f64,
    /// People looked for per frame (default 4: the shared clips hold up to 3 people; each extra
    /// slot costs mediapipe a detector pass on frames with fewer people tracked).
    pub max_people: usize,
    /// mediapipe's detector, presence and landmark-tracking confidences (0–1; default 0.5 each,
    /// mediapipe's own defaults).
    pub min_detection_confidence: f64,
    pub min_presence_confidence: f64,
    pub min_tracking_confidence: f64,
    /// A landmark takes part in the camera placement when its visibility is at least this
    /// (0–1; default 0.5: below it mediapipe is guessing an occluded point).
    pub min_landmark_visibility: f64,
    /// A person's box is its landmarks' extent grown by this fraction on each side (default 0.1:
    /// landmarks sit inside the silhouette; SORT's IoU needs a box of the whole body).
    pub box_margin: f64,
    /// Recall pass (mediapipe): a person seen within this many frames but not found now is
    /// looked for again in a crop around its last box (frames; default 15 = 0.5 s at 30 fps;
    /// 0 = off): the tracked full-frame detector loses people beside a larger one.
    pub recall_max_age: usize,
    /// The recall crop is the last box grown by this fraction of its size on each side
    /// (default 0.3: room for a step or a raised arm between frames).
    pub recall_crop_margin: f64,
    /// Every this many frames, the frame is also searched in overlapping tiles for people the
    /// full-frame detector never found (frames; default 15; 0 = off): it misses small and
    /// backlit people that a crop finds.
    pub tile_every_frames: usize,
    /// The detector's confidence in recall crops and tiles (0–1; default 0.5, as the full
    /// frame: at 0.3 false finds in crops were remembered and searched again, and a flip in
    /// sports2d_demo grew 70 tracks).
    pub recall_detection_confidence: f64,
    /// The dump backend's file: a `mimic.observations` or `mimic.sam3d_sequence` `.npz` (default "").
    pub observations: String,
    /// The sam3d backend: SAM 3D Body's checkpoint (`model.ckpt`) and MHR model (`mhr_model.pt`),
    /// and a folder added to Python's path where `sam_3d_body` is importable (default "" each).
    pub sam3d_checkpoint: String,
    pub sam3d_mhr_path: String,
    pub sam3d_python_path: String,
}

impl Default for PerceiveSection {
    fn default() -> Self {
        Self {
            backend: "mediapipe".into(),
            focal_px: 0.0,
            max_people: 4,
            min_detection_confidence: 0.5,
            min_presence_confidence: 0.5,
            min_tracking_confidence: 0.5,
            min_landmark_visibility: 0.5,
            box_margin: 0.1,
            recall_max_age: 15,
            recall_crop_margin: 0.3,
            tile_every_frames: 15,
            recall_detection_confidence: 0.5,
            observations: String::new(),
            sam3d_checkpoint: String::new(),
            sam3d_mhr_path: String::new(),
            sam3d_python_path: String::new(),
        }
    }
}

/// SORT tracking of per-frame person boxes (docs/config.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackSection {
    /// A track is reported once it has this many consecutive matches (frames; default 3,
    /// SORT's: one-frame false detections never become tracks).
    pub min_hits: usize,
    /// A track unmatched for more than this many frames ends (frames; default 10 = 0.33 s at
    /// 30 fps: SORT's 1 ends a track at every missed detection, and people in the shared clips
    /// pass behind each other for several frames).
    pub max_age: usize,
    /// A detection and a predicted box below this IoU are not matched (default 0.3, SORT's).
    pub iou_threshold: f64,
    /// After SORT, a track that ends is linked to one starting at most this many frames later
    /// near where its motion leads, with the same box height (frames; default 60 = 2 s at
    /// 30 fps: people walking past each other are hidden ~1 s; 0 = off).
    pub link_max_gap_frames: usize,
}

impl Default for TrackSection {
    fn default() -> Self {
        Self { min_hits: 3, max_age: 10, iou_threshold: 0.3, link_max_gap_frames: 60 }
    }
}

/// Retargeting: contact detection on the human, task weights, solver iterations (docs/config.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RetargetSection {
    /// A human foot is in contact when its lower sole joint (heel or toe) is within this of the
    /// human's floor level (m; default 0.03) …
    pub contact_height_m: f64,
    /// … and moves slower than this (m/s; default 0.4: stance feet move < 0.1, swing feet > 1).
    pub contact_speed_m_per_s: f64,
    /// Contacts shorter than this are dropped (frames; default 3 at 30 fps = 0.1 s).
    pub min_contact_frames: usize,
    /// Where contacts are given (video: the world stage's soft contacts), a foot is in contact
    /// above this probability (default 0.25: both feet down share p ≈ 0.5 each, so a planted
    /// foot beside another stays planted; a foot in the air is ≈ 0).
    pub given_contact_threshold: f64,
    /// Frames over which a planted foot's target blends into the human's swing (default 4).
    pub plant_blend_frames: usize,
    /// A plant's offset from the human foot at its edges is spread over up to this much of the
    /// swing next to it (s, default 0.25; at most the blend frames: made up within them, jerkier
    /// by (swing / blend)³); a swing up to this long moves from one plant's offset to the next's.
    pub plant_offset_spread_s: f64,
    /// A contact whose human foot turns by at least this is a pivot: the plant turns with the
    /// human's heading about the foot point that moves least, instead of holding one heading
    /// (rad; default 0.26 = 15°: a walking stance turns < 5°, and a 90° pivot held at its mean
    /// heading twisted the support hip 42° mid-way).
    pub plant_pivot_min_turn_rad: f64,
    /// A planted foot whose human heel rises (or toe lifts) beyond this pitch from its flat
    /// stance rolls about its toe (heel) edge with it, by the pitch beyond this (rad; default
    /// 0.1 ≈ 6°, above a flat stance's heel → toe wobble): a sole held flat through a push-off
    /// kept its ankle where the human's had left, and the leg, out of reach, dragged the foot
    /// (reconstructed run: 11–18 mm/frame).
    pub plant_roll_min_pitch_rad: f64,
    /// Task weights (position 1/m², orientation 1/rad²): feet (default 1000, 10: a planted foot
    /// must win every conflict, or it drags) …
    pub foot_weight: f64,
    pub foot_rotation_weight: f64,
    /// … a swing foot's position weight (1/m²; default 20; its rotation weight scales with it):
    /// a swing foot must not drag the root (at 1000 the kick's kicking foot pulled the pelvis
    /// 37 cm off its target, which snapped back in one frame); blended log-linearly into
    /// `foot_weight` over `plant_blend_frames` on each side of a contact.
    pub swing_foot_weight: f64,
    /// … pelvis (default 100, 1: at 10 the planted feet held the root up to 4–11 cm off the scaled
    /// pelvis and its vertical sway tripled the pelvis jerk) …
    pub root_weight: f64,
    pub root_rotation_weight: f64,
    /// … hands (default 5) …
    pub hand_weight: f64,
    /// … intermediate joints in stage 2 (default 1) and the torso orientation (default 1).
    pub joint_weight: f64,
    pub torso_rotation_weight: f64,
    /// Stage-1 tasks are multiplied by this in stage 2, so stage 2 cannot undo them (default 10).
    pub stage1_weight_in_stage2: f64,
    /// Stage 2 holds the root where stage 1 put it and moves joints only (default true: the root
    /// is a stage-1 task, and stage 2's knee and hip targets pulled it by up to 22 mm).
    pub stage2_holds_root: bool,
    /// Stage-1 iterations per frame (default 30; 10× on the first frame) …
    pub stage1_iterations: usize,
    /// … stopping when a step lowers the cost by less than this share (default 1e-5: stage 2
    /// keeps stage 1's root, so stage 1 must converge; at 1e-4 mirrored motions ended 0.12 rad
    /// apart, at 1e-5…1e-8 within 2.5e-4, and 1e-5 costs the least).
    pub stage1_min_relative_gain: f64,
    /// Joint speed cap reported per frame, with whether the human demands it (rad/s; default 3π).
    pub joint_speed_cap_rad_s: f64,
    /// Keep each joint under the speed cap (hard, in the velocity box) in the frames where the
    /// human segment it turns demands no more (default true: the quality bar's speed line; the
    /// URDF velocity limits hold either way).
    pub cap_joint_speed: bool,
    /// Stage-1 drift stage 2 may cause, the growth of a stage-1 position task's error (m;
    /// default 0.002): with `stage2_holds_stage1` a hard bound, and frames over it are reported
    /// either way.
    pub stage1_tolerance_m: f64,
    /// Stage 1 keeps the self-collision and floor constraints too, in frames where its
    /// unconstrained answer violates one (default true: otherwise stage 2 pushes a hand out of
    /// the hip it was placed in, 71 mm on CMU 02_06, undoing stage 1).
    pub stage1_avoids_collision: bool,
    /// Stage 2 may not let any stage-1 position task's error grow by more than
    /// `stage1_tolerance_m` (a hard constraint beside the collision ones; default true: with the
    /// ×`stage1_weight_in_stage2` weights alone stage 2 still moved the kick's hand 3.1 mm).
    pub stage2_holds_stage1: bool,
    /// IK iterations per stage and frame, warm-started from the previous frame (default 10: more
    /// change the figures of the shared clips little and cost speed).
    pub iterations: usize,
    /// Lowest sole height of a foot the human holds off the floor (m; default 0.01: twice the
    /// validator's 5 mm contact tolerance, so a swing foot never grazes the floor): the swing
    /// target, and a hard IK constraint while the foot swings clear of its plants and blends.
    pub swing_clearance_m: f64,
    /// Gap the IK keeps (a hard constraint) between the convex hulls of every checked link pair,
    /// and between floor links and the floor (m; default 0.002: the hulls are the ones MuJoCo
    /// collides, so a small margin only absorbs the linearisation; 1 cm made the hip-roll /
    /// pelvis pair bind in stance and cost the feet their targets).
    pub collision_margin_m: f64,
    /// Pairs closer than margin + band enter each IK step as linearised constraints (m; default
    /// 0.01: 4–11× a line-search trial's median relative motion of a linearised pair, 0.9–2.2 mm
    /// on the slash, kick, punch and CMU 02_06; a pair farther out that a step would push inside
    /// its clearance is caught by the line search's exact queries and linearised there. 0.02
    /// kept the same iterations and every quality line but cost 13 % more loop instructions on
    /// the slash).
    pub collision_band_m: f64,
    /// Link pairs moved relative to each other by ≤ 3 joints whose deepest hull overlap over
    /// those joints' whole range is shallower than this are not constrained (m; default 0.005:
    /// such overlaps of neighbouring links are mesh artefacts, and the validator does not count
    /// contacts shallower than its 5 mm `self_collision_margin_m`).
    pub tolerated_overlap_m: f64,
    /// Keep link pairs apart (default true); false leaves only the floor constraints (faster).
    pub avoid_self_collision: bool,
    /// Stage 2 stops when a step lowers its cost by less than this share (default 1e-5: the
    /// tasks conflict, so the cost never reaches zero; at 1e-4 a mirrored walk's collision-bound
    /// frame stopped an iteration apart from the original, 7 mrad, and 1e-5 mirrors to 3e-5 rad).
    pub min_relative_gain: f64,
    /// Capsules fitted per collision link, stacked along its mesh's principal axis (default 1:
    /// they only screen pairs before the exact hull query, and more capsules cost more segment
    /// tests than the hull queries they save).
    pub capsules_per_link: usize,
    /// Passes of the (x_{t−1} + 2x_t + x_{t+1})/4 filter over the solved trajectory, the feet
    /// then put back on their plan (default 1; 0 turns smoothing off).
    pub smoothing_passes: usize,
    /// The first frame is solved this many more times, each from its own last answer, before
    /// the clip runs (default 2: as if the clip began with the human holding its first pose;
    /// from the standing pose alone the first frames carried a start-up transient, and the
    /// 31-frame walk-back's matched jerk ratio fell from 1.85 to 1.37).
    pub first_frame_settle_passes: usize,
    /// Weight of the posture term (1/rad²; default 0.2): smooths frame to frame and settles
    /// the joints no task determines (wrists, shoulder yaw).
    pub posture_weight: f64,
    /// The posture is the previous frame moved this share toward the standing pose (default 0.1).
    pub posture_to_standing: f64,
}

impl Default for RetargetSection {
    fn default() -> Self {
        Self {
            contact_height_m: 0.03,
            contact_speed_m_per_s: 0.4,
            min_contact_frames: 3,
            given_contact_threshold: 0.25,
            plant_blend_frames: 4,
            plant_offset_spread_s: 0.25,
            plant_pivot_min_turn_rad: 0.26,
            plant_roll_min_pitch_rad: 0.1,
            foot_weight: 1000.0,
            foot_rotation_weight: 10.0,
            swing_foot_weight: 20.0,
            root_weight: 100.0,
            root_rotation_weight: 1.0,
            hand_weight: 5.0,
            joint_weight: 1.0,
            torso_rotation_weight: 1.0,
            stage1_weight_in_stage2: 10.0,
            stage2_holds_root: true,
            stage1_iterations: 30,
            stage1_min_relative_gain: 1e-5,
            stage1_tolerance_m: 0.002,
            stage1_avoids_collision: true,
            stage2_holds_stage1: true,
            joint_speed_cap_rad_s: 3.0 * std::f64::consts::PI,
            cap_joint_speed: true,
            iterations: 10,
            swing_clearance_m: 0.01,
            collision_margin_m: 0.002,
            collision_band_m: 0.01,
            tolerated_overlap_m: 0.005,
            avoid_self_collision: true,
            min_relative_gain: 1e-5,
            capsules_per_link: 1,
            first_frame_settle_passes: 2,
            smoothing_passes: 1,
            posture_weight: 0.2,
            posture_to_standing: 0.1,
        }
    }
}

/// Physics validation: engines, contact definitions and pass/fail thresholds (docs/metrics.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ValidateSection {
    /// Physics rate of the rollouts (Hz; default 500: the floor, 2 ms steps keep the
    /// stiffest PD joint at ω·dt < 0.5).
    pub physics_hz: f64,
    /// Joint error at which a PD actuator reaches its torque limit (rad; default 0.1):
    /// kp = actuatorfrcrange / this. Stiff enough that a held pose stands on PD alone.
    pub pd_saturation_rad: f64,
    /// Damping ratio on the motor's rotor inertia (default 2, BeyondMimic's): kd = 2ζ·√(kp·armature).
    pub pd_damping_ratio: f64,
    /// Natural frequency of the assist wrench on the pelvis (rad/s; default 10):
    /// kp = m·ω², kd = 2·m·ω (force); angular gains with I = m·(0.25 m)².
    pub assist_omega_rad_s: f64,
    /// A sole point closer to the ground than this is in contact (m; default 0.005: 5 mm, the
    /// G1 sole spheres' radius and the usual mocap contact tolerance).
    pub contact_tolerance_m: f64,
    /// A foot bears weight when its lowest point moves slower than this (m/s; default 0.3: a
    /// swing foot moves at > 1 m/s, a planted foot at ~0).
    pub stance_speed_m_per_s: f64,
    /// … and sits within this height of the lower foot (m; default 0.03).
    pub stance_height_band_m: f64,
    /// Sliding above this counts in foot_sliding_fraction (mm/frame; default 10, holosoma's).
    pub sliding_threshold_mm: f64,
    /// Penetration deeper than this counts in penetration_fraction (mm; default 10, holosoma's).
    pub penetration_threshold_mm: f64,
    /// A robot–robot contact deeper than this is a self-collision (m; default 0.005).
    pub self_collision_margin_m: f64,
    /// Joint speed cap counted in `joint_speed_over_cap_frames` (rad/s; default 3π ≈ 9.42).
    pub joint_speed_cap_rad_s: f64,
    /// Free rollout falls when the pelvis is lower than this (m; default 0.5).
    pub fall_height_m: f64,
    /// … or farther than this from the reference pelvis (m; default 0.5).
    pub fall_distance_m: f64,
    /// Verdict: max p95 foot sliding (mm/frame; default 10).
    pub max_sliding_p95_mm: f64,
    /// Verdict: max penetration (mm; default 10).
    pub max_penetration_mm: f64,
    /// Verdict: max |median stance ground gap| (mm; default 20).
    pub max_stance_gap_mm: f64,
    /// Verdict: max joint-limit violations (count; default 0).
    pub max_joint_limit_violations: i64,
    /// Verdict: max self-collision frames (count; default 0).
    pub max_self_collision_frames: i64,
    /// Verdict: max mean assist force (fraction of m·g; default 1.0: a coarse gate. PD without a
    /// balance controller needs 0.3–0.9 m·g on real walks, so only motions that need more than
    /// their own weight on average fail it).
    pub max_assist_mean_fraction: f64,
    /// Verdict: max pelvis acceleration in any frame (g; default 4: the human pelvis peaks at
    /// 2.7 g in the shared mocap at 30 fps (Bandai kick), a root that lags and snaps back 40 cm
    /// reaches 46 g). Second differences of the pelvis origin × fps².
    pub max_pelvis_acceleration_g: f64,
    /// Verdict: max acceleration of any link in any frame (g; default 30: human joints peak at
    /// 20 g in the shared mocap at 30 fps (the kick's foot), and a one-frame 33 cm pop of a limb
    /// is 30 g).
    pub max_link_acceleration_g: f64,
    /// Verdict: max assist force in any frame of the assisted rollout (fraction of m·g; default
    /// 3: the largest on the 17 shared clips retargeted is ~2 m·g (the dash); a teleport needs
    /// the assist to throw the robot).
    pub max_assist_peak_fraction: f64,
}

impl Default for ValidateSection {
    fn default() -> Self {
        Self {
            physics_hz: 500.0,
            pd_saturation_rad: 0.1,
            pd_damping_ratio: 2.0,
            assist_omega_rad_s: 10.0,
            contact_tolerance_m: 0.005,
            stance_speed_m_per_s: 0.3,
            stance_height_band_m: 0.03,
            sliding_threshold_mm: 10.0,
            penetration_threshold_mm: 10.0,
            self_collision_margin_m: 0.005,
            joint_speed_cap_rad_s: 3.0 * std::f64::consts::PI,
            fall_height_m: 0.5,
            fall_distance_m: 0.5,
            max_sliding_p95_mm: 10.0,
            max_penetration_mm: 10.0,
            max_stance_gap_mm: 20.0,
            max_joint_limit_violations: 0,
            max_self_collision_frames: 0,
            max_assist_mean_fraction: 1.0,
            max_pelvis_acceleration_g: 4.0,
            max_link_acceleration_g: 30.0,
            max_assist_peak_fraction: 3.0,
        }
    }
}

/// How inputs are read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InputSection {
    /// Frame rate mocap is resampled to (Hz; default 30: the Unitree/BeyondMimic trajectory rate).
    pub fps: f64,
    /// Length unit of BVH files: "auto" (default; inferred from the rest-pose height), m, cm, mm, inch.
    pub units: String,
    /// ASF skeleton for an AMC file (default "": `NN.asf` beside `NN_MM.amc`).
    pub asf: String,
    /// Capture rate of AMC files, which do not store it (Hz; default 120: the CMU database's rate).
    pub amc_fps: f64,
    /// Frame rate of OMOMO `.pt` clips, which do not store it (Hz; default 30: OMOMO's published rate).
    pub omomo_fps: f64,
    /// Frame rate of joint-position `.npy` files, which do not store it (Hz; default 120: the
    /// holosoma climbing captures' rate).
    pub npy_fps: f64,
}

impl Default for InputSection {
    fn default() -> Self {
        Self { fps: 30.0, units: "auto".into(), asf: String::new(), amc_fps: 120.0, omomo_fps: 30.0, npy_fps: 120.0 }
    }
}

/// Which robot to use.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSection {
    /// Robot config folder under `robots/` (default "unitree_g1": the only robot mimic targets so far).
    pub name: String,
}

impl Default for RobotSection {
    fn default() -> Self {
        Self { name: "unitree_g1".into() }
    }
}

impl Config {
    /// Defaults, then `file` if given, then each `key=value` override in order.
    pub fn load(file: Option<&Path>, overrides: &[String]) -> Result<Self, ConfigError> {
        let mut config = match file {
            None => Config::default(),
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .map_err(|e| ConfigError::Unreadable { path: path.to_path_buf(), reason: e.to_string() })?;
                toml::from_str(&text).map_err(|e| ConfigError::Invalid { path: path.to_path_buf(), reason: e.to_string() })?
            }
        };
        for item in overrides {
            config.apply_override(item)?;
        }
        Ok(config)
    }

    /// Applies one `dotted.key=value` override; the value is read as TOML (bare words as strings).
    pub fn apply_override(&mut self, item: &str) -> Result<(), ConfigError> {
        let (key, raw) = item
            .split_once('=')
            .map(|(k, v)| (k.trim(), v.trim()))
            .filter(|(k, _)| !k.is_empty())
            .ok_or_else(|| ConfigError::OverrideSyntax { given: item.to_string() })?;
        let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(raw.to_string()));
        let mut tree = toml::Value::try_from(&*self).expect("config serialises to TOML");
        let mut node = &mut tree;
        let parts: Vec<&str> = key.split('.').collect();
        for (i, part) in parts.iter().enumerate() {
            let table = node.as_table_mut().ok_or_else(|| ConfigError::UnknownKey {
                key: key.to_string(),
                valid: format!("`{}` is a value, not a section", parts[..i].join(".")),
            })?;
            if !table.contains_key(*part) {
                let mut valid: Vec<String> = table.keys().map(|k| {
                    if i == 0 { k.clone() } else { format!("{}.{}", parts[..i].join("."), k) }
                }).collect();
                valid.sort();
                return Err(ConfigError::UnknownKey { key: key.to_string(), valid: valid.join(", ") });
            }
            node = table.get_mut(*part).expect("checked");
        }
        let fits = std::mem::discriminant(node) == std::mem::discriminant(&value)
            || matches!((&*node, &value), (toml::Value::Float(_), toml::Value::Integer(_)));
        let value = match (&*node, value) {
            (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
            (toml::Value::String(_), v) if !fits => toml::Value::String(v.to_string()),
            (_, v) => v,
        };
        if !fits && !node.is_str() {
            return Err(ConfigError::OverrideValue {
                key: key.to_string(),
                value: raw.to_string(),
                reason: format!("expected a {}", node.type_str()),
            });
        }
        *node = value;
        *self = tree.try_into().map_err(|e: toml::de::Error| ConfigError::OverrideValue {
            key: key.to_string(),
            value: raw.to_string(),
            reason: e.to_string(),
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every leaf key of the default config as `section.key` (nested tables joined by dots).
    fn keys(prefix: &str, table: &toml::Table, out: &mut Vec<String>) {
        for (k, v) in table {
            let name = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
            match v {
                toml::Value::Table(t) => keys(&name, t, out),
                _ => out.push(name),
            }
        }
    }

    #[test]
    fn every_config_key_is_documented_in_docs_config_md() {
        let docs = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/config.md")).unwrap();
        let table = toml::Table::try_from(Config::default()).unwrap();
        let mut all = Vec::new();
        keys("", &table, &mut all);
        assert!(all.len() > 50, "{all:?}");
        let missing: Vec<&String> = all.iter().filter(|k| !docs.contains(&format!("`{k}`"))).collect();
        assert!(missing.is_empty(), "keys without a row in docs/config.md: {missing:?}");
    }

    #[test]
    fn override_sets_a_nested_string_key() {
        let mut c = Config::default();
        c.apply_override("robot.name=my_robot").unwrap();
        assert_eq!(c.robot.name, "my_robot");
    }

    #[test]
    fn override_of_an_unknown_key_lists_the_valid_keys() {
        let mut c = Config::default();
        match c.apply_override("robot.nmae=x").unwrap_err() {
            ConfigError::UnknownKey { key, valid } => {
                assert_eq!(key, "robot.nmae");
                assert_eq!(valid, "robot.name");
            }
            e => panic!("unexpected {e}"),
        }
        assert!(matches!(c.apply_override("nosuch.key=1"), Err(ConfigError::UnknownKey { .. })));
        assert!(matches!(c.apply_override("no_equals_sign"), Err(ConfigError::OverrideSyntax { .. })));
    }

    #[test]
    fn config_file_with_an_unknown_key_is_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.toml");
        std::fs::write(&p, "[robot]\nname = \"unitree_g1\"\ncolour = 3\n").unwrap();
        assert!(matches!(Config::load(Some(&p), &[]), Err(ConfigError::Invalid { .. })));
    }
}
