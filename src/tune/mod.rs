//! Weight tuning (`mimic tune`): a search space over config keys, an objective over the
//! reconstruction benchmark's and the retargeted robot's figures, trials evaluated by the
//! pipeline itself, and an Optuna study (ask-and-tell through pyo3) that proposes them.

mod objective;
mod optuna_study;
mod param_space;
mod trial_evaluator;
mod tune_error;
mod tune_report;

pub use objective::{DEFAULT_TERMS, Objective, TERMS, TermSpec, TermSource};
pub use optuna_study::{OptunaStudy, StudyTrial, TrialState};
pub use param_space::ParamSpec;
pub use trial_evaluator::{TrialEvaluator, TrialFigures, synthetic_objective};
pub use tune_error::TuneError;
pub use tune_report::{TuneSummary, best_overlay, pareto_html, pareto_svg, trials_csv, trials_markdown};
