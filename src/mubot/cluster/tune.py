"""Hyper-parameter search of training settings with Optuna (the thesis tuned its learning rates
by hand and names automating it as future work).

    name = "trial1-rates"
    base = "thesis-trial1"          # the training preset or TOML tuned
    trials = 30
    seeds = [0]                     # each trial trains once per seed; its value is the mean
    objective = "final_reward"      # or final_speed_m_s, best_reward
    sampler_seed = 0
    [set]                           # settings every trial shares
    episodes = 67
    [space]                         # a dotted training key and its range
    "optimizer.alpha_mu" = {low = 0.02, high = 2.0, log = true}
    "optimizer.rollouts" = {choices = [5, 10, 15, 20]}
    [pruning]                       # Optuna's median pruner on the learning curve
    enabled = true
    warmup_episodes = 10
    startup_trials = 5

Trials run in this process (``workers`` at once, each a training on its own thread: the time loop
releases the GIL) with pruning, or as Ray tasks in batches of ``workers`` (no pruning: a task's
learning curve arrives when it has finished). The study lives in ``DIR/study.log`` (Optuna's
journal), so an interrupted search resumes: a trial killed or stopped by Ctrl-C is rerun once,
first, and TPE is seeded by ``sampler_seed`` and each trial's place in the search, so the study
asks the same trials as one never interrupted. With several workers each batch is asked before
it runs, so the search does not depend on the order trials finish in.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import shutil
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from ..errors import ConfigError, check_bool, check_choice, check_int, check_keys, check_number
from ..plain import plain
from ..presets import read_toml_file
from ..report.style import plt, save
from ..train.config import MAX_SEED, load_train_config, resolve, set_values
from ..train.loop import Interrupted, train
from ..train.rundir import RunLock, write_atomic
from ..train.runfiles import open_run
from .ray_support import connect, ray
from .runner import run_point
from .sweep import _flatten

try:  # optional: pip install ".[cluster]"
    import optuna
except ImportError:  # pragma: no cover - depends on the environment
    optuna = None

__all__ = ["Tune", "load_tune", "tune_from_dict", "run_tune", "OBJECTIVES"]

OBJECTIVES = ("final_reward", "final_speed_m_s", "best_reward")
EXTRA = 'pip install "mubot[cluster]" (or ".[cluster]" in a checkout)'


@dataclass(frozen=True)
class Dimension:
    key: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    step: float | None = None
    choices: tuple | None = None

    def suggest(self, trial) -> Any:
        if self.choices is not None:
            return trial.suggest_categorical(self.key, list(self.choices))
        if isinstance(self.low, int) and isinstance(self.high, int) and (self.step is None or isinstance(self.step, int)):
            return trial.suggest_int(self.key, self.low, self.high, step=self.step or 1, log=self.log)
        return trial.suggest_float(self.key, self.low, self.high, log=self.log, step=self.step)


@dataclass(frozen=True)
class Tune:
    name: str
    base: str
    trials: int
    seeds: tuple[int, ...]
    objective: str
    sampler_seed: int
    fixed: tuple[tuple[str, Any], ...]
    space: tuple[Dimension, ...]
    pruning: bool
    warmup_episodes: int
    startup_trials: int
    source: dict = field(compare=False, repr=False)

    def table(self, params: dict[str, Any], seed: int) -> dict:
        """The training table of one trial's settings and seed."""
        return set_values(load_train_config(self.base), [*self.fixed, *params.items(), ("seed", seed)], field="tune")


def _dimension(key: str, spec: Any) -> Dimension:
    where = f"tune.space.{key}"
    if not isinstance(spec, dict):
        raise ConfigError(f"{where}: expected {{low = ..., high = ...[, log = true]}} or {{choices = [...]}}, got {spec!r}")
    check_keys(spec, where, ("low", "high", "log", "step", "choices"))
    if "choices" in spec:
        if not isinstance(spec["choices"], list) or not spec["choices"]:
            raise ConfigError(f"{where}.choices: expected a non-empty list")
        return Dimension(key, choices=tuple(spec["choices"]))
    if "low" not in spec or "high" not in spec:
        raise ConfigError(f"{where}: needs low and high (or choices)")
    lo, hi = check_number(spec["low"], f"{where}.low"), check_number(spec["high"], f"{where}.high")
    log = check_bool(spec.get("log", False), f"{where}.log")
    if not lo < hi or (log and lo <= 0):
        raise ConfigError(f"{where}: expected low < high{' and low > 0 (log)' if log else ''}, got {lo:g}, {hi:g}")
    step = spec.get("step")
    if step is not None:
        check_number(step, f"{where}.step", minimum=0.0, strict_min=True)
    return Dimension(key, spec["low"], spec["high"], log, step)


_DIM_KEYS = {"low", "high", "log", "step", "choices"}


def _space_items(table: dict, prefix: str = "") -> list[tuple[str, Any]]:
    """(dotted key, range) of [space]: tables are followed down to the ones that are ranges."""
    out = []
    for k, v in table.items():
        if isinstance(v, dict) and not (_DIM_KEYS & set(v)):
            out += _space_items(v, f"{prefix}{k}.")
        else:
            out.append((f"{prefix}{k}", v))
    return out


def tune_from_dict(data: Any, source: str = "tune") -> Tune:
    """A :class:`Tune` from a parsed tune file (schema: the module docstring); every point of its
    space's corners is resolved now, so a bad key fails before the first trial."""
    if not isinstance(data, dict):
        raise ConfigError(f"tune: expected a table, got {data!r}")
    check_keys(data, "tune", ("name", "base", "trials", "seeds", "objective", "sampler_seed", "set", "space", "pruning"))
    base = data.get("base")
    if not isinstance(base, str) or not base:
        raise ConfigError("tune.base: expected a training preset or TOML file (e.g. base = \"thesis-trial1\")")
    seeds = data.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds:
        raise ConfigError(f"tune.seeds: expected a non-empty list of whole numbers, got {seeds!r}")
    space = data.get("space")
    if not isinstance(space, dict) or not space:
        raise ConfigError("tune.space: expected a table of settings and their ranges")
    pr = data.get("pruning", {})
    if not isinstance(pr, dict):
        raise ConfigError("tune.pruning: expected a table [pruning]")
    check_keys(pr, "tune.pruning", ("enabled", "warmup_episodes", "startup_trials"))
    t = Tune(str(data.get("name", Path(source).stem)), base, check_int(data.get("trials", 30), "tune.trials", minimum=1, maximum=100_000),
             tuple(check_int(s, "tune.seeds", minimum=0, maximum=MAX_SEED) for s in seeds),
             check_choice(data.get("objective", "final_reward"), "tune.objective", OBJECTIVES),
             check_int(data.get("sampler_seed", 0), "tune.sampler_seed", minimum=0, maximum=MAX_SEED), tuple(_flatten(data.get("set", {}))),
             tuple(_dimension(k, v) for k, v in _space_items(space)), check_bool(pr.get("enabled", True), "tune.pruning.enabled"),
             check_int(pr.get("warmup_episodes", 10), "tune.pruning.warmup_episodes", minimum=0),
             check_int(pr.get("startup_trials", 5), "tune.pruning.startup_trials", minimum=0), data)
    base = {d.key: (d.choices[0] if d.choices else d.low) for d in t.space}
    probes = [("the low corner", base), ("the high corner", {d.key: (d.choices[0] if d.choices else d.high) for d in t.space})]
    probes += [(f"{d.key} = {c!r}", {**base, d.key: c}) for d in t.space if d.choices for c in d.choices[1:]]
    for where, params in probes:
        try:
            resolve(t.table(params, t.seeds[0]))
        except ConfigError as exc:
            raise ConfigError(f"tune.space: at {where} {params}: {exc}") from None
    return t


def load_tune(path: str | Path) -> Tune:
    data = read_toml_file(path, "TUNE")
    return tune_from_dict(data, str(Path(path)))


def _value(run_dir: Path, objective: str) -> float:
    run = open_run(run_dir)
    return {"final_reward": run.final["final"]["reward"], "final_speed_m_s": run.final["final"]["speed_m_s"],
            "best_reward": run.best["reward"]}[objective]


def _run_dir(root: Path, number: int, seed: int) -> Path:
    return root / "trials" / f"{number:04d}_seed={seed}"


def _fresh_dir(root: Path, number: int, seed: int) -> Path:
    """A trial's run directory, emptied: trial numbers are never reused, so one already there is
    what a journal record lost to a kill left behind."""
    d = _run_dir(root, number, seed)
    shutil.rmtree(d, ignore_errors=True)
    return d


def _train_trial(tune: Tune, root: Path, threads: int, trial, params: dict, stop: threading.Event) -> float:
    """Train the trial's settings once per seed (pruned on the first seed's learning curve); its
    value is the mean objective. ``stop`` set: the training ends after its episode (Ctrl-C)."""
    values = []
    for i, seed in enumerate(tune.seeds):
        cfg = resolve(tune.table(params, seed))
        cfg = replace(cfg, sim=replace(cfg.sim, threads=threads))

        def report(p: dict, first: bool = i == 0) -> None:
            if stop.is_set():
                raise KeyboardInterrupt
            if first and tune.pruning:  # the learning curve of the first seed decides
                trial.report(p["reward_mean"], p["episode"])
                if trial.should_prune():
                    raise optuna.TrialPruned(f"pruned at episode {p['episode']}")

        d = _fresh_dir(root, trial.number, seed)
        train(cfg, d, progress=report)
        values.append(_value(d, tune.objective))
    return float(sum(values) / len(values))


def _ray_trial(tune: Tune, root: Path, trial, params: dict) -> float:
    """One trial as a Ray task per seed (no pruning: the curve arrives when the task is done)."""
    task = ray.remote(num_cpus=1)(run_point)
    refs = [task.remote(tune.table(params, s), str(_fresh_dir(root, trial.number, s).resolve()), 1) for s in tune.seeds]
    try:
        ray.get(refs)
    except BaseException:
        for r in refs:
            ray.cancel(r, force=True)
        raise
    vals = [_value(_run_dir(root, trial.number, s), tune.objective) for s in tune.seeds]
    return float(sum(vals) / len(vals))


def _interrupted(t) -> bool:
    """A trial that did not end by itself: killed (left running) or stopped by Ctrl-C."""
    return t.state == optuna.trial.TrialState.FAIL and "error" not in t.user_attrs


def _requeue(study) -> None:
    """Close the trials a killed search left running and queue each interrupted trial's settings
    once more, unless a later trial already reruns them."""
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    trials = study.get_trials(deepcopy=False)
    for t in trials:
        origin = t.user_attrs.get("rerun_of", t.number)
        if _interrupted(t) and not any(u.number > t.number and u.user_attrs.get("rerun_of") == origin for u in trials):
            study.enqueue_trial(t.params, user_attrs={"rerun_of": origin})


def _drop_partial_record(journal: Path) -> None:
    """Cut a last journal line that a kill left half-written (never acknowledged, and a record
    appended after it would make the journal unreadable)."""
    if not journal.is_file():
        return
    with journal.open("rb+") as fh:
        data = fh.read()
        if data and not data.endswith(b"\n"):
            fh.truncate(data.rfind(b"\n") + 1)


def _study(tune: Tune, root: Path):
    """The study in ``root/study.log`` (created or continued); a damaged journal is one line."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    pruner = (optuna.pruners.MedianPruner(n_startup_trials=tune.startup_trials, n_warmup_steps=tune.warmup_episodes)
              if tune.pruning else optuna.pruners.NopPruner())
    journal = root / "study.log"
    _drop_partial_record(journal)
    try:
        storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(journal)))
        study = optuna.create_study(study_name=tune.name, storage=storage, direction="maximize", load_if_exists=True,
                                    sampler=optuna.samplers.TPESampler(seed=tune.sampler_seed), pruner=pruner)
        study.get_trials(deepcopy=False)
    except (ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError, RuntimeError) as exc:
        raise ConfigError(f"--out: {journal}: not a readable Optuna journal ({exc.__class__.__name__}: "
                          f"{str(exc).splitlines()[0] if str(exc) else exc!r})") from None
    return study


def _counted(study) -> list:
    """The study's trials but the interrupted ones (their reruns stand in for them)."""
    return [t for t in study.get_trials(deepcopy=False) if not _interrupted(t)]


def _ask(study, tune: Tune) -> tuple[Any, dict]:
    """(trial, settings) of the next trial. TPE is seeded by the sampler seed and the trial's place
    in the search (interrupted trials take none), so a resumed study asks what an uninterrupted one
    would have; a queued rerun keeps its settings."""
    k = sum(t.state != optuna.trial.TrialState.WAITING for t in _counted(study))  # a queued rerun keeps its place
    seed = int(np.random.SeedSequence([tune.sampler_seed, k]).generate_state(1)[0])
    study.sampler = optuna.samplers.TPESampler(seed=seed)
    trial = study.ask()
    return trial, {d.key: d.suggest(trial) for d in tune.space}


def _tell(study, trial, run, progress, stop: threading.Event) -> None:
    """Run ``run()`` for ``trial`` and record how it ended; Ctrl-C (or a kill of a sibling) leaves
    it interrupted, to be rerun when the study continues."""
    try:
        value = run()
    except optuna.TrialPruned as exc:
        study.tell(trial, state=optuna.trial.TrialState.PRUNED)
        progress(trial.number, f"{exc}")
    except ConfigError as exc:  # a combination the space allows but the trainer refuses fails that trial
        trial.set_user_attr("error", str(exc))
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
        progress(trial.number, f"failed: {exc}")
    except (KeyboardInterrupt, Interrupted):
        stop.set()
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
        raise KeyboardInterrupt from None
    except BaseException:
        stop.set()
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
        raise
    else:
        study.tell(trial, value)
        progress(trial.number, f"value {value:.6g}")


def _search(study, tune: Tune, root: Path, backend: str, workers: int, progress) -> None:
    """Run the trials still missing, ``workers`` at a time (each batch asked in order before it
    runs, so the search does not depend on which trial finishes first)."""
    threads = max(1, (os.cpu_count() or 1) // workers)
    stop = threading.Event()
    while (n := tune.trials - len(_counted(study))) > 0:
        batch = [_ask(study, tune) for _ in range(min(workers, n))]
        jobs = [(lambda t=t, p=p: _ray_trial(tune, root, t, p)) if backend == "ray"
                else (lambda t=t, p=p: _train_trial(tune, root, threads, t, p, stop)) for t, p in batch]
        if len(batch) == 1:
            _tell(study, batch[0][0], jobs[0], progress, stop)
            continue
        with ThreadPoolExecutor(len(batch)) as pool:
            futures = [pool.submit(_tell, study, t, job, progress, stop) for (t, _), job in zip(batch, jobs)]
            try:
                for f in futures:
                    f.result()
            except BaseException:
                stop.set()  # the other trials of the batch end after their episode
                for f in futures:
                    f.exception()
                for (t, _), f in zip(batch, futures):
                    if study.get_trials(deepcopy=False)[t.number].state == optuna.trial.TrialState.RUNNING:
                        study.tell(t, state=optuna.trial.TrialState.FAIL)
                raise


def _outputs(study, tune: Tune, root: Path) -> dict[str, Any]:
    counted = _counted(study)
    done = [t for t in counted if t.state == optuna.trial.TrialState.COMPLETE]
    if not done:
        raise ConfigError("mubot tune: no trial completed (all pruned or failed)")
    best = study.best_trial
    table = tune.table(best.params, tune.seeds[0])
    table["name"] = f"{tune.name}-best"
    table["description"] = (f"settings found by mubot tune ({len(counted)} trials, trial {best.number}: "
                            f"{tune.objective} {best.value:.6g})")
    write_atomic(root / "best.toml", "# mubot train best.toml reproduces the best trial (seed "
                 f"{tune.seeds[0]})\n" + tomli_w.dumps(plain(table)))
    buf = io.StringIO()
    keys = [d.key for d in tune.space]
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["trial", "state", *keys, tune.objective, "episodes_run", "rerun_of"])
    for t in study.trials:
        w.writerow([t.number, "interrupted" if _interrupted(t) else t.state.name.lower(), *(t.params.get(k) for k in keys),
                    "" if t.value is None else repr(t.value), max(t.intermediate_values, default=0),
                    t.user_attrs.get("rerun_of", "")])
    write_atomic(root / "trials.csv", buf.getvalue())
    importance = optuna.importance.get_param_importances(study) if len(done) > 1 and len(keys) > 1 else {k: 1.0 for k in keys}
    _figure(study, tune, importance, root / "importance.png")
    return {"best_value": best.value, "best_trial": best.number, "best_params": best.params, "importance": importance,
            "trials": len(counted), "completed": len(done),
            "pruned": sum(t.state == optuna.trial.TrialState.PRUNED for t in counted),
            "interrupted": len(study.trials) - len(counted)}


def _figure(study, tune: Tune, importance: dict[str, float], path: Path) -> None:
    """Importance of each setting (left) and each completed trial's settings against its value,
    as parallel coordinates on [0, 1] (right)."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 3.8))
    names = list(importance)
    a.barh(names[::-1], [importance[n] for n in names][::-1])
    a.set_xlabel("importance (PED-ANOVA)")
    done = [t for t in study.trials if t.value is not None]
    vals = [t.value for t in done]
    lo, hi = min(vals), max(vals)
    cmap = plt.get_cmap("viridis")
    for t in done:
        ys = [_unit(d, t.params[d.key]) for d in tune.space]
        b.plot(range(len(ys)), ys, color=cmap((t.value - lo) / (hi - lo) if hi > lo else 1.0), alpha=0.8, lw=1)
    b.set_xticks(range(len(tune.space)), [d.key for d in tune.space], rotation=15, fontsize=8)
    b.set_ylabel("setting (0 = low, 1 = high)")
    b.set_title(f"trials coloured by {tune.objective} ({lo:.3g} … {hi:.3g})", fontsize=9)
    fig.tight_layout()
    save(fig, path)


def _unit(d: Dimension, v: Any) -> float:
    if d.choices is not None:
        return d.choices.index(v) / max(1, len(d.choices) - 1)
    if d.log:
        return (math.log(v) - math.log(d.low)) / (math.log(d.high) - math.log(d.low))
    return (v - d.low) / (d.high - d.low)


def check_out(root: Path, tune: Tune) -> None:
    """Refuse, before anything is written, an ``--out`` that is not this search's study directory
    (a training run, a sweep, another search, a directory of the user's)."""
    if not root.exists():
        return
    if not root.is_dir():
        raise ConfigError(f"--out: {root} exists and is not a directory")
    for name, what in (("checkpoint.json", "a training run"), ("config.toml", "a training run"), ("sweep.toml", "a sweep")):
        if (root / name).exists():
            raise ConfigError(f"--out: {root} holds {what} ({name}); give the study a directory of its own")
    spec = root / "tune.toml"
    if spec.is_file():
        if read_toml_file(spec, "--out") != plain(tune.source):
            raise ConfigError(f"--out: {root} holds another search (its tune.toml differs)")
    elif any(p.name != ".lock" for p in root.iterdir()):
        raise ConfigError(f"--out: {root} exists and holds no study (no tune.toml); give an empty or new directory")
    _check_journal(root / "study.log")


def _check_journal(journal: Path) -> None:
    """Refuse a journal whose records are not JSON lines, reading it only (a half-written last
    line is a kill's, cut when the study opens)."""
    if not journal.is_file():
        return
    try:
        lines = journal.read_bytes().decode("utf-8").split("\n")[:-1]
        for line in lines:
            if not isinstance(json.loads(line), dict):
                raise ValueError("a record is not a JSON object")
    except (ValueError, OSError) as exc:
        raise ConfigError(f"--out: {journal}: not a readable Optuna journal ({exc.__class__.__name__}: "
                          f"{str(exc).splitlines()[0]})") from None


def run_tune(tune: Tune, out: str | Path, backend: str = "local", workers: int = 1, address: str = "",
             progress: Callable[[int, str], None] | None = None) -> dict:
    """Run the trials still missing from the study in ``out`` (trials a kill or Ctrl-C interrupted
    first, once each) and write best.toml, trials.csv and importance.png there;
    ``progress(trial number, outcome)`` after each trial."""
    root = Path(out)
    check_out(root, tune)
    if optuna is None:
        raise ConfigError(f"mubot tune: optuna is not installed; {EXTRA}")
    if backend == "ray":
        connect(address, num_cpus=workers, field="--backend ray")
    root.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with RunLock(root):
        write_atomic(root / "tune.toml", tomli_w.dumps(plain(tune.source)))
        study = _study(tune, root)
        _requeue(study)
        _search(study, tune, root, backend, workers, progress or (lambda n, outcome: None))
        res = _outputs(study, tune, root)
    return {"out": str(root), "backend": backend, "wall_s": time.perf_counter() - t0, **res,
            "best_toml": str(root / "best.toml"), "trials_csv": str(root / "trials.csv"), "figure": str(root / "importance.png")}
