//! `mimic regress [DIR] [--baseline FILE] [--tag T] [--jobs N] [--shard I/N] [--update-baseline]`
//! and `mimic regress --merge DIR...`: runs scenario suites as `mimic validate` processes in
//! parallel, compares every metric with the baseline, writes regress.json, regress.md and
//! junit.xml; exit 1 on any regression (naming scenario, metric, old and new value).

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, bail};
use clap::Args;

use mimic::config::Config;
use mimic::project::ProjectPaths;
use mimic::regress::{Baseline, Row, Scenario, ScenarioResult, compare, failures, in_shard, junit, markdown, metrics_of, parse_shard};

use super::Outcome;

#[derive(Debug, Args)]
pub struct RegressArgs {
    /// The scenario folder (default scenarios/ of the checkout).
    pub dir: Option<PathBuf>,
    /// The baseline to compare with (default reports/baselines/<tag or all>.json).
    #[arg(long, value_name = "FILE")]
    pub baseline: Option<PathBuf>,
    /// Only scenarios with this tag (e.g. ci).
    #[arg(long)]
    pub tag: Option<String>,
    /// Scenarios run at once (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run a stable part of the suite: I/N.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Write this run's metrics as the new baseline (never done otherwise).
    #[arg(long)]
    pub update_baseline: bool,
    /// Root the scenarios' inputs are relative to (default $MIMIC_DATA, else ../shared/data).
    #[arg(long, value_name = "DIR")]
    pub data_root: Option<PathBuf>,
    /// Where the runs and reports go (default reports/out/regress[-shard-I-of-N]).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the scenarios selected (after --tag and --shard) and exit.
    #[arg(long)]
    pub list: bool,
    /// Join the regress.json of shard runs into one report instead of running.
    #[arg(long, value_name = "DIR", num_args = 1..)]
    pub merge: Vec<PathBuf>,
}

/// The command line's own `--config` and `--set`, passed on to every scenario's run (after the
/// scenario's `[set]`, so the command line wins).
#[derive(Debug, Clone, Default)]
pub struct Forwarded {
    pub config: Option<PathBuf>,
    pub overrides: Vec<String>,
}

pub fn run(args: RegressArgs, _config: &Config, forwarded: &Forwarded) -> anyhow::Result<Outcome> {
    let paths = ProjectPaths::discover()?;
    let name = args.tag.clone().unwrap_or_else(|| "all".into());
    let baseline_path = args.baseline.clone().unwrap_or_else(|| paths.root.join("reports/baselines").join(format!("{name}.json")));
    if !args.merge.is_empty() {
        return merge(&args, &paths, &baseline_path);
    }
    let dir = args.dir.clone().unwrap_or_else(|| paths.root.join("scenarios"));
    let mut scenarios = Scenario::load_dir(&dir, args.tag.as_deref())?;
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    if let Some(s) = shard {
        scenarios.retain(|sc| in_shard(&sc.name, s));
    }
    if args.list {
        for s in &scenarios {
            println!("{}\t{}\t{}", s.name, s.input, s.tags.join(","));
        }
        return Ok(Outcome::Pass);
    }
    let data_root = data_root(args.data_root.clone(), &paths)?;
    // every input present and unchanged before anything runs
    let inputs: Vec<PathBuf> = scenarios.iter().map(|s| s.resolve_input(&data_root)).collect::<Result<_, _>>()?;
    let out = args.out.clone().unwrap_or_else(|| {
        let base = paths.root.join("reports/out");
        match shard {
            Some((i, n)) => base.join(format!("regress-shard-{i}-of-{n}")),
            None => base.join("regress"),
        }
    });
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)).max(1);
    eprintln!("[regress] {} scenarios{} on {jobs} job(s), data root {}", scenarios.len(), shard.map(|(i, n)| format!(" (shard {i}/{n})")).unwrap_or_default(), data_root.display());
    let results = run_all(&scenarios, &inputs, &out, jobs, forwarded)?;
    let baseline = read_baseline(&baseline_path)?;
    finish(&results, baseline.as_ref(), &out, &baseline_path, args.update_baseline)
}

/// The root scenario inputs are relative to: `--data-root`, else $MIMIC_DATA, else the shared data.
pub(super) fn data_root(explicit: Option<PathBuf>, paths: &ProjectPaths) -> anyhow::Result<PathBuf> {
    let root = explicit.or_else(|| std::env::var_os("MIMIC_DATA").map(PathBuf::from)).or_else(|| paths.shared_data()).unwrap_or_else(|| paths.root.join("../shared/data"));
    if !root.is_dir() {
        bail!("the data root {} does not exist; fix: pass --data-root DIR or set MIMIC_DATA to the folder holding videos/ and mocap/", root.display());
    }
    Ok(root)
}

/// Runs each scenario as `mimic validate` in its own process, `jobs` at a time.
fn run_all(scenarios: &[Scenario], inputs: &[PathBuf], out: &Path, jobs: usize, forwarded: &Forwarded) -> anyhow::Result<Vec<ScenarioResult>> {
    let exe = std::env::current_exe().context("finding the mimic executable")?;
    let next = Mutex::new(0usize);
    let results = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(scenarios.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = {
                        let mut n = next.lock().expect("queue");
                        let i = *n;
                        *n += 1;
                        i
                    };
                    let Some(s) = scenarios.get(i) else { break };
                    let r = run_one(&exe, s, &inputs[i], &out.join(&s.name), forwarded);
                    eprintln!("[regress] {}: {} in {:.1} s", s.name, r.error.as_deref().unwrap_or("done"), r.wall_s);
                    results.lock().expect("results").push(r);
                }
            });
        }
    });
    let mut results = results.into_inner().expect("results");
    results.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(results)
}

fn run_one(exe: &Path, s: &Scenario, input: &Path, dir: &Path, forwarded: &Forwarded) -> ScenarioResult {
    let t0 = Instant::now();
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("validate").arg(input).arg("--out").arg(dir).arg("--no-preview");
    if let Some(c) = &forwarded.config {
        cmd.arg("--config").arg(c);
    }
    for a in s.set_args().into_iter().chain(forwarded.overrides.iter().cloned()) {
        cmd.arg("--set").arg(a);
    }
    let output = cmd.output();
    let error = match &output {
        Err(e) => Some(format!("could not start mimic validate: {e}")),
        Ok(o) if o.status.code() == Some(0) || o.status.code() == Some(1) => None,
        Ok(o) => Some(format!("mimic validate exited {:?}: {}", o.status.code(), String::from_utf8_lossy(&o.stderr).lines().filter(|l| !l.starts_with('[')).collect::<Vec<_>>().join(" "))),
    };
    let report = error.is_none().then(|| std::fs::read_to_string(dir.join("report.json")).ok().and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())).flatten();
    let (tracks, error) = match (report, error) {
        (Some(r), None) => (metrics_of(&r), None),
        (None, None) => (Default::default(), Some(format!("{} has no readable report.json", dir.display()))),
        (_, Some(e)) => (Default::default(), Some(e)),
    };
    ScenarioResult { name: s.name.clone(), tags: s.tags.clone(), error, tracks, wall_s: t0.elapsed().as_secs_f64(), tolerance: s.tolerance.clone() }
}

fn read_baseline(path: &Path) -> anyhow::Result<Option<Baseline>> {
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("reading the baseline {}", path.display()))?;
    Ok(Some(serde_json::from_str(&text).with_context(|| format!("{}: not a mimic.baseline.v1 file", path.display()))?))
}

/// Compares, writes the three reports (and the baseline when asked), prints the table.
fn finish(results: &[ScenarioResult], baseline: Option<&Baseline>, out: &Path, baseline_path: &Path, update: bool) -> anyhow::Result<Outcome> {
    let rows = compare(results, baseline);
    let write = |name: &str, text: String| -> anyhow::Result<()> {
        let tmp = out.join(format!(".{name}.partial"));
        std::fs::write(&tmp, text).and_then(|_| std::fs::rename(&tmp, out.join(name))).with_context(|| format!("writing {}", out.join(name).display()))
    };
    let json = serde_json::json!({ "schema": "mimic.regress.v1", "baseline": baseline_path.display().to_string(), "results": results, "rows": rows });
    write("regress.json", serde_json::to_string_pretty(&json)? + "\n")?;
    write("regress.md", markdown(results, &rows))?;
    write("junit.xml", junit(results, &rows))?;
    print_table(results, &rows, baseline.is_some());
    if update {
        let b = Baseline::from_results(results, baseline);
        if let Some(dir) = baseline_path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let tmp = baseline_path.with_extension("json.partial");
        std::fs::write(&tmp, serde_json::to_string_pretty(&b)? + "\n").and_then(|_| std::fs::rename(&tmp, baseline_path))?;
        println!("baseline written: {} ({} scenarios)", baseline_path.display(), b.scenarios.len());
        return Ok(if results.iter().any(|r| r.error.is_some()) { Outcome::ThresholdsFailed } else { Outcome::Pass });
    }
    println!("reports: {}/regress.md, regress.json, junit.xml", out.display());
    Ok(if failures(&rows).is_empty() { Outcome::Pass } else { Outcome::ThresholdsFailed })
}

fn print_table(results: &[ScenarioResult], rows: &[Row], have_baseline: bool) {
    println!("{:<40} {:>6} {:>9} {:>9} {:>8}", "scenario", "tracks", "regressed", "improved", "wall_s");
    for r in results {
        let count = |st: &[&str]| rows.iter().filter(|x| x.scenario == r.name && st.contains(&x.status.as_str())).count();
        let shown = if r.error.is_some() { "error".to_string() } else { count(&["regressed", "missing"]).to_string() };
        println!("{:<40} {:>6} {:>9} {:>9} {:>8.1}", r.name, r.tracks.len(), shown, count(&["improved"]), r.wall_s);
    }
    if !have_baseline {
        println!("(no baseline yet: every figure is new; --update-baseline writes one)");
    }
    for f in failures(rows) {
        let v = |x: Option<f64>| x.map(|v| format!("{v:.3}")).unwrap_or_else(|| "–".into());
        println!("REGRESSION {} track {} {}: {} → {} (tolerance {}) [{}]", f.scenario, f.track, f.metric, v(f.old), v(f.new), f.tolerance, f.status);
    }
}

/// `--merge DIR...`: the shards' regress.json joined and compared again as one report.
fn merge(args: &RegressArgs, paths: &ProjectPaths, baseline_path: &Path) -> anyhow::Result<Outcome> {
    let mut results: Vec<ScenarioResult> = Vec::new();
    for d in &args.merge {
        let p = d.join("regress.json");
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?).with_context(|| format!("{}: not a regress.json", p.display()))?;
        let part: Vec<ScenarioResult> = serde_json::from_value(v["results"].clone()).with_context(|| format!("{}: no results", p.display()))?;
        for r in part {
            if results.iter().any(|x| x.name == r.name) {
                bail!("scenario {} appears in two shards (in {}); fix: merge the shards of one run", r.name, d.display());
            }
            results.push(r);
        }
    }
    results.sort_by(|a, b| a.name.cmp(&b.name));
    let out = args.out.clone().unwrap_or_else(|| paths.root.join("reports/out/regress-merged"));
    std::fs::create_dir_all(&out)?;
    let baseline = read_baseline(baseline_path)?;
    finish(&results, baseline.as_ref(), &out, baseline_path, args.update_baseline)
}
