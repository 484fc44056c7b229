//! Scenario suites: scenario files, the comparison of each run with a baseline, and the reports
//! CI reads (`mimic regress`; the runs themselves are `mimic validate` processes, src/cli/regress.rs).

mod regress_report;
mod scenario;

pub use regress_report::{BASELINE_SCHEMA, Baseline, Better, METRICS, MetricSpec, Row, ScenarioResult, TrackMetrics, compare, failures, junit, markdown, metrics_of};
pub use scenario::{Scenario, ScenarioError, in_shard, parse_shard};
