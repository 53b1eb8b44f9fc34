"""One process's measurements for ``bench_step``: prints one JSON object of seconds per unit.

Run by ``bench_step`` once per source tree (``PYTHONPATH`` names the tree: this one, or a
baseline commit's), so that it uses only the package's public functions, which every version
has: ``physics.kernel.accel``, ``sim.simulate``, ``sim.sine``, ``cpg.cpg_controller_from_spec``
and ``cpg.integrate``. ``python benchmarks/step_probe.py [--quick]``.

Times are the process's CPU time (``time.process_time``; everything runs on one thread), not
wall time: on a shared machine a process waiting for a core is not charged, so the figures
hold while others run (cache and memory contention still add some noise: best of several).
"""

from __future__ import annotations

import json
import sys
import time

import numba as nb
import numpy as np
from mubot.cpg import cpg_controller_from_spec, load_cpg
from mubot.cpg import integrate as integrate_network
from mubot.physics.kernel import accel, scratch
from mubot.physics.model import build_model
from mubot.robot import load_robot
from mubot.sim import SimConfig, simulate, sine

B = 16
DURATION = 11.0
STEPS = int(round(DURATION / 2e-3))


@nb.njit
def _rhs_loop(n, P, q, qd, V, qdd, cur, W, M):  # pragma: no cover - compiled
    s = 0.0
    for _ in range(n):
        q[2] += 1e-12  # a new state each call: nothing hoisted out of the loop
        accel(P, q, qd, V, qdd, cur, W, M)
        s += qdd[0]
    return s


def rhs_seconds(robot_name: str, n: int) -> float:
    """Seconds per right-hand side (accel) at a generic state, from compiled code (best of 3)."""
    P = build_model(load_robot(robot_name)).packed()
    N = P.shape[1]
    rng = np.random.default_rng(0)
    q = np.concatenate([[0.0, 0.0], 0.1 * rng.standard_normal(N)])
    qd = np.concatenate([[0.1, 0.01], 0.5 * rng.standard_normal(N)])
    V, qdd, cur = np.full(N - 1, 5.0), np.zeros(N + 2), np.zeros(N - 1)
    W, M = scratch(N)
    _rhs_loop(10, P, q, qd, V, qdd, cur, W, M)
    best = np.inf
    for _ in range(3):
        t0 = time.process_time()
        _rhs_loop(n, P, q, qd, V, qdd, cur, W, M)
        best = min(best, time.process_time() - t0)
    return best / n


def step_seconds(ctrl, duration: float, repeats: int) -> float:
    """Seconds per rollout-step of mubot-5, one thread, B rollouts (best of ``repeats``)."""
    r5 = load_robot("mubot-5")
    simulate(r5, ctrl, SimConfig(duration=0.1, threads=1), record="minimal")
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        rec = simulate(r5, ctrl, SimConfig(duration=duration, record_rate=10.0, threads=1), record="minimal")
        best = min(best, time.process_time() - t0)
    assert not rec.diverged.any()
    return best / (ctrl.rows.shape[0] * round(duration / 2e-3))


def network_seconds(duration: float, repeats: int) -> float:
    """Seconds per step (1 ms) of trial 1's CPG alone, as the precomputed mode solves it, per rollout."""
    spec = load_cpg("thesis-table-4-1").resized(4)
    nets = [spec.space.network(spec.space.defaults()) for _ in range(B)]
    integrate_network(nets, 0.1, dt=1e-3, record_rate=20.0)
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        integrate_network(nets, duration, dt=1e-3, record_rate=20.0)
        best = min(best, time.process_time() - t0)
    return best / (B * round(duration / 1e-3))


def main(quick: bool) -> dict:
    duration = 2.0 if quick else DURATION
    repeats = 2 if quick else 3
    spec = cpg_controller_from_spec("thesis-table-4-1", 4)[1]
    X = np.repeat(spec.space.defaults()[None], B, 0)
    cases = {
        "physics": sine(np.full(B, 2.0), np.linspace(2.0, 4.0, B), 0.8),
        "stops": sine(np.full(B, 10.0), np.linspace(2.0, 4.0, B), 0.8),
        "cpg": cpg_controller_from_spec("thesis-table-4-1", 4, X)[0],
        "held": cpg_controller_from_spec("thesis-table-4-1", 4, X, mode="precomputed", duration=duration)[0],
    }
    out = {"rhs": rhs_seconds("mubot-5", 200_000 if quick else 1_000_000)}
    for name, ctrl in cases.items():
        out[name] = step_seconds(ctrl, duration, repeats)
    out["network"] = network_seconds(duration, repeats)
    return out


if __name__ == "__main__":
    print(json.dumps(main("--quick" in sys.argv)))
