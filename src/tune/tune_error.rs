//! What can go wrong while tuning; each message names the fix.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    #[error("--param `{given}` is not KEY=LOW:HIGH[:log][:int] (e.g. ground.slide_weight=10:1000:log): {reason}")]
    ParamSyntax { given: String, reason: String },
    #[error("--param `{key}`: {reason}")]
    ParamKey { key: String, reason: String },
    #[error("--objective `{given}`: unknown term `{term}`; valid terms: {valid}")]
    UnknownTerm { given: String, term: String, valid: String },
    #[error("--objective `{given}` is not TERM[=WEIGHT],... with finite weights: {reason}")]
    ObjectiveSyntax { given: String, reason: String },
    #[error("scenario {scenario} ({input}) has no ground truth, so the reconstruction term `{term}` cannot be measured; fix: use robot.* terms, or mocap scenarios")]
    NoGroundTruth { scenario: String, input: String, term: String },
    #[error("the Optuna study could not be used ({call}): {reason}; fix: run `bash scripts/setup` (it installs optuna in .venv), or check --storage")]
    Study { call: String, reason: String },
    #[error(transparent)]
    Python(#[from] crate::sim::SimError),
    #[error("trial {number} on scenario {scenario}: {reason}")]
    Trial { number: usize, scenario: String, reason: String },
    #[error("reading {path}: {reason}")]
    Read { path: PathBuf, reason: String },
}
