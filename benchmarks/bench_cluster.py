"""Where rollouts over Ray actors start to pay: one episode's batch of P rollouts of T seconds
(mubot-5, the thesis CPG) evaluated in this process (its threads) and over N Ray actors of a
local Ray instance. Run: ``python benchmarks/run.py cluster``.

Each cell is the best of three episodes after a warm-up episode (actors compile once when they
start; that start-up is reported separately). The numbers must agree bit for bit (checked).
"""

from __future__ import annotations

import time

import numpy as np
import ray

from mubot.cluster import RayEvaluator
from mubot.train.config import load_train_config, resolve, set_values
from mubot.train.loop import evaluate

POPULATIONS = (15, 150, 1500)
DURATIONS = (11.0,)
ACTORS = (2,)


def _cfg(duration: float):
    return resolve(set_values(load_train_config("thesis-trial1-in-loop"), [("sim.duration_s", duration)]))


def _best(fn, repeats: int = 3) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def run(quick: bool = False) -> list[dict]:
    ray.init(num_cpus=max(ACTORS), include_dashboard=False, log_to_driver=False)
    rows = []
    try:
        for T in DURATIONS:
            cfg = _cfg(T)
            rng = np.random.default_rng(0)
            lo, hi = cfg.space.lower(), cfg.space.upper()
            for P in POPULATIONS[:2] if quick else POPULATIONS:
                X = cfg.space.defaults() + 0.1 * (hi - lo) * rng.standard_normal((P, cfg.space.dim))
                X = np.clip(X, lo, hi)
                local = _best(lambda: evaluate(cfg, X))
                ref = evaluate(cfg, X).rewards
                for n in ACTORS:
                    t0 = time.perf_counter()
                    ev = RayEvaluator(cfg, actors=n)
                    ev(cfg, X[:n])
                    start = time.perf_counter() - t0
                    dist = _best(lambda: ev(cfg, X))
                    same = bool(np.array_equal(ev(cfg, X).rewards, ref))
                    ev.close()
                    rows.append(dict(P=P, T=T, actors=n, local=local, ray=dist, start=start, same=same,
                                     steps=P * T / cfg.sim.dt))
    finally:
        ray.shutdown()
    return rows


def table(rows: list[dict]) -> str:
    out = [f"{'rollouts':>8} {'s each':>6} {'actors':>6} {'local s':>8} {'Ray s':>8} {'speed-up':>8} "
           f"{'actor start s':>13} {'identical':>9}"]
    for r in rows:
        out.append(f"{r['P']:>8} {r['T']:>6g} {r['actors']:>6} {r['local']:>8.3f} {r['ray']:>8.3f} "
                   f"{r['local'] / r['ray']:>7.2f}x {r['start']:>13.2f} {'yes' if r['same'] else 'NO':>9}")
    out.append("(one episode's batch; local: this process's 2 threads; Ray: actors of a local Ray instance on the same")
    out.append(" 2 cores — the gain of actors is across machines; on one machine they share its cores)")
    return "\n".join(out)
