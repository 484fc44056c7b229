//! Where the project's folders are (robots, sim, .venv), found without environment variables.

mod project_paths;

pub use project_paths::{ProjectError, ProjectPaths};
