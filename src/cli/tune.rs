//! `mimic tune <SCENARIO>... --param KEY=LOW:HIGH[:log][:int]... [--objective TERMS]...
//! [--trials N] [--sampler tpe|cmaes|nsga2|random] [--jobs N] [--storage URL] [--study NAME]`:
//! tunes config weights on scenarios. An Optuna study (ask-and-tell, sim/mimic_tune) proposes
//! each trial; `--jobs` worker processes (this binary with `--serve`) evaluate them through the
//! pipeline; every `mimic tune` sharing a storage URL and study name shares the study.
//! Writes trials.md / trials.csv / tune.json, pareto.html (+ .svg) and best.toml.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;

use anyhow::{Context, bail};
use clap::Args;

use mimic::config::Config;
use mimic::project::ProjectPaths;
use mimic::regress::Scenario;
use mimic::tune::{Objective, OptunaStudy, ParamSpec, TrialEvaluator, TrialFigures, TrialState, TuneSummary, best_overlay, pareto_html, pareto_svg, synthetic_objective, trials_csv, trials_markdown};

use super::Outcome;

#[derive(Debug, Args)]
pub struct TuneArgs {
    /// Scenario names (scenarios/<name>.toml) or scenario files.
    pub scenarios: Vec<String>,
    /// A searched key: KEY=LOW:HIGH, `:log` for a log scale, `:int` for whole values (repeatable).
    #[arg(long = "param", value_name = "KEY=LOW:HIGH[:log][:int]", required = true)]
    pub params: Vec<String>,
    /// One objective: TERM[=WEIGHT],... (docs/tuning.md lists the terms); repeat for a
    /// multi-objective study (a Pareto front). Default: the world-motion targets and the robot's gates.
    #[arg(long = "objective", value_name = "TERMS")]
    pub objectives: Vec<String>,
    /// Finished trials the study should hold when this run stops (every worker's count).
    #[arg(long, default_value_t = 30)]
    pub trials: usize,
    /// tpe (default, multivariate), cmaes (one objective), nsga2, random.
    #[arg(long, default_value = "tpe")]
    pub sampler: String,
    /// Seed of the sampler (workers sharing a study should use different seeds).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Trials evaluated at once, each in its own process (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Optuna storage URL (default sqlite:///<out>/../studies.db; postgresql://... for many machines).
    #[arg(long, value_name = "URL")]
    pub storage: Option<String>,
    /// Study name (default tune-<hash of scenarios, params and objectives>: the same command resumes).
    #[arg(long)]
    pub study: Option<String>,
    /// Where the tables, plot and best.toml go (default reports/out/tune/<study>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Root the scenarios' inputs are relative to (default $MIMIC_DATA, else ../shared/data).
    #[arg(long, value_name = "DIR")]
    pub data_root: Option<PathBuf>,
    /// Degradation seeds averaged per mocap trial (the same seeds for every trial).
    #[arg(long, default_value_t = 1)]
    pub recon_seeds: usize,
    /// Do not queue the config's own values as the study's first trial.
    #[arg(long)]
    pub no_defaults: bool,
    /// Test the search itself: the objective is the distance (unit space) to this optimum,
    /// KEY=VALUE,... (repeat for a second objective); no scenario runs.
    #[arg(long, value_name = "KEY=VALUE,...")]
    pub synthetic: Vec<String>,
    /// Worker mode: read trials on stdin, write figures on stdout (started by `mimic tune`).
    #[arg(long, hide = true)]
    pub serve: bool,
}

/// Protocol lines between `mimic tune` and its workers start with this.
const TAG: &str = "MIMIC-TUNE ";

#[derive(serde::Serialize, serde::Deserialize)]
struct Job {
    number: usize,
    params: BTreeMap<String, f64>,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Reply {
    number: usize,
    figures: Vec<TrialFigures>,
    error: Option<String>,
    wall_s: f64,
}

/// Everything both the leader and its workers derive from the arguments.
struct Plan {
    paths: ProjectPaths,
    scenarios: Vec<Scenario>,
    inputs: Vec<PathBuf>,
    params: Vec<ParamSpec>,
    objective: Objective,
    synthetic: Vec<BTreeMap<String, f64>>,
}

fn plan(args: &TuneArgs, config: &Config) -> anyhow::Result<Plan> {
    let paths = ProjectPaths::discover()?;
    let params: Vec<ParamSpec> = args.params.iter().map(|p| ParamSpec::parse(p, config)).collect::<Result<_, _>>()?;
    for (i, p) in params.iter().enumerate() {
        if params[..i].iter().any(|q| q.key == p.key) {
            bail!("--param {} is given twice; fix: one range per key", p.key);
        }
    }
    let synthetic = args.synthetic.iter().map(|s| parse_point(s, &params)).collect::<anyhow::Result<Vec<_>>>()?;
    if !synthetic.is_empty() {
        return Ok(Plan { paths, scenarios: Vec::new(), inputs: Vec::new(), params, objective: Objective { sums: Vec::new() }, synthetic });
    }
    if args.scenarios.is_empty() {
        bail!("no scenario named; fix: e.g. `mimic tune walk_normal_002 --param ground.slide_weight=10:1000:log` (names are files in scenarios/)");
    }
    let scenarios: Vec<Scenario> = args.scenarios.iter().map(|s| load_scenario(s, &paths)).collect::<anyhow::Result<_>>()?;
    let data_root = super::regress::data_root(args.data_root.clone(), &paths)?;
    let inputs: Vec<PathBuf> = scenarios.iter().map(|s| s.resolve_input(&data_root)).collect::<Result<_, _>>()?;
    let have_truth = inputs.iter().all(|p| is_mocap(p));
    let objective = Objective::parse(&args.objectives, have_truth)?;
    if let (Some(term), Some(i)) = (objective.term_names().into_iter().find(|n| n.starts_with("recon.")), inputs.iter().position(|p| !is_mocap(p))) {
        return Err(mimic::tune::TuneError::NoGroundTruth { scenario: scenarios[i].name.clone(), input: inputs[i].display().to_string(), term: term.into() }.into());
    }
    Ok(Plan { paths, scenarios, inputs, params, objective, synthetic })
}

fn is_mocap(path: &Path) -> bool {
    matches!(path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref(), Some("bvh" | "amc" | "asf" | "pt"))
}

/// A scenario by name (scenarios/<name>.toml) or by path.
fn load_scenario(given: &str, paths: &ProjectPaths) -> anyhow::Result<Scenario> {
    let as_path = PathBuf::from(given);
    let file = if as_path.extension().is_some_and(|e| e == "toml") { as_path } else { paths.root.join("scenarios").join(format!("{given}.toml")) };
    if !file.is_file() {
        let valid: Vec<String> = Scenario::load_dir(&paths.root.join("scenarios"), None).map(|v| v.into_iter().map(|s| s.name).collect()).unwrap_or_default();
        bail!("no scenario `{given}` ({} is missing); valid names: {}", file.display(), valid.join(", "));
    }
    Ok(Scenario::load(&file)?)
}

/// `KEY=VALUE,...` over the searched keys.
fn parse_point(given: &str, params: &[ParamSpec]) -> anyhow::Result<BTreeMap<String, f64>> {
    let mut point = BTreeMap::new();
    for item in given.split(',').filter(|s| !s.trim().is_empty()) {
        let (k, v) = item.split_once('=').with_context(|| format!("--synthetic `{given}`: `{item}` is not KEY=VALUE"))?;
        let v: f64 = v.trim().parse().with_context(|| format!("--synthetic `{given}`: `{v}` is not a number"))?;
        point.insert(k.trim().to_string(), v);
    }
    for p in params {
        if !point.contains_key(&p.key) {
            bail!("--synthetic `{given}` has no value for {}; fix: give every --param key", p.key);
        }
    }
    Ok(point)
}

pub fn run(args: TuneArgs, config: &Config) -> anyhow::Result<Outcome> {
    let plan = plan(&args, config)?;
    if args.serve {
        return serve(&plan, &args, config);
    }
    lead(&plan, &args, config)
}

/// The default study name: a hash of what defines the search, so re-running resumes it.
fn study_name(args: &TuneArgs) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    let key = format!("{:?}|{:?}|{:?}|{:?}|{}", args.scenarios, args.params, args.objectives, args.synthetic, args.recon_seeds);
    for b in key.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("tune-{:08x}", h as u32)
}

/// One worker process and what it has been given.
struct Worker {
    child: Child,
    stdin: Option<ChildStdin>,
    busy: Option<usize>,
    ready: bool,
}

/// What the workers' reader threads send.
enum Event {
    Ready(usize),
    Reply(usize, Reply),
    Gone(usize, String),
}

fn lead(plan: &Plan, args: &TuneArgs, config: &Config) -> anyhow::Result<Outcome> {
    let name = args.study.clone().unwrap_or_else(|| study_name(args));
    let out = args.out.clone().unwrap_or_else(|| plan.paths.root.join("reports/out/tune").join(&name));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let storage = match &args.storage {
        Some(s) => s.clone(),
        None => format!("sqlite:///{}", out.parent().unwrap_or(&out).canonicalize()?.join("studies.db").display()),
    };
    let n_objectives = if plan.synthetic.is_empty() { plan.objective.sums.len() } else { plan.synthetic.len() };
    let study = OptunaStudy::open(&plan.paths, &storage, &name, n_objectives, &args.sampler, args.seed, &plan.params)?;
    let defaults: BTreeMap<String, f64> = plan.params.iter().filter_map(|p| p.value_in(config).filter(|v| *v >= p.low && *v <= p.high).map(|v| (p.key.clone(), v))).collect();
    if !args.no_defaults && defaults.len() == plan.params.len() {
        study.enqueue(&defaults)?;
    }
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)).max(1);
    let objectives = if plan.synthetic.is_empty() { plan.objective.describe(&config.validate) } else { (0..n_objectives).map(|k| format!("synthetic distance to optimum {k}")).collect() };
    eprintln!("[tune] study {name} in {storage}: {} objective(s), {} params, sampler {}, {jobs} worker(s), until {} trials", n_objectives, plan.params.len(), args.sampler, args.trials);
    for (k, o) in objectives.iter().enumerate() {
        eprintln!("[tune] objective {k}: {o}");
    }
    let (failed, ran) = drive(plan, args, config, &study, jobs)?;
    let summary = summarise(plan, args, &study, &name, &storage, objectives, &defaults)?;
    write_outputs(&summary, &out)?;
    print_summary(&summary, &out);
    if ran > 0 && failed == ran {
        bail!("every trial of this run failed ({ran}); see tune.json's trial errors, e.g. the first above");
    }
    Ok(Outcome::Pass)
}

/// Starts the workers, then asks, dispatches and tells until the study holds `--trials`.
/// Returns (failed, ran) trials of this run.
fn drive(plan: &Plan, args: &TuneArgs, config: &Config, study: &OptunaStudy, jobs: usize) -> anyhow::Result<(usize, usize)> {
    if study.counts()?.0 >= args.trials {
        eprintln!("[tune] the study already holds {} finished trials; raise --trials to run more", args.trials);
        return Ok((0, 0));
    }
    let (tx, rx) = mpsc::channel::<Event>();
    let mut workers = Vec::new();
    for w in 0..jobs {
        workers.push(spawn_worker(w, tx.clone())?);
    }
    drop(tx);
    let (mut failed, mut ran) = (0usize, 0usize);
    let mut in_flight = 0usize;
    loop {
        // keep every ready worker busy while the study wants more trials
        let (finished, _) = study.counts()?;
        for (w, worker) in workers.iter_mut().enumerate() {
            if !(worker.ready && worker.busy.is_none() && finished + in_flight < args.trials) {
                continue;
            }
            if let Some(stdin) = worker.stdin.as_mut() {
                let (number, params) = study.ask()?;
                let line = serde_json::to_string(&Job { number, params })? + "\n";
                stdin.write_all(line.as_bytes()).and_then(|_| stdin.flush()).with_context(|| format!("sending trial {number} to worker {w}"))?;
                worker.busy = Some(number);
                in_flight += 1;
            }
        }
        if in_flight == 0 && (finished >= args.trials || workers.iter().all(|w| w.ready && w.busy.is_none())) {
            break;
        }
        match rx.recv() {
            Ok(Event::Ready(w)) => workers[w].ready = true,
            Ok(Event::Reply(w, reply)) => {
                workers[w].busy = None;
                in_flight -= 1;
                ran += 1;
                let ok = tell(plan, config, study, w, &reply)?;
                failed += usize::from(!ok);
            }
            Ok(Event::Gone(w, why)) => {
                if let Some(number) = workers[w].busy.take() {
                    study.tell(number, None, &serde_json::json!({ "error": format!("worker {w} stopped: {why}"), "worker": worker_name(w) }))?;
                }
                bail!("tune worker {w} stopped: {why}");
            }
            Err(_) => bail!("every tune worker stopped"),
        }
    }
    for w in &mut workers {
        w.stdin.take();
    }
    for w in &mut workers {
        if !w.ready {
            let _ = w.child.kill();
        }
        let _ = w.child.wait();
    }
    Ok((failed, ran))
}

fn worker_name(w: usize) -> String {
    format!("{}:{}#{w}", hostname(), std::process::id())
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname").map(|s| s.trim().to_string()).unwrap_or_else(|_| "host".into())
}

/// This binary with the same arguments and `--serve`; a thread turns its stdout into events.
fn spawn_worker(w: usize, tx: mpsc::Sender<Event>) -> anyhow::Result<Worker> {
    let exe = std::env::current_exe().context("finding the mimic executable")?;
    let mut child = Command::new(exe)
        .args(std::env::args_os().skip(1))
        .arg("--serve")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("starting a tune worker")?;
    let stdin = child.stdin.take();
    let stdout = child.stdout.take().expect("piped stdout");
    let stderr = child.stderr.take().expect("piped stderr");
    let last_err = std::sync::Arc::new(std::sync::Mutex::new(String::new()));
    let keep = last_err.clone();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            eprintln!("[tune worker {w}] {line}");
            *keep.lock().expect("stderr") = line;
        }
    });
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let Some(msg) = line.strip_prefix(TAG) else { continue };
            let event = if msg == "ready" {
                Event::Ready(w)
            } else {
                match serde_json::from_str::<Reply>(msg) {
                    Ok(r) => Event::Reply(w, r),
                    Err(e) => Event::Gone(w, format!("unreadable reply: {e}")),
                }
            };
            if tx.send(event).is_err() {
                return;
            }
        }
        // stdout closed: the worker ended; give its stderr a moment to drain
        std::thread::sleep(std::time::Duration::from_millis(100));
        let why = last_err.lock().map(|s| s.clone()).unwrap_or_default();
        let _ = tx.send(Event::Gone(w, if why.is_empty() { "it exited".into() } else { why }));
    });
    Ok(Worker { child, stdin, busy: None, ready: false })
}

/// The reply's objective values told to the study; false when the trial failed.
fn tell(plan: &Plan, config: &Config, study: &OptunaStudy, w: usize, reply: &Reply) -> anyhow::Result<bool> {
    let mut attrs = serde_json::json!({ "worker": worker_name(w), "wall_s": reply.wall_s });
    if let Some(e) = &reply.error {
        eprintln!("[tune] trial {} failed: {e}", reply.number);
        attrs["error"] = e.clone().into();
        study.tell(reply.number, None, &attrs)?;
        return Ok(false);
    }
    let per_scenario: Vec<BTreeMap<String, f64>> = reply.figures.iter().map(|f| f.figures.clone()).collect();
    let values: Vec<f64> = if plan.synthetic.is_empty() {
        plan.objective.values(&per_scenario, &config.validate)
    } else {
        (0..plan.synthetic.len()).map(|k| per_scenario.first().and_then(|f| f.get(&format!("synthetic_{k}")).copied()).unwrap_or(f64::NAN)).collect()
    };
    // the mean figure over scenarios, and each scenario's, kept with the trial
    let mut mean: BTreeMap<String, f64> = BTreeMap::new();
    for f in &per_scenario {
        for (k, v) in f {
            *mean.entry(k.clone()).or_default() += v / per_scenario.len() as f64;
        }
    }
    attrs["figures"] = serde_json::to_value(&mean)?;
    attrs["scenarios"] = serde_json::to_value(&reply.figures)?;
    let ok = values.iter().all(|v| v.is_finite());
    if !ok {
        attrs["error"] = "a figure is not finite".into();
    }
    study.tell(reply.number, ok.then_some(values.as_slice()), &attrs)?;
    let shown: Vec<String> = values.iter().map(|v| format!("{v:.4}")).collect();
    eprintln!("[tune] trial {} → {} ({:.1} s)", reply.number, shown.join(", "), reply.wall_s);
    Ok(ok)
}

fn summarise(plan: &Plan, args: &TuneArgs, study: &OptunaStudy, name: &str, storage: &str, objectives: Vec<String>, defaults: &BTreeMap<String, f64>) -> anyhow::Result<TuneSummary> {
    let trials = study.trials()?;
    let front = study.best_numbers()?;
    let chosen = TuneSummary::choose(&trials, &front);
    let defaults_trial = (!args.no_defaults && !defaults.is_empty()).then(|| trials.iter().find(|t| &t.params == defaults).map(|t| t.number)).flatten();
    let mut terms: Vec<String> = trials.iter().filter_map(|t| t.attrs.get("figures").and_then(|f| f.as_object())).flat_map(|o| o.keys().cloned()).collect();
    terms.sort();
    terms.dedup();
    let scenarios = if plan.synthetic.is_empty() { plan.scenarios.iter().map(|s| s.name.clone()).collect() } else { vec!["synthetic".into()] };
    Ok(TuneSummary {
        schema: "mimic.tune.v1",
        study: name.into(),
        storage: storage.into(),
        sampler: args.sampler.clone(),
        seed: args.seed,
        scenarios,
        params: plan.params.clone(),
        objectives,
        terms,
        trials,
        front,
        chosen,
        defaults_trial,
        optuna_version: study.optuna_version.clone(),
    })
}

fn write_outputs(s: &TuneSummary, out: &Path) -> anyhow::Result<()> {
    let write = |file: &str, text: String| -> anyhow::Result<()> {
        let tmp = out.join(format!(".{file}.partial"));
        std::fs::write(&tmp, text).and_then(|_| std::fs::rename(&tmp, out.join(file))).with_context(|| format!("writing {}", out.join(file).display()))
    };
    write("tune.json", serde_json::to_string_pretty(s)? + "\n")?;
    write("trials.md", trials_markdown(s))?;
    write("trials.csv", trials_csv(s))?;
    write("pareto.svg", pareto_svg(s))?;
    write("pareto.html", pareto_html(s))?;
    match best_overlay(s) {
        Some(t) => write("best.toml", t)?,
        None => {
            let _ = std::fs::remove_file(out.join("best.toml"));
        }
    }
    Ok(())
}

fn print_summary(s: &TuneSummary, out: &Path) {
    let done: Vec<_> = s.trials.iter().filter(|t| t.state == TrialState::Complete).collect();
    println!("study {}: {} trials ({} complete, {} failed)", s.study, s.trials.len(), done.len(), s.trials.iter().filter(|t| t.state == TrialState::Fail).count());
    let show = |n: usize| s.trials.iter().find(|t| t.number == n).map(|t| {
        let v: Vec<String> = t.values.iter().flatten().map(|x| format!("{x:.4}")).collect();
        let p: Vec<String> = s.params.iter().map(|p| format!("{}={:.4}", p.key, t.params.get(&p.key).copied().unwrap_or(f64::NAN))).collect();
        format!("trial {n}: objective {} with {}", v.join(", "), p.join(" "))
    });
    if let Some(line) = s.defaults_trial.and_then(show) {
        println!("defaults   {line}");
    }
    for n in &s.front {
        let mark = if Some(*n) == s.chosen { "best  " } else { "front " };
        if let Some(line) = show(*n) {
            println!("{mark}     {line}");
        }
    }
    println!("tables: {0}/trials.md, trials.csv, tune.json; plot: {0}/pareto.html; overlay: {0}/best.toml", out.display());
}

/// Worker mode: prepare once, then answer each trial line on stdin.
fn serve(plan: &Plan, args: &TuneArgs, config: &Config) -> anyhow::Result<Outcome> {
    let evaluator = if plan.synthetic.is_empty() { Some(TrialEvaluator::prepare(&plan.scenarios, &plan.inputs, config, &plan.paths, &plan.objective, args.recon_seeds)?) } else { None };
    let mut stdout = std::io::stdout().lock();
    writeln!(stdout, "{TAG}ready")?;
    stdout.flush()?;
    for line in std::io::stdin().lock().lines() {
        let line = line?;
        let job: Job = serde_json::from_str(&line).with_context(|| format!("unreadable trial line `{line}`"))?;
        let t0 = std::time::Instant::now();
        let assignments: Vec<String> = plan.params.iter().filter_map(|p| job.params.get(&p.key).map(|v| p.assignment(*v))).collect();
        let result = match &evaluator {
            Some(e) => e.evaluate(job.number, config, &assignments).map_err(|e| e.to_string()),
            None => {
                let figures = plan.synthetic.iter().enumerate().map(|(k, opt)| (format!("synthetic_{k}"), synthetic_objective(&plan.params, &job.params, opt))).collect();
                Ok(vec![TrialFigures { scenario: "synthetic".into(), figures }])
            }
        };
        // JSON has no NaN: a non-finite figure is dropped, so the objective it feeds fails the trial
        let result = result.map(|mut v| {
            v.iter_mut().for_each(|f| f.figures.retain(|_, x| x.is_finite()));
            v
        });
        let reply = match result {
            Ok(figures) => Reply { number: job.number, figures, error: None, wall_s: t0.elapsed().as_secs_f64() },
            Err(e) => Reply { number: job.number, figures: Vec::new(), error: Some(e), wall_s: t0.elapsed().as_secs_f64() },
        };
        writeln!(stdout, "{TAG}{}", serde_json::to_string(&reply)?)?;
        stdout.flush()?;
    }
    Ok(Outcome::Pass)
}
