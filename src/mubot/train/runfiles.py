"""One schema reader for a run directory's files, shared by ``--resume``, ``mubot report`` and
``mubot animate``: every file is checked for the keys and types the readers use before any of
them is used, so a damaged file is a one-line :class:`~mubot.errors.RunDirError` naming it, never
a traceback or a half-written report.

A run is *finished* when ``final.json`` (written last) and ``best.json`` exist for its configured
episode count (:func:`is_finished`); an unfinished (or interrupted)
one with at least one episode has ``checkpoint.json``, whose best rollouts and optimiser mean
stand in for them.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RunDirError
from ..optim import key_from_dict
from .config import TrainConfig
from .rundir import check_run_dir, load_run_config, read_json, read_metrics

__all__ = ["RunFiles", "open_run", "is_finished", "checked_checkpoint", "checked_pending", "checked_state"]

#: the metrics.csv columns the figures read
METRIC_COLUMNS = ("episode", "reward_mean", "reward_std", "speed_mean_m_s", "speed_best_m_s")
_SUMMARY_KEYS = ("speed_m_s", "power_per_actuator_w", "lateral_speed_m_s", "reward")


def _expect(obj: Any, where: str, kind: type | tuple, what: str) -> Any:
    if isinstance(obj, bool) and kind in (int, float, (int, float)):
        raise RunDirError(f"{where}: expected {what}, got {obj!r}")
    if not isinstance(obj, kind):
        raise RunDirError(f"{where}: expected {what}, got {type(obj).__name__}")
    return obj


def _key(obj: dict, key: str, where: str, kind: type | tuple, what: str) -> Any:
    if key not in obj:
        raise RunDirError(f"{where}: missing {key!r}")
    return _expect(obj[key], f"{where}: {key}", kind, what)


def _parameter_dict(obj: Any, where: str, names: list[str]) -> dict[str, float]:
    _expect(obj, where, dict, "a table of parameters")
    missing = [n for n in names if n not in obj]
    if missing:
        raise RunDirError(f"{where}: missing parameters {', '.join(missing)}")
    return {n: float(_expect(obj[n], f"{where}.{n}", (int, float), "a number")) for n in names}


def _parameter_list(obj: Any, where: str, d: int) -> list[float]:
    _expect(obj, where, list, f"a list of {d} numbers")
    if len(obj) != d:
        raise RunDirError(f"{where}: expected {d} values, got {len(obj)}")
    return [float(_expect(x, where, (int, float), "numbers")) for x in obj]


def checked_checkpoint(data: Any, where: str, d: int) -> dict:
    """checkpoint.json's content, its keys and types checked (``d``: the parameter count)."""
    _expect(data, where, dict, "a JSON object")
    done = _key(data, "episodes_done", where, int, "a whole number")
    if done < 1:
        raise RunDirError(f"{where}: episodes_done must be >= 1, got {done}")
    _key(data, "config_sha", where, str, "a string")
    _key(data, "state", where, dict, "the optimizer's state (an object)")
    _key(data, "rollouts_done", where, int, "a whole number")
    best = _key(data, "best", where, dict, "the best rollout so far (an object)")
    _key(best, "reward", f"{where}: best", (int, float), "a number")
    for k in ("speed_m_s", "fastest_m_s"):  # null where nobody measured them (rewards told from outside)
        _key(best, k, f"{where}: best", (int, float, type(None)), "a number or null")
    _parameter_list(_key(best, "parameters", f"{where}: best", list, "a list"), f"{where}: best.parameters", d)
    last = _key(best, "last_episode", f"{where}: best", dict, "an object")
    _parameter_list(_key(last, "parameters", f"{where}: best.last_episode", list, "a list"), f"{where}: best.last_episode.parameters", d)
    _key(last, "episode", f"{where}: best.last_episode", int, "a whole number")
    return data


def checked_pending(data: Any, where: str, d: int) -> dict:
    """pending.json's content (an external run's open batch), its keys and types checked."""
    _expect(data, where, dict, "a JSON object")
    if _key(data, "episode", where, int, "a whole number") < 1:
        raise RunDirError(f"{where}: episode must be >= 1, got {data['episode']}")
    X = _key(data, "X", where, list, "a list of parameter sets")
    if not X:
        raise RunDirError(f"{where}: X: no parameter sets")
    for j, x in enumerate(X):
        _parameter_list(x, f"{where}: X[{j}]", d)
    for k in ("asked", "rewards", "speeds", "powers"):
        values = _key(data, k, where, list, f"a list of {len(X)} values")
        if len(values) != len(X):
            raise RunDirError(f"{where}: {k}: expected {len(X)} values, got {len(values)}")
        kind = bool if k == "asked" else (int, float, type(None))
        for v in values:
            if (k == "asked") != isinstance(v, bool) or not isinstance(v, kind):
                raise RunDirError(f"{where}: {k}: expected {'true or false' if k == 'asked' else 'numbers or null'}, got {v!r}")
    for k in ("mu", "sigma"):
        _parameter_list(_key(data, k, where, list, "a list"), f"{where}: {k}", d)
    _key(data, "state", where, dict, "the optimizer's state (an object)")
    return data


def checked_state(cfg: TrainConfig, ck: dict, where: str):
    """(optimizer, state, key) of a checked checkpoint (or of ``pending.json``, which holds the
    same two entries): the optimizer's state read back, its mean and σ ``cfg.space.dim`` finite
    numbers, and the run's random stream. A checkpoint of the previous release kept the stream
    inside the state (``state.rng``): it is migrated; its pycma pickle (CMA-ES) is refused unread."""
    opt = cfg.make_optimizer()
    try:
        state = opt.state_from_dict(ck["state"])
        mean, std = opt.mean(state), opt.std(state)
        key = key_from_dict(ck["key"] if "key" in ck else ck["state"]["rng"])
    except RunDirError as exc:
        raise RunDirError(f"{where}: {exc}") from None
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        raise RunDirError(f"{where}: corrupt optimizer state ({exc.__class__.__name__}: {exc})") from None
    d = cfg.design.dim
    if np.shape(mean) != (d,) or np.shape(std) != (d,) or not (np.all(np.isfinite(mean)) and np.all(np.isfinite(std))):
        raise RunDirError(f"{where}: the optimizer state (mu, sigma) is not {d} finite parameters")
    return opt, state, key


def _checked_final(data: Any, where: str, names: list[str]) -> dict:
    _expect(data, where, dict, "a JSON object")
    for part in ("initial", "final"):
        block = _key(data, part, where, dict, "an object")
        _parameter_dict(block.get("parameters"), f"{where}: {part}.parameters", names)
        for k in _SUMMARY_KEYS:
            _key(block, k, f"{where}: {part}", (int, float), "a number")
    last = _key(data, "best_of_final_episode", where, dict, "an object")
    _parameter_dict(last.get("parameters"), f"{where}: best_of_final_episode.parameters", names)
    _key(last, "episode", f"{where}: best_of_final_episode", int, "a whole number")
    return data


def _checked_best(data: Any, where: str, names: list[str]) -> dict:
    _expect(data, where, dict, "a JSON object")
    _parameter_dict(data.get("parameters"), f"{where}: parameters", names)
    _key(data, "fastest_m_s", where, (int, float), "a number")
    return data


@dataclass
class RunFiles:
    """A run directory's files, checked."""

    path: Path
    cfg: TrainConfig
    metrics: dict[str, np.ndarray]
    checkpoint: dict | None
    final: dict | None
    best: dict | None
    meta: dict

    @property
    def finished(self) -> bool:
        """final.json (written last) exists for the configured episode count: a run extended by
        --resume is unfinished again until its new final.json."""
        return self.final is not None and self.best is not None and self.final.get("episodes") == self.cfg.episodes

    @property
    def episodes(self) -> int:
        return int(self.metrics["episode"].size)

    def parameters(self, which: str) -> tuple[dict[str, float], str]:
        """(parameters by name, label) of ``which`` (learned, best, best-final); an unfinished run
        answers from its checkpoint (the optimiser's current mean, the best rollouts so far)."""
        names = self.cfg.design.names
        if which not in ("learned", "best", "best-final"):
            raise ValueError(f"which: expected one of learned, best, best-final; got {which!r}")
        if self.finished:
            if which == "best":
                return _parameter_dict(self.best["parameters"], "best.json", names), "best rollout of the run"
            if which == "learned":
                return _parameter_dict(self.final["final"]["parameters"], "final.json", names), "learned mean parameters"
            last = self.final["best_of_final_episode"]
            return _parameter_dict(last["parameters"], "final.json", names), f"best rollout of episode {last['episode']}"
        ck = self.checkpoint
        ep = ck["episodes_done"]
        if which == "best":
            return dict(zip(names, ck["best"]["parameters"])), f"best rollout so far (after episode {ep})"
        if which == "best-final":
            last = ck["best"]["last_episode"]
            return dict(zip(names, last["parameters"])), f"best rollout of episode {last['episode']} (unfinished run)"
        opt, state, _ = checked_state(self.cfg, ck, f"{self.path}/checkpoint.json")
        return dict(zip(names, map(float, opt.mean(state)))), f"current mean (after episode {ep}, unfinished run)"


def is_finished(run_dir: str | Path) -> bool:
    """Whether the run in ``run_dir`` has finished (cheap: no other file is checked)."""
    d = Path(run_dir)
    try:
        final = read_json(d / "final.json")
        episodes = tomllib.loads((d / "config.toml").read_text(encoding="utf-8")).get("episodes")
    except (RunDirError, OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False
    return (d / "best.json").is_file() and isinstance(final, dict) and final.get("episodes") == episodes


def open_run(run_dir: str | Path) -> RunFiles:
    """The run directory's files, each checked (see the module docstring)."""
    d = check_run_dir(run_dir, require=("config.toml", "metrics.csv", "meta.json"))
    cfg = load_run_config(d)
    names = cfg.design.names
    metrics = read_metrics(d)
    missing = [c for c in (*METRIC_COLUMNS, *(f"mu_{n}" for n in names), *(f"sigma_{n}" for n in names)) if c not in metrics]
    if missing:
        raise RunDirError(f"{d}/metrics.csv: missing column {missing[0]!r}")
    meta = read_json(d / "meta.json")
    _expect(meta, f"{d}/meta.json", dict, "a JSON object")
    ck = final = best = None
    if (d / "checkpoint.json").is_file():
        ck = checked_checkpoint(read_json(d / "checkpoint.json"), f"{d}/checkpoint.json", len(names))
        checked_state(cfg, ck, f"{d}/checkpoint.json")
    if (d / "final.json").is_file() and (d / "best.json").is_file():
        final = _checked_final(read_json(d / "final.json"), f"{d}/final.json", names)
        best = _checked_best(read_json(d / "best.json"), f"{d}/best.json", names)
    if final is None and ck is None:
        raise RunDirError(f"{d}: no finished episode yet (no checkpoint.json)")
    return RunFiles(d, cfg, metrics, ck, final, best, meta)
