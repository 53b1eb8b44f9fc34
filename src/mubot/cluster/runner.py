"""Running a sweep: each point an ordinary training run directory under ``DIR/runs/``, on a local
process pool or as Ray tasks, then ``DIR/summary.csv`` and ``DIR/report.html``.

A point's numbers do not depend on where it ran (each training is deterministic in its seed and
its rollouts do not depend on the thread count), so both backends give the same summary but for
the wall times. ``resume`` skips finished runs and resumes interrupted ones from their checkpoints.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

import tomli_w

from ..errors import ConfigError
from ..plain import plain
from ..presets import read_toml_file
from ..train.config import resolve
from ..train.rundir import RunLock, write_atomic
from ..train.runfiles import is_finished
from .actors import train
from .ray_support import connect, ray
from .summary import write_summary
from .sweep import Point, Sweep

__all__ = ["run_sweep", "BACKENDS"]

BACKENDS = ("local", "ray")


def run_point(table: dict, run_dir: str, threads: int) -> str:
    """Train one point into ``run_dir`` (resuming what is there); a worker's job."""
    cfg = resolve(table)
    cfg = replace(cfg, sim=replace(cfg.sim, threads=threads))
    train(cfg, run_dir, resume=True)
    return run_dir


def _watch_parent(parent: int) -> None:
    """End this worker when the sweep's main process is gone (kill -9 leaves no one to stop the
    pool): a daemon thread polls the parent's pid twice a second."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="mubot-parent-watch", daemon=True).start()


def check_resume(out: Path, sweep: Sweep) -> None:
    """Refuse, before anything is written, an ``out`` that does not hold this sweep."""
    spec = out / "sweep.toml"
    if not out.is_dir():
        raise ConfigError(f"--resume: {out} does not exist (start the sweep without --resume)")
    if not spec.is_file():
        raise ConfigError(f"--resume: {out} holds no sweep (no sweep.toml)")
    if read_toml_file(spec, "--resume") != plain(sweep.source):
        raise ConfigError(f"--resume: {out} was made by another sweep file than this one")


def _prepare(sweep: Sweep, out: Path, resume: bool) -> None:
    if resume:
        check_resume(out, sweep)
        return
    (out / "runs").mkdir(parents=True, exist_ok=True)
    write_atomic(out / "sweep.toml", tomli_w.dumps(plain(sweep.source)))


def _local(jobs: list[tuple[Point, Path]], workers: int, done: Callable[[Point], None]) -> None:
    threads = max(1, (os.cpu_count() or 1) // workers)
    # spawn, not fork: a forked child of a process that ran Numba's threads can deadlock
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"), initializer=_watch_parent,
                             initargs=(os.getpid(),)) as pool:
        futures = {pool.submit(run_point, p.table, str(d), threads): p for p, d in jobs}
        try:
            for f in as_completed(futures):
                f.result()
                done(futures[f])
        except BaseException:
            for f in futures:
                f.cancel()
            raise


def _ray(jobs: list[tuple[Point, Path]], workers: int, address: str, done: Callable[[Point], None]) -> None:
    task = ray.remote(num_cpus=1)(run_point)
    refs = {task.remote(p.table, str(d.resolve()), 1): p for p, d in jobs}
    pending = list(refs)
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            ray.get(ready[0])
            done(refs[ready[0]])
    except BaseException:
        for r in pending:
            ray.cancel(r, force=True)
        raise


def run_sweep(sweep: Sweep, out: str | Path, backend: str = "local", workers: int | None = None, address: str = "",
              resume: bool = False, progress: Callable[[int, int], None] | None = None) -> dict:
    """Run every point of ``sweep`` not yet finished into ``out`` and summarise them all."""
    if backend not in BACKENDS:
        raise ConfigError(f"--backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
    workers = workers or os.cpu_count() or 1
    points = sweep.points()
    out = Path(out)
    t0 = time.perf_counter()
    if resume:
        check_resume(out, sweep)  # a missing or foreign directory is refused before the lock is made in it
    if backend == "ray":  # an unreachable cluster is refused before anything is written
        connect(address, num_cpus=workers, field="--backend ray")
    out.mkdir(parents=True, exist_ok=True)
    with RunLock(out):
        _prepare(sweep, out, resume)
        runs = [(p, out / "runs" / p.name) for p in points]
        jobs = [(p, d) for p, d in runs if not is_finished(d)]
        count = [len(runs) - len(jobs)]

        def done(_: Point) -> None:
            count[0] += 1
            if progress:
                progress(count[0], len(runs))

        if jobs:
            (_local(jobs, min(workers, len(jobs)), done) if backend == "local"
             else _ray(jobs, workers, address, done))
        files = write_summary(sweep, out, runs)
    return {"out": str(out), "runs": len(runs), "ran": len(jobs), "skipped": len(runs) - len(jobs),
            "backend": backend, "workers": workers, "wall_s": time.perf_counter() - t0, **files}
