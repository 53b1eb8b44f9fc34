"""Learning from rewards measured outside the simulator (the physical robot): ask for a parameter
set, run it, tell its reward; the optimiser steps when a whole batch has been told.

The run directory is a training run's (config.toml, metrics.csv, checkpoint.json, meta.json, the
lock), so ``mubot report`` reads it; ``pending.json`` holds the batch being measured: its
parameter sets (the batch ``ask`` returned, given back to ``tell``), which were handed out, the
rewards told so far, and the optimiser's state and random stream after the ask. A reward for a set that was never asked is refused, and so is one told twice.

With the simulator standing in for the robot, each told reward being what ``mubot train``
computes for that set, the run is the training run: same batches, same μ and σ, bit for bit
(tests/test_external.py).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, RunDirError, check_number
from ..optim import key_to_dict, new_key
from .config import TrainConfig
from .identity import check_identity, identity_fields
from .loop import _columns, _update_best, _versions, _written
from .rundir import MetricsLog, RunLock, check_run_dir, load_run_config, read_json, write_atomic, write_json
from .runfiles import checked_checkpoint, checked_state

__all__ = ["init_external", "ask", "tell"]

PENDING = "pending.json"


def init_external(cfg: TrainConfig, run_dir: str | Path) -> Path:
    """Create an external-reward run in ``run_dir`` (empty or new)."""
    d = Path(run_dir)
    if d.exists() and any(d.iterdir()):
        raise ConfigError(f"--out: {d} exists and is not empty")
    cfg.make_optimizer()  # a refused optimiser (a missing extra, bad bounds) before any file
    with RunLock(d):
        write_atomic(d / "config.toml", cfg.to_toml())
        MetricsLog(d / "metrics.csv", _columns(cfg.space.names)).start()
        write_json(d / "meta.json", {"versions": _versions(), "seed": cfg.seed, "external": True,
                                     "sessions": [], "initial": {"parameters": cfg.space.as_dict(cfg.space.defaults())}})
    return d


def _load(d: Path) -> tuple[TrainConfig, Any, Any, Any, dict | None, int]:
    """(config, optimiser, state, random stream, best so far, episodes done) of an external run."""
    check_run_dir(d, require=("config.toml", "meta.json"))
    meta = read_json(d / "meta.json")
    if not isinstance(meta, dict) or not meta.get("external"):
        raise RunDirError(f"{d}: not an external-reward run (make one with mubot learn init)")
    cfg = load_run_config(d)
    if (d / "checkpoint.json").is_file():
        ck = checked_checkpoint(read_json(d / "checkpoint.json"), f"{d}/checkpoint.json", cfg.space.dim)
        ck = check_identity(ck, cfg, f"{d}/checkpoint.json", written=_written(d))
        for k in ("speed_m_s", "fastest_m_s"):  # speeds nobody measured are null in JSON
            ck["best"][k] = math.nan if ck["best"][k] is None else ck["best"][k]
        opt, state, key = checked_state(cfg, ck, f"{d}/checkpoint.json")
        return cfg, opt, state, key, ck, ck["episodes_done"]
    opt = cfg.make_optimizer()
    key = new_key(cfg.seed)
    return cfg, opt, opt.init(key), key, None, 0


def _pending(d: Path, cfg: TrainConfig, opt, state, key, done: int) -> dict:
    """The batch being measured, asking the optimiser for a new one when none is open."""
    if (d / PENDING).is_file():
        p = read_json(d / PENDING)
        if not isinstance(p, dict) or p.get("episode") != done + 1 or len(p.get("X", [])) != len(p.get("rewards", [])):
            raise RunDirError(f"{d}/{PENDING}: does not belong to episode {done + 1} of this run")
        return p
    mu, sigma = opt.mean(state), opt.std(state)
    X, state_next = opt.ask(state, key)
    return {"episode": done + 1, "X": np.asarray(X).tolist(), "asked": [False] * len(X), "rewards": [None] * len(X),
            "speeds": [None] * len(X), "powers": [None] * len(X), "mu": mu.tolist(), "sigma": sigma.tolist(),
            "state": opt.state_to_dict(state_next), "key": key_to_dict(key)}


def ask(run_dir: str | Path) -> dict[str, Any]:
    """The next parameter set to measure: {id, episode, rollout, parameters, ...}."""
    d = Path(run_dir)
    with RunLock(d):
        cfg, opt, state, key, _, done = _load(d)
        if done >= cfg.episodes:
            raise ConfigError(f"{d}: all {cfg.episodes} episodes are told; raise episodes in config.toml to go on")
        p = _pending(d, cfg, opt, state, key, done)
        free = [i for i, a in enumerate(p["asked"]) if not a]
        if not free:
            waiting = [i for i, r in enumerate(p["rewards"]) if r is None]
            raise ConfigError(f"{d}: every set of episode {p['episode']} is out; tell the rewards of "
                              + ", ".join(f"{p['episode']}-{i}" for i in waiting) + " first")
        i = free[0]
        p["asked"][i] = True
        write_json(d / PENDING, p)
    x = np.asarray(p["X"][i])
    return {"id": f"{p['episode']}-{i}", "episode": p["episode"], "rollout": i, "rollouts": len(p["X"]),
            "parameters": cfg.space.as_dict(x), "vector": x, "cfg": cfg}


def _parse_id(ident: str, p: dict) -> int:
    try:
        ep, i = (int(v) for v in str(ident).split("-"))
    except ValueError:
        raise ConfigError(f"--id: expected EPISODE-ROLLOUT as printed by mubot ask (e.g. 3-0), got {ident!r}") from None
    if ep != p["episode"] or not 0 <= i < len(p["X"]):
        raise ConfigError(f"--id: {ident} is not a set of the open episode {p['episode']}")
    return i


def tell(run_dir: str | Path, reward: float, speed: float | None = None, power: float | None = None,
         ident: str | None = None) -> dict[str, Any]:
    """Record the measured reward (speed m/s and power per actuator W if known) of an asked set
    (``ident``; default the oldest asked and untold); steps the optimiser when the batch is whole."""
    d = Path(run_dir)
    reward = check_number(reward, "--reward")
    extra = {k: None if v is None else check_number(v, f"--{k}") for k, v in (("speed", speed), ("power", power))}
    with RunLock(d):
        cfg, opt, state, key, ck, done = _load(d)
        if not (d / PENDING).is_file():
            raise ConfigError(f"{d}: nothing was asked; run mubot ask {d} first")
        p = _pending(d, cfg, opt, state, key, done)
        waiting = [i for i, (a, r) in enumerate(zip(p["asked"], p["rewards"])) if a and r is None]
        i = waiting[0] if ident is None and waiting else (_parse_id(ident, p) if ident is not None else None)
        if i is None or not p["asked"][i]:
            raise ConfigError(f"--id: {p['episode']}-{i} was never asked" if i is not None else f"{d}: no asked set is waiting")
        if p["rewards"][i] is not None:
            raise ConfigError(f"--id: {p['episode']}-{i} was told already (reward {p['rewards'][i]!r})")
        p["rewards"][i], p["speeds"][i], p["powers"][i] = reward, extra["speed"], extra["power"]
        if any(r is None for r in p["rewards"]):
            write_json(d / PENDING, p)
            return {"id": f"{p['episode']}-{i}", "episode": p["episode"], "told": sum(r is not None for r in p["rewards"]),
                    "rollouts": len(p["X"]), "stepped": False}
        out = _step(d, cfg, opt, p, ck, done)
    return {"id": f"{p['episode']}-{i}", **out}


def _nan(values: list) -> np.ndarray:
    return np.array([math.nan if v is None else float(v) for v in values])


def _step(d: Path, cfg: TrainConfig, opt, p: dict, ck: dict | None, done: int) -> dict[str, Any]:
    """The batch is whole: tell the optimiser, log the episode, checkpoint, close the batch."""
    X, r = np.asarray(p["X"]), np.asarray(p["rewards"], dtype=float)
    v, pw = _nan(p["speeds"]), _nan(p["powers"])
    _, asked, key = checked_state(cfg, p, f"{d}/{PENDING}")
    state = opt.tell(asked, X, r)
    m = {"mean_forward_speed_m_s": v, "diverged": np.zeros(len(r), dtype=bool)}
    best = _update_best(ck["best"] if ck else None, done, r, X, m)
    nanmax = (lambda a: float(np.nanmax(a)) if np.isfinite(a).any() else math.nan)
    row = {"episode": done + 1, "rollouts": len(r), "reward_mean": r.mean(), "reward_std": r.std(), "reward_min": r.min(),
           "reward_max": r.max(), "speed_mean_m_s": float(np.mean(v)), "speed_best_m_s": nanmax(v),
           "power_mean_w": float(np.mean(pw)), "lateral_mean_m_s": math.nan, "diverged": 0, "mean_params_reward": math.nan,
           "mean_params_speed_m_s": math.nan, "mean_params_power_w": math.nan, "best_so_far_reward": best["reward"],
           "best_so_far_speed_m_s": best["speed_m_s"]}
    row.update({f"mu_{n}": x for n, x in zip(cfg.space.names, p["mu"])})
    row.update({f"sigma_{n}": x for n, x in zip(cfg.space.names, p["sigma"])})
    metrics = MetricsLog(d / "metrics.csv", _columns(cfg.space.names))
    metrics.start(keep_rows=done)
    metrics.append(row)
    rollouts = (ck["rollouts_done"] if ck else 0) + len(r)
    write_json(d / "checkpoint.json", {"episodes_done": done + 1, "rollouts_done": rollouts, **identity_fields(cfg),
                                       "state": opt.state_to_dict(state), "key": key_to_dict(key), "best": best})
    (d / PENDING).unlink()
    return {"episode": done + 1, "told": len(r), "rollouts": len(r), "stepped": True, "reward_mean": float(r.mean()),
            "best_reward": best["reward"], "mean": cfg.space.as_dict(opt.mean(state))}
