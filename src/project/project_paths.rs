//! Finding the project root: the folder holding `robots/` and `sim/mimic_sim/`.

use std::path::{Path, PathBuf};

/// The project could not be located.
#[derive(Debug, thiserror::Error)]
pub enum ProjectError {
    #[error("cannot find the mimic project folder (one holding robots/ and sim/mimic_sim/); looked in: {tried}; fix: run mimic from inside the checkout or set MIMIC_ROOT=/path/to/mimic")]
    NotFound { tried: String },
}

/// The project's folders.
#[derive(Debug, Clone)]
pub struct ProjectPaths {
    pub root: PathBuf,
}

impl ProjectPaths {
    /// Finds the project root: `MIMIC_ROOT` if set, else upwards from the running executable
    /// (target/release/mimic lives inside the checkout), else the folder this crate was built
    /// from, else upwards from the current directory.
    pub fn discover() -> Result<Self, ProjectError> {
        let mut starts: Vec<PathBuf> = Vec::new();
        if let Some(root) = std::env::var_os("MIMIC_ROOT") {
            starts.push(PathBuf::from(root));
        }
        if let Ok(exe) = std::env::current_exe() {
            starts.push(exe);
        }
        starts.push(PathBuf::from(env!("CARGO_MANIFEST_DIR")));
        if let Ok(cwd) = std::env::current_dir() {
            starts.push(cwd);
        }
        for start in &starts {
            for dir in start.ancestors() {
                if Self::is_root(dir) {
                    return Ok(Self { root: dir.to_path_buf() });
                }
            }
        }
        Err(ProjectError::NotFound {
            tried: starts.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "),
        })
    }

    /// A root given explicitly (tests, tools).
    pub fn at(root: impl Into<PathBuf>) -> Self {
        Self { root: root.into() }
    }

    fn is_root(dir: &Path) -> bool {
        dir.join("robots").is_dir() && dir.join("sim").join("mimic_sim").is_dir()
    }

    /// The shared real test material (videos, mocap, 3DB outputs), read by path and never
    /// committed: `MIMIC_SHARED_DATA` if set, else `shared/data` beside the checkout or any of
    /// its ancestors, else this workplace's `/work/shared/data`.
    pub fn shared_data(&self) -> Option<PathBuf> {
        if let Some(p) = std::env::var_os("MIMIC_SHARED_DATA") {
            return Some(PathBuf::from(p));
        }
        self.root
            .ancestors()
            .map(|a| a.join("shared").join("data"))
            .chain(std::iter::once(PathBuf::from("/work/shared/data")))
            .find(|p| p.is_dir())
    }

    pub fn robots_dir(&self) -> PathBuf {
        self.root.join("robots")
    }

    /// Folder holding the `mimic_sim` Python package.
    pub fn sim_dir(&self) -> PathBuf {
        self.root.join("sim")
    }

    /// The project's Python virtual environment made by scripts/setup.
    pub fn venv_dir(&self) -> PathBuf {
        self.root.join(".venv")
    }

    /// `site-packages` folders inside the venv (`lib/python3.X/site-packages`).
    pub fn venv_site_packages(&self) -> Vec<PathBuf> {
        let lib = self.venv_dir().join("lib");
        let mut found: Vec<PathBuf> = std::fs::read_dir(&lib)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path().join("site-packages"))
            .filter(|p| p.is_dir())
            .collect();
        found.sort();
        found
    }
}
