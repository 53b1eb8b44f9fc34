"""The performance table of docs/results.md in one run: ``python benchmarks/run.py perf``.

Rows (each a fresh process where the row is about a process):
- ``mubot train thesis-trial1-in-loop`` (trial 1 with the CPG in the loop), warm: process wall time with the compiled code cached;
- the same, cold: with an empty Numba cache (``NUMBA_CACHE_DIR`` a new directory), as the
  first run of an editable install (or of a wheel built with another Numba or CPU);
- the same, right after installing the wheel ``pip wheel .`` builds (setup.py compiles the kernels
  into it: mubot.cpg.precompile), installed with pip into a new folder;
- one trial-1 batch (15 rollouts of 11 s) on mubot-5 and mubot-9 against the MuJoCo peer of
  ``bench_sim`` (MuJoCo RK4 at the same step, the hydrodynamic forces in NumPy, batched);
- rollout-steps per second at B = 1,000 (mubot-5, 11 s);
- ``mubot train thesis-trial1`` with a robust evaluation of K = 4 perturbed starts against K = 1
  (``--set evaluation.starts=K``, the final verification's starts off in both), CPU time ratio;
- ``mubot animate`` of a thesis-trial1-in-loop run (221 frames), process wall time;
- ``mubot train thesis-trial1`` on the Numba kernel (``MUBOT_KERNEL=numba``), warm: the lane
  kernel's gain on the whole trial, in the same run;
- the profile behind them: one rollout-step on one thread with the physics alone (a sine below
  the stops), with stop events, with trial 1's CPG held at 20 Hz (what ``thesis-trial1`` runs),
  with trial 1's in-loop CPG, each on the lane kernel and on the Numba kernel, and what that cost
  sets as trial 1's floor on two threads; the compile time a cold start pays (cold minus warm
  process, a sine rollout and a training).
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_sim import MujocoPeer, _ours
from mubot.cpg import cpg_controller_from_spec
from mubot.robot import load_robot
from mubot.sim import SimConfig, simulate, sine

PY = sys.executable


def _wall(cmd: list[str], env: dict | None = None) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env)
    return time.perf_counter() - t0


def _cpu(cmd: list[str]) -> float:
    """CPU seconds (user + sys) of a child process."""
    a = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(cmd, check=True, capture_output=True)
    b = resource.getrusage(resource.RUSAGE_CHILDREN)
    return b.ru_utime - a.ru_utime + b.ru_stime - a.ru_stime


def _robust_ratio(tmp: str, quick: bool) -> float:
    """CPU time of trial 1 at 4 perturbed starts per rollout over that at 1 (the plain rollout)."""
    cmd = [PY, "-m", "mubot", "train", "thesis-trial1", "--quiet", "--json", "--set", "verification.starts=0",
           *(["--episodes", "5"] if quick else [])]
    k1, k4 = (_cpu([*cmd, "--set", f"evaluation.starts={k}", "--out", str(Path(tmp) / f"k{k}")]) for k in (1, 4))
    return k4 / k1


def _after_install(tmp: str, cmd: list[str]) -> float:
    """Process wall time of ``cmd`` right after ``pip install`` of the wheel built from this tree
    (setup.py compiles the kernels with this environment's Numba, the one that runs ``cmd``)."""
    repo, wheels, site = Path(__file__).resolve().parents[1], Path(tmp) / "wheels", Path(tmp) / "site"
    subprocess.run([PY, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels), str(repo)], check=True,
                   capture_output=True)
    subprocess.run([PY, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), *map(str, wheels.glob("mubot-*.whl"))],
                   check=True, capture_output=True)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    return _wall(cmd, dict(env, PYTHONPATH=str(site)))


def _peer(robot, batch: int, steps: int) -> float:
    """Seconds the peer needs for ``steps`` steps of 2 ms of the whole batch (batched forces)."""
    peer = MujocoPeer(robot, batch)
    peer.run(5)
    return peer.run(steps)


def run(quick: bool = False) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "t1"
        # issue 25's done-when: the thesis's trial (CPG held at 20 Hz); the animation row draws the in-loop run
        t1 = [PY, "-m", "mubot", "train", "thesis-trial1", "--quiet", "--json"]
        _wall([*t1, "--out", str(Path(tmp) / "warmup")])  # the cache is warm after this
        rows.append(dict(what="mubot train thesis-trial1, warm (process wall)", value=_wall([*t1, "--out", str(Path(tmp) / "t1-warm")]),
                         unit="s", target="<= 5 s"))
        numba_env = dict(os.environ, MUBOT_KERNEL="numba")
        _wall([*t1, "--out", str(Path(tmp) / "warmup-numba")], numba_env)
        rows.append(dict(what="mubot train thesis-trial1, warm, on the Numba kernel (MUBOT_KERNEL=numba)",
                         value=_wall([*t1, "--out", str(Path(tmp) / "t1-numba")], numba_env), unit="s", target="-"))
        train = [PY, "-m", "mubot", "train", "thesis-trial1-in-loop", "--quiet", "--json"]
        rows.append(dict(what="mubot train thesis-trial1-in-loop, warm (process wall)", value=_wall([*train, "--out", str(run_dir)]),
                         unit="s", target="-"))
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "empty-cache"))
        rows.append(dict(what="mubot train thesis-trial1, cold (empty Numba cache, as an editable install's first run)",
                         value=_wall([*t1, "--out", str(Path(tmp) / "cold")], env), unit="s", target="-"))
        rows.append(dict(what="mubot train thesis-trial1, first run after pip install of the built wheel",
                         value=_after_install(tmp, [*t1, "--out", str(Path(tmp) / "installed")]), unit="s", target="<= 15 s"))
        for name, target in (("mubot-5", 35), ("mubot-9", 15)):
            robot = load_robot(name)
            ours = min(_ours(robot, 15, 11.0) for _ in range(3))
            steps = 500 if quick else 1500
            peer = _peer(robot, 15, steps) * 5500 / steps  # scaled to 11 s: the peer's cost per step is flat
            rows.append(dict(what=f"{name}, 15 rollouts x 11 s: mubot {ours:.3f} s, MuJoCo peer {peer:.2f} s", value=peer / ours,
                             unit="x", target=f">= {target}x"))
        B = 200 if quick else 1000
        wall = min(_ours(load_robot("mubot-5"), B, 11.0) for _ in range(2))
        rows.append(dict(what=f"mubot-5, B = {B}, rollout-steps per second", value=B * 5500 / wall, unit="/s", target=">= 1.5e6"))
        rows.append(dict(what="mubot train thesis-trial1, K = 4 starts against K = 1 (CPU time ratio)", value=_robust_ratio(tmp, quick),
                         unit="x", target="<= 2x"))
        rows.append(dict(what="mubot animate of a thesis-trial1-in-loop run (221 frames, process wall)",
                         value=_wall([PY, "-m", "mubot", "animate", str(run_dir), "--out", str(Path(tmp) / "a.gif"), "--quiet"]),
                         unit="s", target="<= 3 s"))
        rows += _profile(tmp, rows[0]["value"], rows[3]["value"])  # thesis-trial1 warm and cold
    return rows


def _per_step(robot, ctrl, batch: int) -> float:
    """Seconds per rollout-step, one thread, 11 s rollouts (best of 3)."""
    simulate(robot, ctrl, SimConfig(duration=0.1, threads=1), record="minimal")
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        simulate(robot, ctrl, SimConfig(duration=11.0, record_rate=10.0, threads=1), record="minimal")
        best = min(best, time.perf_counter() - t0)
    return best / (batch * 5500)


def _rhs_seconds(robot_name: str, n: int = 1_000_000) -> float:
    """Seconds per right-hand side (``physics.kernel.accel``: kinematics, mass matrix, fluid
    wrenches, coils, Cholesky solve) at a generic state, called from compiled code."""
    import numba as nb

    from mubot.physics.kernel import accel, scratch
    from mubot.physics.model import build_model

    P = build_model(load_robot(robot_name)).packed()
    N = P.shape[1]
    rng = np.random.default_rng(0)
    q = np.concatenate([[0.0, 0.0], 0.1 * rng.standard_normal(N)])
    qd = np.concatenate([[0.1, 0.01], 0.5 * rng.standard_normal(N)])
    V, qdd, cur = np.full(N - 1, 5.0), np.zeros(N + 2), np.zeros(N - 1)
    W, M = scratch(N)

    @nb.njit
    def loop(n, P, q, qd, V, qdd, cur, W, M):
        s = 0.0
        for _ in range(n):
            q[2] += 1e-12  # a new state each call: nothing hoisted out of the loop
            accel(P, q, qd, V, qdd, cur, W, M)
            s += qdd[0]
        return s

    loop(10, P, q, qd, V, qdd, cur, W, M)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        loop(n, P, q, qd, V, qdd, cur, W, M)
        best = min(best, time.perf_counter() - t0)
    return best / n


def _profile(tmp: str, warm_train: float, cold_train: float) -> list[dict]:
    B = 16
    r5 = load_robot("mubot-5")
    rows = [dict(what=f"profile: one right-hand side (accel, Numba), {name}, compiled loop", value=_rhs_seconds(name) * 1e9,
                 unit=" ns", target="-") for name in ("mubot-5", "mubot-9")]
    spec = cpg_controller_from_spec("thesis-table-4-1", 4)[1]
    P = np.repeat(spec.space.defaults()[None], B, 0)
    cpg = cpg_controller_from_spec("thesis-table-4-1", 4, P)[0]
    held = cpg_controller_from_spec("thesis-table-4-1", 4, P, mode="precomputed", duration=11.0)[0]
    cases = [("physics alone (sine 2 V, below the stops)", sine(np.full(B, 2.0), np.linspace(2.0, 4.0, B), 0.8)),
             ("with stop events (sine 10 V, bench_sim's gait)", sine(np.full(B, 10.0), np.linspace(2.0, 4.0, B), 0.8)),
             ("trial 1's CPG held at 20 Hz (thesis-trial1)", held),
             ("trial 1's in-loop CPG (Table 4-1, its kinks cut)", cpg)]
    costs = {}
    for what, ctrl in cases:
        for kernel in ("lanes", "numba"):
            if kernel == "lanes" and ctrl is cpg:
                continue  # a controller with a state: the Numba kernel runs it
            os.environ["MUBOT_KERNEL"] = kernel
            try:
                costs[what, kernel] = _per_step(r5, ctrl, B)
            finally:
                os.environ.pop("MUBOT_KERNEL")
            rows.append(dict(what=f"profile: one mubot-5 rollout-step, one thread, {what}, {kernel}",
                             value=costs[what, kernel] * 1e6, unit=" us", target="-"))
    held_cost = costs[cases[2][0], "lanes"]
    rows.append(dict(what="profile: trial 1's floor on 2 threads at the held CPG's cost, lanes (5.5 M steps)",
                     value=5.5e6 * held_cost / 2, unit="s", target="-"))
    rows.append(dict(what="profile: trial 1's floor with the physics alone, lanes (no stops, no CPG)",
                     value=5.5e6 * costs[cases[0][0], "lanes"] / 2, unit="s", target="-"))
    sim = [PY, "-m", "mubot", "simulate", "--sine", "10,3,0.8", "--duration", "0.1", "--json"]
    warm = _wall(sim)
    cold = _wall(sim, dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "empty-cache-2")))
    rows.append(dict(what="profile: compile a cold start pays, time loop + sine (cold - warm simulate)", value=cold - warm,
                     unit="s", target="-"))
    rows.append(dict(what="profile: compile a cold start pays, training (cold - warm train)", value=cold_train - warm_train,
                     unit="s", target="-"))
    return rows


def table(rows: list[dict]) -> str:
    out = [f"{'what':<72} {'measured':>12} {'target':>10}"]
    for r in rows:
        v = f"{r['value']:.3g}{r['unit'] if r['unit'] != '/s' else ' /s'}"
        out.append(f"{r['what']:<72} {v:>12} {r['target']:>10}")
    return "\n".join(out)
