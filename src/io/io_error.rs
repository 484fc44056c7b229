//! Errors of the readers and writers; each names the file and, where known, the line or frame.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum IoError {
    #[error("{path}: cannot read: {reason}")]
    Unreadable { path: PathBuf, reason: String },
    #[error("{path}:{line}: {reason}")]
    Syntax { path: PathBuf, line: usize, reason: String },
    #[error("{path}: frame {frame}: {reason}")]
    Frame { path: PathBuf, frame: usize, reason: String },
    #[error("{path}: {reason}")]
    Content { path: PathBuf, reason: String },
    #[error("{path}: key '{key}': {reason}")]
    Key { path: PathBuf, key: String, reason: String },
    #[error("{path}: cannot tell the length unit (rest-pose height {height} in file units); fix: pass --set input.units=m|cm|mm|inch")]
    Units { path: PathBuf, height: f64 },
    #[error("{path}: unknown input kind '{ext}'; valid kinds: {valid}")]
    UnknownKind { path: PathBuf, ext: String, valid: String },
    #[error("{path}: cannot write: {reason}")]
    Write { path: PathBuf, reason: String },
    #[error("{path}: {source}")]
    Body { path: PathBuf, source: crate::body::BodyError },
}
