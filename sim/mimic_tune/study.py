"""One Optuna study seen through ask-and-tell: mimic asks for a trial's parameters, evaluates
the pipeline itself, and tells the objective values back. Storage is an RDB URL (SQLite file by
default, PostgreSQL for workers on many machines); parameters are floats or ints in [low, high],
optionally log-scaled. Objectives are minimised."""

import json
import logging
import math
import time

import optuna
from optuna.distributions import FloatDistribution, IntDistribution
from optuna.trial import TrialState

SAMPLERS = ("tpe", "cmaes", "nsga2", "random")


def versions():
    return {"optuna": optuna.__version__}


def _sampler(name, seed, n_objectives):
    if name == "tpe":
        # multivariate TPE models parameter interactions; constant_liar spreads parallel asks
        return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True, n_startup_trials=8)
    if name == "cmaes":
        if n_objectives > 1:
            raise ValueError("the cmaes sampler optimises one objective; use tpe or nsga2 for several")
        return optuna.samplers.CmaEsSampler(seed=seed, n_startup_trials=1, warn_independent_sampling=False)
    if name == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=seed, population_size=8)
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    raise ValueError(f"unknown sampler {name!r}; valid: {', '.join(SAMPLERS)}")


def _lost_a_race(error):
    """Whether an error is a concurrent creator's doing: a duplicate row or lock (integrity,
    operational), or on PostgreSQL a type or table created meanwhile (`CREATE TYPE
    studydirection` reports DuplicateObject, a programming error)."""
    import sqlalchemy.exc

    if isinstance(error, (sqlalchemy.exc.IntegrityError, sqlalchemy.exc.OperationalError)):
        return True
    return isinstance(error, sqlalchemy.exc.ProgrammingError) and "already exists" in str(error)


def _retrying(make, what):
    """Workers starting together on a new database race to create its tables and the study;
    the loser of a race sees the winner's objects half made (`_lost_a_race`) and finds them
    whole on retry."""
    for attempt in range(8):
        try:
            return make()
        except Exception as error:
            if attempt == 7 or not _lost_a_race(error):
                raise
            time.sleep(0.25 * (attempt + 1))
    raise RuntimeError(what)


def _storage(url):
    if url.startswith("sqlite"):
        # several local writers (e.g. two `mimic tune` runs on one file) wait for the lock
        kwargs = {"connect_args": {"timeout": 60}}
    else:
        kwargs = {"pool_pre_ping": True}
    return _retrying(lambda: optuna.storages.RDBStorage(url, engine_kwargs=kwargs), "storage")


class TuneStudy:
    def __init__(self, storage, name, n_objectives, sampler, seed, params):
        optuna.logging.set_verbosity(logging.WARNING)
        directions = ["minimize"] * n_objectives
        rdb = _storage(storage)
        self.study = _retrying(
            lambda: optuna.create_study(
                storage=rdb,
                study_name=name,
                directions=directions,
                sampler=_sampler(sampler, seed, n_objectives),
                load_if_exists=True,
            ),
            "study",
        )
        if len(self.study.directions) != n_objectives:
            raise ValueError(
                f"study {name!r} in {storage} has {len(self.study.directions)} objective(s), this run asks for {n_objectives}; "
                "use another --study name"
            )
        self.dists = {}
        self.open = {}
        for p in params:
            key, low, high, log, integer = p["key"], p["low"], p["high"], p["log"], p["int"]
            if integer:
                self.dists[key] = IntDistribution(int(low), int(high), log=log)
            else:
                self.dists[key] = FloatDistribution(float(low), float(high), log=log)
        # a resumed or shared study must search the same space
        for t in self.study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
            if set(t.distributions) != set(self.dists) or any(t.distributions[k] != d for k, d in self.dists.items()):
                raise ValueError(
                    f"study {name!r} in {storage} was run with other parameters ({', '.join(sorted(t.distributions))}); "
                    "use another --study name or the same --param ranges"
                )
            break

    def enqueue(self, params_json):
        """Queue one point (e.g. the defaults) to be asked next, once per study."""
        self.study.enqueue_trial(json.loads(params_json), skip_if_exists=True)

    def ask(self):
        trial = self.study.ask(self.dists)
        self.open[trial.number] = trial
        return trial.number, {k: trial.params[k] for k in self.dists}

    def tell(self, number, values, attrs_json):
        """values: the objective values, or None for a failed evaluation; attrs_json: a JSON
        object kept with the trial (its figures, or why it failed)."""
        attrs = json.loads(attrs_json)
        trial = self.open.pop(number)
        for k, v in attrs.items():
            trial.set_user_attr(k, v)
        if values is None or any(not math.isfinite(v) for v in values):
            self.study.tell(trial, state=TrialState.FAIL)
        else:
            self.study.tell(trial, values)

    def counts(self):
        """(finished, running) trials of the whole study, every worker included."""
        trials = self.study.get_trials(deepcopy=False)
        finished = sum(t.state in (TrialState.COMPLETE, TrialState.FAIL, TrialState.PRUNED) for t in trials)
        running = sum(t.state == TrialState.RUNNING for t in trials)
        return finished, running

    def trials_json(self):
        """Every trial of the study (every worker's) as JSON."""
        out = []
        for t in self.study.get_trials(deepcopy=False):
            out.append(
                {
                    "number": t.number,
                    "state": t.state.name.lower(),
                    "params": dict(t.params),
                    "values": list(t.values) if t.values is not None else None,
                    "attrs": dict(t.user_attrs),
                }
            )
        return json.dumps(out)

    def best_numbers(self):
        """Trial numbers of the Pareto front (the best trial for one objective)."""
        done = [t for t in self.study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))]
        if not done:
            return []
        return sorted(t.number for t in self.study.best_trials)


def open_study(storage, name, n_objectives, sampler, seed, params_json):
    """params_json: [{"key", "low", "high", "log", "int"}, ...]."""
    return TuneStudy(storage, name, n_objectives, sampler, seed, json.loads(params_json))
