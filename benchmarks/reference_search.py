"""The searches behind ``benchmarks/references.json`` (``python benchmarks/run.py references``):
a sine wave's grid and its CMA-ES refinement, CMA-ES in a CPG's parameter space, and the
re-simulation of every answer at a quarter of its time step.

A sine gait is V_k(t) = A sin(2π f t − (k − 1) lag), k = 1…4 (``mubot.sim.sine``; V, Hz, rad),
clipped by the actuator to ±15 V (``robot.v_max``) where A > 15 V. Speeds are the mean forward
head speed over the reward's window (trial 1: the final 3 s of 11 s, eq. 3.2; trial 2: the whole
20 s, eq. 5.1), m/s; rewards the task's preset (``mubot.rewards.REWARD_PRESETS``)."""

from __future__ import annotations

import math
import sys
from dataclasses import replace

import numpy as np

from mubot.cpg import cpg_controller
from mubot.optim import new_key
from mubot.optim.cmaes import CMAES, CMAESConfig
from mubot.rewards import REWARD_PRESETS, absolute_window
from mubot.sim import SimConfig, simulate, sine
from mubot.sim.controllers import matsuoka
from mubot.sim.kernel import CONTROLLER_H_LAMBDA
from mubot.train.config import apply_overrides, load_train_config, resolve
from mubot.train.loop import evaluate

ROBOT = "mubot-5"
#: task → rollout duration (s), as the thesis's trials (Tables 5-1, 5-2)
DURATION = {"thesis-trial1": 11.0, "thesis-trial2": 20.0}
#: the sine space's parameters and box: commanded amplitude up to 30 V (the actuator clips at
#: 15 V, so above it the wave is squarer), frequency up to 15 Hz, a head-to-tail lag
SINE_NAMES = ("amplitude_v", "frequency_hz", "lag_rad")
SINE_BOX = {"amplitude_v": (1.0, 30.0), "frequency_hz": (0.5, 15.0), "lag_rad": (0.0, np.pi)}
#: share of a box's width within which an optimum counts as on its bound
EDGE = 0.005


def sine_rollouts(params: np.ndarray, duration: float, dt: float):
    """Recordings (minimal, 10 Hz) of the sine gaits ``params`` (N, 3): A (V), f (Hz), lag (rad)."""
    p = np.atleast_2d(np.asarray(params, dtype=float))
    return simulate(ROBOT, sine(p[:, 0], p[:, 1], p[:, 2]), SimConfig(duration=duration, dt=dt, record_rate=10.0),
                    record="minimal")


def task_scores(rec, task: str) -> tuple[np.ndarray, np.ndarray]:
    """(reward, speed m/s) of each rollout of ``rec`` on ``task``, over the task's own
    ``DURATION[task]`` s (a longer recording is scored on its first part: the simulation is causal)."""
    reward, duration = REWARD_PRESETS[task], DURATION[task]
    cache: dict = {}

    def metrics_at(window):
        key = absolute_window(tuple(window), duration) if window else (0.0, duration)
        if key not in cache:
            cache[key] = rec.metrics(key)
        return cache[key]

    r = reward.evaluate(metrics_at, rec.robot.n_joints, rec.diverged)
    w = reward.window(duration) or (0.0, duration)
    return r, metrics_at(w)["mean_forward_speed_m_s"]


def sine_grid(amplitudes, frequencies, lags, dt: float) -> dict:
    """Every sine of the grid simulated once for the longest task; each task's best point."""
    A, f, lag = (np.ravel(x) for x in np.meshgrid(amplitudes, frequencies, lags, indexing="ij"))
    P = np.column_stack([A, f, lag])
    rec = sine_rollouts(P, max(DURATION.values()), dt)
    out = {"n": int(P.shape[0])}
    for task in DURATION:
        r, v = task_scores(rec, task)
        i = int(np.argmax(r))
        out[task] = {"x": P[i].tolist(), "reward": float(r[i]), "speed_m_s": float(v[i])}
    return out


def cmaes_search(objective, x0, lower, upper, popsize: int, generations: int, sigma0: float, seed: int = 0,
                 restarts: str = "none", label: str = "CMA-ES", budget: int | None = None) -> dict:
    """Maximise ``objective`` (N, d) → rewards (N,) with the project's CMA-ES (box-normalised)
    for ``generations`` generations, or until ``budget`` rollouts are spent where given (IPOP's
    restarts double the population); returns the best rollouts seen (``top``: up to 5, best first;
    the start and the final mean among them) and the final mean's reward."""
    opt = CMAES(CMAESConfig(popsize=popsize, sigma0=sigma0, restarts=restarts), np.asarray(x0, float), np.ones(len(x0)),
                np.asarray(lower, float), np.asarray(upper, float))
    key = new_key(seed)
    state = opt.init(key)
    start = np.asarray(x0, float)[None]
    seen_x, seen_r, n = [start], [np.asarray(objective(start), dtype=float)], 1
    for g in range(generations):
        if budget is not None and n >= budget:
            break
        X, state = opt.ask(state, key)
        r = np.asarray(objective(X), dtype=float)
        state = opt.tell(state, X, r)
        print(f"{label} generation {g + 1}/{generations}: best {r.max():.5g}", file=sys.stderr, flush=True)
        seen_x.append(X)
        seen_r.append(r)
        n += X.shape[0]
    mean = opt.mean(state)
    r_mean = float(np.asarray(objective(mean[None]))[0])
    X, r = np.vstack([*seen_x, mean[None]]), np.concatenate([*seen_r, [r_mean]])
    order = np.argsort(-r)[:5]
    return {"top": [{"x": X[i].tolist(), "reward": float(r[i])} for i in order], "rollouts": n + 1,
            "final_mean_reward": r_mean}


def sine_objective(task: str, dt: float):
    return lambda X: task_scores(sine_rollouts(X, DURATION[task], dt), task)[0]


def cpg_config(preset: str, sets: list[str]):
    """The resolved training configuration of ``preset`` with ``--set`` style ``sets``."""
    return resolve(apply_overrides(load_train_config(preset), sets))


def cpg_objective(cfg):
    return lambda X: evaluate(cfg, np.asarray(X, dtype=float)).rewards


def verify_sine(task: str, X: np.ndarray, dt: float) -> list[dict]:
    """Reward and speed of the sine gaits X at dt and at dt/4."""
    rows = [dict() for _ in range(len(X))]
    for key, h in (("", dt), ("_dt4", dt / 4)):
        r, v = task_scores(sine_rollouts(X, DURATION[task], h), task)
        for row, ri, vi in zip(rows, r, v):
            row["reward" + key], row["speed_m_s" + key] = float(ri), float(vi)
    return rows


def verify_cpg(cfg, X: np.ndarray) -> list[dict]:
    """Reward and speed (over the reward's window) of the CPG parameter vectors X at the
    configuration's step and at a quarter of it."""
    rows = [dict() for _ in range(len(X))]
    for key, sim in (("", cfg.sim), ("_dt4", replace(cfg.sim, dt=cfg.sim.dt / 4))):
        ev = evaluate(cfg, np.asarray(X, dtype=float), sim=sim)
        for row, ri, vi in zip(rows, ev.rewards, ev.metrics["mean_forward_speed_m_s"]):
            row["reward" + key], row["speed_m_s" + key] = float(ri), float(vi)
    return rows


def parts_per_step(cfg, x) -> int:
    """Parts the time loop splits each step of the CPG parameter vector ``x`` into (h λ ≤ 0.5 on
    the CPG's fastest mode, ``sim.kernel.controller_substeps``): its cost per step."""
    ctl = cpg_controller([cfg.space.network(np.asarray(x, dtype=float))], cfg.robot.n_joints)
    return max(1, math.ceil(cfg.sim.dt * matsuoka.fastest_rate(ctl.rows[0]) / CONTROLLER_H_LAMBDA - 1e-9))


def on_bounds(x, lower, upper, names) -> list[str]:
    """``name=lower|upper`` for each parameter within ``EDGE`` of the box's width of a bound."""
    x, lo, hi = (np.asarray(v, dtype=float) for v in (x, lower, upper))
    s = (x - lo) / (hi - lo)
    return [f"{n}={'lower' if si < 0.5 else 'upper'}" for n, si in zip(names, s) if si < EDGE or si > 1 - EDGE]
