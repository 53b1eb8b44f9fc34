"""The run directory of a training run: what is in it, written atomically, read back checked.

    config.toml       the fully resolved configuration (robot and CPG inline): reruns the run
    metrics.csv       one row per episode: reward mean/std/min/max, speeds, power, μ and σ of
                      every parameter (no wall-clock column: two runs compare byte for byte)
    checkpoint.json   optimizer state, best-so-far and row count after the last finished episode
    best.json         the best rollout's parameters and its evaluation
    voltages.csv      that controller's joint voltages at the control rate (20 Hz), for the robot
    final.json        the learned mean parameters and their evaluation, beside the initial ones
    cpg_learned.toml  the CPG with the learned means: ``mubot simulate --cpg run/cpg_learned.toml``
    meta.json         versions, seed, wall times (the only file that differs between reruns)
    train.log         diverged rollouts and interruptions, one line each
"""

from __future__ import annotations

import csv
import fcntl
import io
import json
import os
import shutil
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from ..cpg import MODES
from ..errors import ConfigError, RunDirError, check_choice, check_number
from ..outputs import umask
from ..plain import plain
from .config import resolve

__all__ = ["FILES", "WHICH", "RunLock", "remove_temporaries", "write_atomic", "write_json", "read_json", "MetricsLog", "check_run_dir", "read_metrics",
           "load_run_config", "run_cpg_settings"]

FILES = ("config.toml", "metrics.csv", "checkpoint.json", "best.json", "voltages.csv", "final.json", "meta.json")


#: the mode of files written atomically: what open() would give under this process's umask
#: (mkstemp's own 0600 would make run files private where every other file is not)
FILE_MODE = 0o666 & ~umask()


def write_atomic(path: Path, text: str) -> None:
    """Replace ``path`` with ``text`` in one step (temporary file + rename)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def remove_temporaries(run_dir: Path, names: tuple[str, ...], folders: tuple[str, ...] = ("asks",)) -> None:
    """Remove what a killed writer left half-made: the temporary siblings of ``names``
    (:func:`write_atomic`'s) and the hidden temporary directories inside ``folders`` (those of
    :func:`mubot.outputs.atomic_dir`). Call it holding the run's lock."""
    d = Path(run_dir)
    for name in names:
        for tmp in d.glob(f".{name}.*"):
            tmp.unlink(missing_ok=True)
    for folder in folders:
        for tmp in (d / folder).glob(".*"):
            if tmp.is_dir():
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                tmp.unlink(missing_ok=True)


class RunLock:
    """An exclusive lock on a run directory (``.lock`` inside it, ``fcntl.flock``), held while a
    process writes the run: a second writer is refused in one line, not interleaved."""

    def __init__(self, run_dir: Path, create: bool = True):
        self.path = Path(run_dir) / ".lock"
        self.create = create
        self._fh = None

    def __enter__(self) -> "RunLock":
        if not self.create and not self.path.parent.is_dir():  # nothing made where no run is
            raise RunDirError(f"run directory {str(self.path.parent)!r} not found")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(self.path, "a+", encoding="utf-8")
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            pid = fh.read().strip() or "?"
            fh.close()
            raise RunDirError(f"{self.path.parent}: being written by another mubot process (pid {pid}); "
                              f"wait for it to finish") from None
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        self._fh = fh
        return self

    def __exit__(self, *exc) -> None:
        if self._fh is not None:
            fcntl.flock(self._fh.fileno(), fcntl.LOCK_UN)
            self._fh.close()
            self._fh = None


def write_json(path: Path, data: dict) -> None:
    write_atomic(path, json.dumps(plain(data), indent=2, sort_keys=False) + "\n")


def read_json(path: Path) -> dict:
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RunDirError(f"{path}: missing") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RunDirError(f"{path}: corrupt JSON ({exc.__class__.__name__}: {exc})") from None
    except OSError as exc:
        raise RunDirError(f"{path}: cannot read ({exc.strerror or exc})") from None


class MetricsLog:
    """metrics.csv: appends rows, formatted exactly (``repr`` of floats) so reruns match."""

    def __init__(self, path: Path, columns: list[str]):
        self.path = Path(path)
        self.columns = columns

    def start(self, keep_rows: int = 0) -> None:
        """Header only, or keep the first ``keep_rows`` rows (resume after a checkpoint)."""
        rows = []
        if keep_rows:
            try:
                with self.path.open(newline="", encoding="utf-8") as fh:
                    reader = csv.reader(fh)
                    header = next(reader, None)
                    if header is None:
                        raise RunDirError(f"{self.path}: empty (no header row)")
                    if header != self.columns:
                        raise RunDirError(f"{self.path}: columns differ from this configuration's")
                    rows = [r for _, r in zip(range(keep_rows), reader)]
            except FileNotFoundError:
                raise RunDirError(f"{self.path}: missing") from None
            except (UnicodeDecodeError, csv.Error) as exc:
                raise RunDirError(f"{self.path}: corrupt CSV ({exc.__class__.__name__}: {exc})") from None
            if any(len(r) != len(self.columns) for r in rows):
                raise RunDirError(f"{self.path}: a row does not match the header")
            if len(rows) != keep_rows:
                raise RunDirError(f"{self.path}: {len(rows)} rows, the checkpoint expects {keep_rows}")
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.columns)
        w.writerows(rows)
        write_atomic(self.path, buf.getvalue())

    def append(self, row: dict[str, Any]) -> None:
        vals = []
        for c in self.columns:
            v = row[c]
            vals.append(repr(float(v)) if isinstance(v, (float, np.floating)) else str(v))
        with self.path.open("a", encoding="utf-8", newline="") as fh:
            fh.write(",".join(vals) + "\n")
            fh.flush()
            os.fsync(fh.fileno())


def read_metrics(run_dir: str | Path) -> dict[str, np.ndarray]:
    """Columns of metrics.csv as float arrays (checked)."""
    path = Path(run_dir) / "metrics.csv"
    if not path.is_file():
        raise RunDirError(f"{path}: missing")
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
        if not rows:
            raise RunDirError(f"{path}: empty (no header row)")
        header, data = rows[0], rows[1:]
        arr = np.array([[float(x) for x in r] for r in data if r], dtype=float)
    except (IndexError, ValueError, csv.Error) as exc:
        raise RunDirError(f"{path}: corrupt CSV ({exc})") from None
    if arr.size == 0:
        raise RunDirError(f"{path}: no episodes")
    if arr.shape[1] != len(header):
        raise RunDirError(f"{path}: rows do not match the header")
    return {h: arr[:, i] for i, h in enumerate(header)}


def check_run_dir(run_dir: str | Path, require: tuple[str, ...] = FILES) -> Path:
    """A training run directory with every file in ``require``, each readable."""
    d = Path(run_dir)
    if not d.is_dir():
        raise RunDirError(f"run directory {str(d)!r} not found")
    for name in require:
        p = d / name
        if not p.is_file():
            raise RunDirError(f"{p}: missing (not a complete mubot training run)")
        if name.endswith(".json"):
            read_json(p)
        elif name.endswith(".toml"):
            try:
                tomllib.loads(p.read_text(encoding="utf-8"))
            except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
                raise RunDirError(f"{p}: corrupt TOML ({exc})") from None
        elif name == "metrics.csv":
            read_metrics(d)
    return d


#: which parameters of a run to look at: the final mean, the best rollout of the run, the best of its final episode
WHICH = ("learned", "best", "best-final")


def load_run_config(run_dir: str | Path):
    """The resolved :class:`~mubot.train.config.TrainConfig` of a run directory (its config.toml)."""
    d = check_run_dir(run_dir, require=("config.toml",))
    try:
        return resolve(tomllib.loads((d / "config.toml").read_text(encoding="utf-8")))
    except RunDirError:
        raise
    except ConfigError as exc:  # a config.toml that no longer validates
        raise RunDirError(f"{d}/config.toml: not a valid training configuration ({exc})") from None


def run_cpg_settings(cpg: str | Path) -> dict[str, Any] | None:
    """``{"mode", "control_rate_hz", "ramp_s"}`` of the training run whose ``config.toml`` lies
    beside the CPG file ``cpg`` (a run's ``cpg_best.toml`` or ``cpg_learned.toml``; ``ramp_s``: its
    ``[evaluation]`` soft start, s), or None when there is no such run (a preset, or a file
    elsewhere): how ``mubot simulate --cpg`` reruns that run's rollouts."""
    path = Path(cpg)
    if path.suffix != ".toml" or not path.is_file() or not (path.parent / "config.toml").is_file():
        return None
    where = path.parent / "config.toml"
    try:
        table = tomllib.loads(where.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise RunDirError(f"{where}: corrupt TOML ({exc})") from None
    if "episodes" not in table or "optimizer" not in table:
        return None  # a config.toml of something else, not a training run
    mode = check_choice(table.get("mode", "in-loop"), f"{where}: mode", MODES)
    rate = check_number(table.get("control_rate_hz", 20.0), f"{where}: control_rate_hz", minimum=0.0, strict_min=True)
    ev = table.get("evaluation", {})
    ramp = check_number(ev.get("ramp_s", 0.0) if isinstance(ev, dict) else 0.0, f"{where}: evaluation.ramp_s", minimum=0.0)
    return {"mode": mode, "control_rate_hz": rate, "ramp_s": ramp}
