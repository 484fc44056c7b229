//! The Optuna study behind `mimic tune`, in the embedded interpreter (`sim/mimic_tune`):
//! ask a trial's parameters, tell its objective values. Storage is any Optuna RDB URL
//! (`sqlite:///file.db`, `postgresql://user@host/db`); workers sharing a URL share the study.

use std::collections::BTreeMap;

use pyo3::prelude::*;
use serde::Deserialize;

use super::{ParamSpec, TuneError};
use crate::project::ProjectPaths;

/// A trial's state as Optuna keeps it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TrialState {
    Running,
    Waiting,
    Complete,
    Pruned,
    Fail,
}

/// One trial of the study, any worker's.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
pub struct StudyTrial {
    pub number: usize,
    pub state: TrialState,
    pub params: BTreeMap<String, f64>,
    pub values: Option<Vec<f64>>,
    /// What the evaluating worker kept: per-term figures, worker, errors.
    pub attrs: BTreeMap<String, serde_json::Value>,
}

/// An open study (Python object).
pub struct OptunaStudy {
    study: Py<PyAny>,
    pub optuna_version: String,
}

fn study_err(call: &str) -> impl Fn(PyErr) -> TuneError + '_ {
    move |e| TuneError::Study { call: call.to_string(), reason: e.to_string() }
}

impl OptunaStudy {
    /// Opens (or creates, or resumes) study `name` in `storage` for `n_objectives` minimised
    /// objectives over `params`; `sampler` is tpe, cmaes, nsga2 or random.
    pub fn open(paths: &ProjectPaths, storage: &str, name: &str, n_objectives: usize, sampler: &str, seed: u64, params: &[ParamSpec]) -> Result<Self, TuneError> {
        let params_json = serde_json::to_string(params).expect("params serialise");
        Python::attach(|py| {
            crate::sim::prepare_python(py, paths)?;
            let module = py.import("mimic_tune").map_err(study_err("import mimic_tune (optuna)"))?;
            let optuna_version: String = module.call_method0("versions").and_then(|v| v.get_item("optuna")).and_then(|v| v.extract()).map_err(study_err("versions"))?;
            let study = module.call_method1("open_study", (storage, name, n_objectives, sampler, seed, params_json)).map_err(study_err("open_study"))?;
            Ok(Self { study: study.unbind(), optuna_version })
        })
    }

    /// Queues `params` to be asked next (once per study; e.g. the defaults as a reference).
    pub fn enqueue(&self, params: &BTreeMap<String, f64>) -> Result<(), TuneError> {
        let json = serde_json::to_string(params).expect("params serialise");
        Python::attach(|py| self.study.bind(py).call_method1("enqueue", (json,)).map(|_| ()).map_err(study_err("enqueue")))
    }

    /// A new trial: its number and parameter values.
    pub fn ask(&self) -> Result<(usize, BTreeMap<String, f64>), TuneError> {
        Python::attach(|py| self.study.bind(py).call_method0("ask").and_then(|r| r.extract()).map_err(study_err("ask")))
    }

    /// The trial's objective values (`None`: it failed) and what to keep with it.
    pub fn tell(&self, number: usize, values: Option<&[f64]>, attrs: &serde_json::Value) -> Result<(), TuneError> {
        let values = values.map(|v| v.to_vec());
        Python::attach(|py| self.study.bind(py).call_method1("tell", (number, values, attrs.to_string())).map(|_| ()).map_err(study_err("tell")))
    }

    /// (finished, running) trials of the whole study.
    pub fn counts(&self) -> Result<(usize, usize), TuneError> {
        Python::attach(|py| self.study.bind(py).call_method0("counts").and_then(|r| r.extract()).map_err(study_err("counts")))
    }

    /// Every trial, every worker's.
    pub fn trials(&self) -> Result<Vec<StudyTrial>, TuneError> {
        let json: String = Python::attach(|py| self.study.bind(py).call_method0("trials_json").and_then(|r| r.extract()).map_err(study_err("trials")))?;
        serde_json::from_str(&json).map_err(|e| TuneError::Study { call: "trials".into(), reason: e.to_string() })
    }

    /// The Pareto front's trial numbers (the best trial for one objective).
    pub fn best_numbers(&self) -> Result<Vec<usize>, TuneError> {
        Python::attach(|py| self.study.bind(py).call_method0("best_numbers").and_then(|r| r.extract()).map_err(study_err("best_numbers")))
    }
}

#[cfg(test)]
mod tests {
    use pyo3::prelude::*;

    use crate::project::ProjectPaths;

    #[test]
    fn a_type_a_concurrent_worker_created_is_retried_and_other_errors_are_not() {
        // the PostgreSQL race of two workers on a new database: the loser's CREATE TYPE
        // reports DuplicateObject, which SQLAlchemy wraps as a ProgrammingError
        let paths = ProjectPaths::discover().expect("project root");
        Python::attach(|py| {
            crate::sim::prepare_python(py, &paths).expect("the project's Python");
            py.run(
                cr#"
import sqlalchemy.exc
from mimic_tune.study import _lost_a_race
err = lambda kind, sql, msg: kind(sql, {}, Exception(msg))
assert _lost_a_race(err(sqlalchemy.exc.ProgrammingError, "CREATE TYPE studydirection", 'type "studydirection" already exists'))
assert _lost_a_race(err(sqlalchemy.exc.ProgrammingError, "CREATE TABLE studies", 'relation "studies" already exists'))
assert _lost_a_race(err(sqlalchemy.exc.IntegrityError, "INSERT INTO studies", "duplicate key value"))
assert not _lost_a_race(err(sqlalchemy.exc.ProgrammingError, "SELECT x FROM studies", 'column "x" does not exist'))
assert not _lost_a_race(ValueError("already exists"))
"#,
                None,
                None,
            )
            .expect("the race errors are told apart");
        });
    }
}
