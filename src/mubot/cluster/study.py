"""Running a search (``mubot tune``): the study in ``DIR/study.log`` (Optuna's journal), its
trials trained here (threads, with pruning) or as Ray tasks, continued after a kill or Ctrl-C
(see :mod:`mubot.cluster.tune` for the file and the guarantees)."""

from __future__ import annotations

import json
import os
import shutil
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from ..errors import ConfigError
from ..plain import plain
from ..presets import read_toml_file
from ..train.config import resolve
from ..train.loop import Interrupted, train
from ..train.rundir import RunLock, write_atomic
from ..train.runfiles import open_run
from .ray_support import connect, ray
from .runner import run_point
from .study_outputs import counted, interrupted, write_outputs
from .tune import EXTRA, Tune

try:  # optional: pip install ".[cluster]"
    import optuna
except ImportError:  # pragma: no cover - depends on the environment
    optuna = None

__all__ = ["run_tune", "check_out"]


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

def _requeue(study) -> None:
    """Close the trials a killed search left running and queue each interrupted trial's settings
    once more, unless a later trial already reruns them."""
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    trials = study.get_trials(deepcopy=False)
    for t in trials:
        origin = t.user_attrs.get("rerun_of", t.number)
        if interrupted(t) and not any(u.number > t.number and u.user_attrs.get("rerun_of") == origin for u in trials):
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

def _ask(study, tune: Tune) -> tuple[Any, dict]:
    """(trial, settings) of the next trial. TPE is seeded by the sampler seed and the trial's place
    in the search (interrupted trials take none), so a resumed study asks what an uninterrupted one
    would have; a queued rerun keeps its settings."""
    k = sum(t.state != optuna.trial.TrialState.WAITING for t in counted(study))  # a queued rerun keeps its place
    seed = int(np.random.SeedSequence([tune.sampler_seed, k]).generate_state(1)[0])
    study.sampler = optuna.samplers.TPESampler(seed=seed)
    trial = study.ask()
    return trial, {d.key: d.suggest(trial) for d in tune.space}


def _by_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` was raised while a Ctrl-C was being handled: Optuna's journal lock, interrupted
    inside its release (pruning's ``trial.report`` takes it every episode), unlinks a file it never
    renamed and raises ``FileNotFoundError`` over the ``KeyboardInterrupt``."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, (KeyboardInterrupt, Interrupted)):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _interrupt(study, trial, stop: threading.Event) -> None:
    """Leave ``trial`` to be rerun when the study continues, and stop the search."""
    stop.set()
    try:
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
    except Exception:  # noqa: BLE001 - the journal busy or the interrupt inside it: the trial stays
        pass           # running, and the next run closes and reruns it all the same
    raise KeyboardInterrupt from None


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
    except BaseException as exc:
        if _by_interrupt(exc):  # Ctrl-C, a sibling's kill, or an error raised while handling one
            _interrupt(study, trial, stop)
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
    while (n := tune.trials - len(counted(study))) > 0:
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
        res = write_outputs(study, tune, root)
    return {"out": str(root), "backend": backend, "wall_s": time.perf_counter() - t0, **res,
            "best_toml": str(root / "best.toml"), "trials_csv": str(root / "trials.csv"), "figure": str(root / "importance.png")}
