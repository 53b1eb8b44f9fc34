"""How much each modelling difference from the thesis's Gazebo set-up moves the speed of the
Table 4-1 CPG (the thesis: 0.0291 m/s, ch. 5): the 20 Hz hold against the in-loop CPG, the body
values (mubot-5 against the fitted mubot-5-thesis, one value at a time), the stop model and the
time step, and how rough that speed is around the fitted body (±1 % and ±3 % of each fitted value).
Run: ``python benchmarks/run.py thesis``. Speed: the mean forward speed over 8–11 s of 11 s, each
variant at the default 2 ms step, at 1 ms (Gazebo's default step) and at 0.5 ms (a quarter)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mubot.calibrate.fit import apply_parameters
from mubot.cpg import cpg_controller_from_spec
from mubot.robot import load_robot
from mubot.sim import SimConfig, simulate

THESIS_SPEED = 0.0291
STEPS = (2e-3, 1e-3, 5e-4)
#: the fitted values of mubot-5-thesis and where mubot-5 has them
FITTED = ("width", "depth", "c_m", "c_d", "c_f")


def _values(robot) -> dict[str, float]:
    s = robot.segments[0]
    return {"width": s.width[0], "depth": s.depth[0], "c_m": robot.hydro("c_m", 1.0), "c_d": robot.hydro("c_d", 1.75),
            "c_f": robot.hydro("c_f", 0.01)}


def _variants(quick: bool):
    thesis, m5 = load_robot("mubot-5-thesis"), load_robot("mubot-5")
    v5, vt = _values(m5), _values(thesis)
    rows = [("mubot-5-thesis, CPG held at 20 Hz (the thesis's way)", thesis, "precomputed"),
            ("mubot-5-thesis, CPG in the loop", thesis, "in-loop"),
            ("mubot-5, CPG held at 20 Hz", m5, "precomputed"),
            ("mubot-5, CPG in the loop", m5, "in-loop"),
            ("mubot-5-thesis, compliant stops 0.25 N m/rad", thesis.with_joints(stops="compliant"), "precomputed"),
            ("mubot-5-thesis, compliant stops 1 N m/rad", thesis.with_joints(stops="compliant", stop_stiffness=1.0), "precomputed")]
    rows += [(f"mubot-5-thesis with mubot-5's {k} ({v5[k]:.4g})", apply_parameters(thesis, {k: v5[k]}), "precomputed")
             for k in FITTED]
    if not quick:
        rows += [(f"rough: {k} x {f:g}", apply_parameters(thesis, {k: vt[k] * f}), "precomputed")
                 for k in FITTED for f in (0.97, 0.99, 1.01, 1.03)]
    return rows


def run(quick: bool = False) -> list[dict]:
    variants = _variants(quick)
    speed = np.zeros((len(variants), len(STEPS)))
    for mode in ("precomputed", "in-loop"):
        idx = [i for i, v in enumerate(variants) if v[2] == mode]
        for j, dt in enumerate(STEPS):
            one, _ = cpg_controller_from_spec("thesis-table-4-1", 4, mode=mode, duration=11.0, dt=dt)
            ctrl = replace(one, rows=np.repeat(one.rows, len(idx), axis=0), z0=np.repeat(one.z0, len(idx), axis=0))
            rec = simulate(variants[idx[0]][1], ctrl, SimConfig(duration=11.0, dt=dt, record_rate=10.0), record="minimal",
                           variants=[(variants[i][1], None) for i in idx])
            speed[idx, j] = rec.metrics((8.0, 11.0))["mean_forward_speed_m_s"]
    return [dict(label=v[0], speed=speed[i]) for i, v in enumerate(variants)]


def table(rows: list[dict]) -> str:
    ref = rows[0]["speed"][0]
    out = [f"{'Table 4-1 CPG (thesis 0.0291 m/s)':<58} {'2 ms':>8} {'vs ref':>8} {'1 ms':>8} {'0.5 ms':>8} {'dt/4 moves':>10}"]
    for r in rows:
        s = r["speed"]
        out.append(f"{r['label']:<58} {s[0]:8.4f} {100 * (s[0] / ref - 1):+7.1f}% {s[1]:8.4f} {s[2]:8.4f} {100 * (s[2] / s[0] - 1):+9.2f}%")
    rough = np.array([r["speed"][0] for r in rows if r["label"].startswith("rough")])
    if rough.size:
        q = np.percentile(rough, [0, 25, 50, 75, 100])
        out.append(f"around mubot-5-thesis (±1 %, ±3 % of each fitted value, 2 ms): median {q[2]:.4f}, IQR {q[1]:.4f}–{q[3]:.4f}, "
                   f"range {q[0]:.4f}–{q[4]:.4f} m/s")
    out.append(f"(mean forward speed over 8–11 s of 11 s; 'vs ref' against the first row; the thesis: {THESIS_SPEED} m/s)")
    return "\n".join(out)
