"""Learning from rewards measured outside the simulator (the physical robot): ask for a parameter
set, run it, tell its reward; the optimiser steps when a whole batch has been told.

The run directory is a training run's (config.toml, metrics.csv, checkpoint.json, meta.json, the
lock), so ``mubot report`` reads it; ``pending.json`` holds the batch being measured: its
parameter sets (the batch ``ask`` returned, given back to ``tell``), which were handed out, the
rewards told so far, and the optimiser's state and random stream after the ask. A reward for a set that was never asked is refused, and so is one told twice (the same
reward told again is no change: a command retried after a kill).

Every command is a sequence of whole-file replacements, each leaving the run in a state the next
command continues from, so ``kill -9`` at any point loses nothing told and files nothing twice:

- ``ask`` marks a set handed out only after its files exist and it was printed (``deliver``); a
  set killed before that is handed out again, the same set under the same id;
- ``tell`` records the reward (one write of ``pending.json``); when the batch is whole the step
  appends the episode to metrics.csv and writes checkpoint.json (the step's one commit), then
  removes ``pending.json``. A command finding a whole batch not yet stepped steps it first, and
  one finding the batch of an episode already checkpointed removes it.

With the simulator standing in for the robot, each told reward being what ``mubot train``
computes for that set, the run is the training run: same batches, same μ and σ, bit for bit
(tests/test_external.py; kills at every write: tests/test_faults.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, RunDirError, check_number
from ..optim import key_to_dict, new_key
from .config import TrainConfig
from .identity import check_identity, identity_fields
from .loop import _columns, _update_best, _versions, _written
from .rundir import MetricsLog, RunLock, check_run_dir, load_run_config, read_json, remove_temporaries, write_atomic, write_json
from .runfiles import checked_checkpoint, checked_pending, checked_state

__all__ = ["init_external", "ask", "tell", "MAX_MEASURED"]

PENDING = "pending.json"
#: the largest magnitude of a told reward, speed or power (their squares must stay finite)
MAX_MEASURED = 1e100


def init_external(cfg: TrainConfig, run_dir: str | Path) -> Path:
    """Create an external-reward run in ``run_dir`` (empty or new)."""
    d = Path(run_dir)
    if d.exists() and any(d.iterdir()):
        raise ConfigError(f"--out: {d} exists and is not empty")
    if cfg.design.body is not None:
        raise ConfigError("search.body: a body search needs the simulator (mubot train): one robot cannot be rebuilt "
                          "between measured rollouts; remove [search] body")
    cfg.make_optimizer()  # a refused optimiser (a missing extra, bad bounds) before any file
    with RunLock(d):
        write_atomic(d / "config.toml", cfg.to_toml())
        MetricsLog(d / "metrics.csv", _columns(cfg.space.names)).start()
        write_json(d / "meta.json", {"versions": _versions(), "seed": cfg.seed, "external": True,
                                     "sessions": [], "initial": {"parameters": cfg.space.as_dict(cfg.space.defaults())}})
    return d


@dataclass
class _Ext:
    """An external run as read under its lock: where it stands and its open batch (or None)."""

    d: Path
    cfg: TrainConfig
    opt: Any
    state: Any
    key: Any  # the run's random stream (the optimiser's samples)
    ck: dict | None
    done: int
    pending: dict | None = None

    @property
    def where(self) -> str:
        return f"{self.d}/{PENDING}"


def _load(d: Path) -> _Ext:
    """The run in ``d`` with an interrupted step finished and a stale batch removed."""
    check_run_dir(d, require=("config.toml", "meta.json"))
    meta = read_json(d / "meta.json")
    if not isinstance(meta, dict) or not meta.get("external"):
        raise RunDirError(f"{d}: not an external-reward run (make one with mubot learn init)")
    remove_temporaries(d, (PENDING, "checkpoint.json", "metrics.csv"))
    cfg = load_run_config(d)
    if (d / "checkpoint.json").is_file():
        ck = checked_checkpoint(read_json(d / "checkpoint.json"), f"{d}/checkpoint.json", cfg.space.dim)
        ck = check_identity(ck, cfg, f"{d}/checkpoint.json", written=_written(d))
        for k in ("speed_m_s", "fastest_m_s"):  # speeds nobody measured are null in JSON
            ck["best"][k] = math.nan if ck["best"][k] is None else ck["best"][k]
        opt, state, key = checked_state(cfg, ck, f"{d}/checkpoint.json")
        run = _Ext(d, cfg, opt, state, key, ck, ck["episodes_done"])
    else:
        opt, key = cfg.make_optimizer(), new_key(cfg.seed)
        run = _Ext(d, cfg, opt, opt.init(key), key, None, 0)
    if (d / PENDING).is_file():
        p = checked_pending(read_json(d / PENDING), run.where, cfg.space.dim)
        if p["episode"] == run.done and run.done > 0:  # stepped; killed before its removal
            (d / PENDING).unlink()
        elif p["episode"] != run.done + 1:
            raise RunDirError(f"{run.where}: the batch of episode {p['episode']}, but the run is at episode {run.done + 1}")
        else:
            if "identity" in p:
                check_identity(p, cfg, run.where)
            run.pending = p
            if all(r is not None for r in p["rewards"]):  # told whole; killed before the step
                _step(run)
    return run


def _new_batch(run: _Ext) -> dict:
    """Ask the optimiser for the next batch (written before any of it is handed out)."""
    opt, state = run.opt, run.state
    mu, sigma = opt.mean(state), opt.std(state)
    X, state_next = opt.ask(state, run.key)
    n = len(X)
    p = {"episode": run.done + 1, "X": np.asarray(X).tolist(), "asked": [False] * n, "rewards": [None] * n,
         "speeds": [None] * n, "powers": [None] * n, "mu": mu.tolist(), "sigma": sigma.tolist(),
         "replicate": opt.replicated(state, X) if hasattr(opt, "replicated") else [False] * n,  # BO's optimizer.replicates
         "state": opt.state_to_dict(state_next), "key": key_to_dict(run.key), "optimizer": run.cfg.optimizer_name,
         **identity_fields(run.cfg)}
    write_json(run.d / PENDING, p)
    return p


def _result(run: _Ext, i: int) -> dict[str, Any]:
    p = run.pending
    x = np.asarray(p["X"][i])
    return {"id": f"{p['episode']}-{i}", "episode": p["episode"], "rollout": i, "rollouts": len(p["X"]),
            "replicate": _replicate(p, i), "parameters": run.cfg.space.as_dict(x), "vector": x, "cfg": run.cfg}


def _replicate(p: dict, i: int) -> bool:
    """Whether set ``i`` of the batch re-measures the incumbent (batches of 0.2.0 have no flags)."""
    flags = p.get("replicate")
    return bool(flags[i]) if isinstance(flags, list) and i < len(flags) else False


def ask(run_dir: str | Path, deliver: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """The next parameter set to measure: {id, episode, rollout, parameters, ...}. ``deliver(set)``
    (the command's files and output) runs under the run's lock; the set counts as handed out
    only once it has returned."""
    d = Path(run_dir)
    with RunLock(d, create=False):
        run = _load(d)
        if run.done >= run.cfg.episodes:
            raise ConfigError(f"{d}: all {run.cfg.episodes} episodes are told; raise episodes in config.toml to go on")
        if run.pending is None:
            run.pending = _new_batch(run)
        p = run.pending
        free = [i for i, a in enumerate(p["asked"]) if not a]
        if not free:
            raise ConfigError(f"{d}: every set of episode {p['episode']} is out; tell the rewards of "
                              + ", ".join(_ids(p, _outstanding(run))) + " first")
        res = _result(run, free[0])
        if deliver is not None:
            deliver(res)
        p["asked"][free[0]] = True
        write_json(d / PENDING, p)
    return res


def _ids(p: dict, indices: list[int]) -> list[str]:
    return [f"{p['episode']}-{i}" for i in indices]


def _shown(run: _Ext, i: int) -> bool:
    """Whether set ``i`` of the open batch may have been shown: marked, or its files written by an
    ask killed before it could mark it (that ask printed it, or the next one prints it again)."""
    p = run.pending
    return p["asked"][i] or (run.d / "asks" / f"{p['episode']}-{i}").is_dir()


def _outstanding(run: _Ext) -> list[int]:
    return [i for i, r in enumerate(run.pending["rewards"]) if r is None and _shown(run, i)]


def _parse_id(ident: str) -> tuple[int, int]:
    try:
        ep, i = (int(v) for v in str(ident).split("-"))
    except ValueError:
        raise ConfigError(f"--id: expected EPISODE-ROLLOUT as printed by mubot ask (e.g. 3-0), got {ident!r}") from None
    return ep, i


def _which(run: _Ext, ident: str | None) -> int:
    """The rollout of the open batch a tell is for: ``ident``, or the one set that is out."""
    p = run.pending
    if ident is None:
        out = _outstanding(run)
        if len(out) > 1:
            raise ConfigError(f"--id: {len(out)} sets are out ({', '.join(_ids(p, out))}); say which with --id")
        if not out:
            raise ConfigError(f"{run.d}: no asked set is waiting; run mubot ask {run.d} first")
        return out[0]
    ep, i = _parse_id(ident)
    if ep != p["episode"] or not 0 <= i < len(p["X"]):
        raise ConfigError(f"--id: {ident} is not a set of the open episode {p['episode']}")
    if not _shown(run, i):
        raise ConfigError(f"--id: {ident} was never asked")
    return i


def _retried(run: _Ext, ident: str | None, told: tuple) -> dict[str, Any] | None:
    """The answer to a tell run again after a kill (the same values for a set already told, or,
    without --id and no set out, for the set told last), which changes nothing; other values for a
    told set are refused. None: not a retry."""
    last = (run.ck or {}).get("last_batch")
    for batch, stepped in ((run.pending, False), (last, True)):
        if batch is None:
            continue
        if ident is None:
            i = batch.get("last")
            if i is None or (run.pending is not None and _outstanding(run)):
                continue
        else:
            ep, i = _parse_id(ident)
            if ep != batch["episode"] or not 0 <= i < len(batch["rewards"]) or batch["rewards"][i] is None:
                continue
        before = (batch["rewards"][i], batch["speeds"][i], batch["powers"][i])
        if before != told:
            if ident is None:
                continue
            raise ConfigError(f"--id: {ident} was told already (reward {before[0]!r})")
        n = sum(r is not None for r in batch["rewards"])
        return {"id": f"{batch['episode']}-{i}", "episode": batch["episode"], "told": n, "rollouts": len(batch["rewards"]),
                "stepped": stepped, "already": True}
    return None


def _measured(value: float | None, field: str) -> float | None:
    return None if value is None else check_number(value, field, minimum=-MAX_MEASURED, maximum=MAX_MEASURED)


def tell(run_dir: str | Path, reward: float, speed: float | None = None, power: float | None = None,
         ident: str | None = None) -> dict[str, Any]:
    """Record the measured reward (speed m/s and power per actuator W if known) of an asked set
    (``ident``; default the one set that is out); steps the optimiser when the batch is whole."""
    d = Path(run_dir)
    told = (_measured(reward, "--reward"), _measured(speed, "--speed"), _measured(power, "--power"))
    with RunLock(d, create=False):
        run = _load(d)
        again = _retried(run, ident, told)
        if again is not None:
            return again
        if run.pending is None:
            raise ConfigError(f"{d}: nothing was asked; run mubot ask {d} first")
        p = run.pending
        i = _which(run, ident)
        ident = f"{p['episode']}-{i}"
        p["asked"][i], p["last"] = True, i
        p["rewards"][i], p["speeds"][i], p["powers"][i] = told
        write_json(d / PENDING, p)  # the observation is recorded: everything after is recoverable
        if any(r is None for r in p["rewards"]):
            return {"id": ident, "episode": p["episode"], "told": sum(r is not None for r in p["rewards"]),
                    "rollouts": len(p["X"]), "replicate": _replicate(p, i), "stepped": False}
        return {"id": ident, "replicate": _replicate(p, i), **_step(run)}


def _nan(values: list) -> np.ndarray:
    return np.array([math.nan if v is None else float(v) for v in values])


def _row(run: _Ext, r: np.ndarray, v: np.ndarray, pw: np.ndarray, best: dict) -> dict[str, Any]:
    p, names = run.pending, run.cfg.space.names
    nanmax = (lambda a: float(np.nanmax(a)) if np.isfinite(a).any() else math.nan)
    row = {"episode": run.done + 1, "rollouts": len(r), "reward_mean": r.mean(), "reward_std": r.std(), "reward_min": r.min(),
           "reward_max": r.max(), "speed_mean_m_s": float(np.mean(v)), "speed_best_m_s": nanmax(v),
           "power_mean_w": float(np.mean(pw)), "lateral_mean_m_s": math.nan, "diverged": 0, "mean_params_reward": math.nan,
           "mean_params_speed_m_s": math.nan, "mean_params_power_w": math.nan, "best_so_far_reward": best["reward"],
           "best_so_far_speed_m_s": best["speed_m_s"]}
    row.update({f"mu_{n}": x for n, x in zip(names, p["mu"])})
    row.update({f"sigma_{n}": x for n, x in zip(names, p["sigma"])})
    return row


def _step(run: _Ext) -> dict[str, Any]:
    """The batch is whole: tell the optimiser, log the episode, checkpoint (the commit), close
    the batch; ``run`` moves on to the next episode."""
    d, cfg, opt, p, ck, done = run.d, run.cfg, run.opt, run.pending, run.ck, run.done
    X, r = np.asarray(p["X"]), np.asarray(p["rewards"], dtype=float)
    v, pw = _nan(p["speeds"]), _nan(p["powers"])
    _, asked, key = checked_state(cfg, p, run.where)
    state = opt.tell(asked, X, r)
    m = {"mean_forward_speed_m_s": v, "diverged": np.zeros(len(r), dtype=bool)}
    best = _update_best(ck["best"] if ck else None, done, r, X, m)
    metrics = MetricsLog(d / "metrics.csv", _columns(cfg.space.names))
    metrics.start(keep_rows=done)
    metrics.append(_row(run, r, v, pw, best))
    rollouts = (ck["rollouts_done"] if ck else 0) + len(r)
    last = {"episode": done + 1, "last": p.get("last"), **{k: p[k] for k in ("rewards", "speeds", "powers")}}
    run.ck = {"episodes_done": done + 1, "rollouts_done": rollouts, **identity_fields(cfg), "state": opt.state_to_dict(state),
              "key": key_to_dict(key), "best": best, "last_batch": last}
    write_json(d / "checkpoint.json", run.ck)
    (d / PENDING).unlink()
    run.state, run.key, run.done, run.pending = state, key, done + 1, None
    return {"episode": done + 1, "told": len(r), "rollouts": len(r), "stepped": True, "reward_mean": float(r.mean()),
            "best_reward": best["reward"], "mean": cfg.space.as_dict(opt.mean(state))}
