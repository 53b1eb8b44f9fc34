"""The fastest gaits the body allows beside the travelling-wave CPG learned by the ``wave-trial1``
preset (CMA-ES, 1,005 rollouts), on mubot-5 with trial 1's speed (mean forward speed over 8–11 s
of 11 s). Run: ``python benchmarks/run.py gaits``.

The best gaits are read from ``benchmarks/references.json`` (``python benchmarks/run.py
references`` searches them: a sine grid refined by CMA-ES, commanded up to 30 V and 15 Hz, the
wave and the thesis CPGs with wider boxes; each converged at a quarter of its step): the best
known gait on the body and the best sine. The wave CPG over 4 seeds: the final mean's speed as a
share of each, its frequency, neighbour lags, power and time on the ±15 V clip."""

from __future__ import annotations

import numpy as np

import reference_data
from trainings import median_range, run_training

SEEDS = (0, 1, 2, 3)
TASK = "thesis-trial1"


def run(quick: bool = False) -> list[dict]:
    rows = [dict(kind=f"best known ({reference_data.entry(TASK)['space']})", **reference_data.entry(TASK)),
            dict(kind="best sine", **reference_data.entry(TASK, "sine"))]
    runs = [run_training("wave-trial1", ["episodes=5"] if quick else [], s) for s in (SEEDS[:1] if quick else SEEDS)]
    rows.append(dict(kind="wave-trial1", runs=runs, best=rows[0]["speed_m_s"], sine=rows[1]["speed_m_s"]))
    return rows


def table(rows: list[dict]) -> str:
    out = []
    for r in rows[:2]:
        g = ", ".join(f"{k} {v:.4g}" for k, v in r["gait"].items() if isinstance(v, float))
        out.append(f"{r['kind']:<19} {r['speed_m_s']:.4f} m/s ({r['speed_m_s_dt4']:.4f} at dt/4): {g}")
    w = rows[2]
    out.append("")
    out.append(f"{'wave-trial1 seed':<17} {'final-mean m/s':>14} {'% best':>7} {'% sine':>7} {'best m/s':>8} {'f Hz':>6} "
               f"{'lags rad':>22} {'W/act':>6} {'on clip':>7}")
    for s, run in zip(SEEDS, w["runs"]):
        fin = run["final"]
        g = fin["gait"]
        lags = ", ".join(f"{x:.2f}" for x in g["phase_lags_rad"] if x is not None)
        out.append(f"{s:<17} {fin['speed_m_s']:>14.4f} {100 * fin['speed_m_s'] / w['best']:>6.1f}% "
                   f"{100 * fin['speed_m_s'] / w['sine']:>6.1f}% {run['summary']['best_speed_m_s']:>8.4f} "
                   f"{g['frequency_hz']:>6.2f} {lags:>22} {fin['power_per_actuator_w']:>6.3f} {g['time_on_clip']:>7.3f}")
    speeds = [run["final"]["speed_m_s"] for run in w["runs"]]
    out.append(f"median final-mean speed {median_range(speeds)} m/s = {100 * np.median(speeds) / w['best']:.1f} % of the "
               f"best known gait, {100 * np.median(speeds) / w['sine']:.1f} % of the best sine (benchmarks/references.json)")
    return "\n".join(out)
