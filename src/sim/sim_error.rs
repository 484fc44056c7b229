//! Errors of the MuJoCo bridge; each names the fix.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("the project's Python venv {path} is missing; fix: run `bash scripts/setup`")]
    VenvMissing { path: PathBuf },
    #[error("the venv {venv} was made for Python {venv_python}, but mimic embeds Python {embedded}; fix: delete .venv and run `bash scripts/setup`")]
    PythonMismatch { venv: PathBuf, venv_python: String, embedded: String },
    #[error("the `mujoco` Python package cannot be imported from {venv}: {reason}; fix: run `bash scripts/setup`")]
    MujocoMissing { venv: PathBuf, reason: String },
    #[error("the MJCF model {path} is missing; fix: run `bash scripts/setup` (it fetches the G1 model)")]
    ModelMissing { path: PathBuf },
    #[error("MuJoCo could not load {path}: {reason}")]
    ModelLoad { path: PathBuf, reason: String },
    #[error("MuJoCo call `{call}` failed: {reason}")]
    Call { call: String, reason: String },
    #[error("robot config: {reason}")]
    Config { reason: String },
    #[error("MuJoCo returned {got} values for `{call}`, expected {expected}")]
    Shape { call: String, expected: usize, got: usize },
}
