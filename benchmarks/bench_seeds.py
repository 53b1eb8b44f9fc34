"""The seed spread of every training preset the docs quote: 8 seeds each (0–7), the final mean's
reward and speed (what a training returns), its median, interquartile range and worst seed, and
each run's own verification (final.json's ``verification`` block: the answer re-simulated at a
quarter of the step and from perturbed starts). Run: ``python benchmarks/run.py seeds``
(``--quick``: two seeds of trial 1's presets; ``python benchmarks/bench_seeds.py PRESET ...``
runs the named presets only).

Each run is cached under ``benchmarks/out/seeds/`` by preset, seed and a hash of its resolved
configuration, so a changed preset is trained again and an interrupted study resumes."""

from __future__ import annotations

import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from mubot.train.config import apply_overrides, load_train_config, resolve
from mubot.train.loop import train
from mubot.train.rundir import read_json

SEEDS = tuple(range(8))
#: preset → the trial whose task it learns (the rows of docs/results.md's tables)
PRESETS = {
    "thesis-trial1": "trial 1",
    "thesis-trial1-in-loop": "trial 1",
    "thesis-trial1-pgpe": "trial 1",
    "fast": "trial 1",
    "wave-trial1": "trial 1",
    "thesis-trial2": "trial 2",
    "thesis-trial2-in-loop": "trial 2",
    "thesis-trial2-pgpe": "trial 2",
    "fast-trial2": "trial 2",
    "wave-trial2": "trial 2",
}
OUT = Path(__file__).resolve().parent / "out" / "seeds"


def _key(preset: str, seed: int) -> tuple[Path, dict]:
    cfg = resolve(apply_overrides(load_train_config(preset), [f"seed={seed}"]))
    digest = hashlib.sha256(cfg.to_toml().encode()).hexdigest()[:12]
    return OUT / f"{preset}-{seed}-{digest}.json", cfg


def run_one(preset: str, seed: int) -> dict:
    """One training (cached): its final mean's reward and speed and its verification block."""
    path, cfg = _key(preset, seed)
    if path.is_file():
        return json.loads(path.read_text())
    with tempfile.TemporaryDirectory() as tmp:
        summary = train(cfg, Path(tmp) / "run")
        final = read_json(Path(tmp) / "run" / "final.json")
    row = {"preset": preset, "seed": seed, "reward": summary["final_reward"], "speed": summary["final_speed_m_s"],
           "power": summary.get("final_power_per_actuator_w"), "wall_s": summary["wall_time_s"],
           "verification": final.get("verification")}
    OUT.mkdir(parents=True, exist_ok=True)
    tmp_path = path.with_suffix(".tmp")
    tmp_path.write_text(json.dumps(row))
    os.replace(tmp_path, path)  # whole or not at all: a killed study resumes with what it finished
    return row


def run(quick: bool = False, presets: list[str] | None = None) -> list[dict]:
    names = presets or [p for p, t in PRESETS.items() if not quick or t == "trial 1"]
    seeds = SEEDS[:2] if quick else SEEDS
    rows = []
    for p in names:
        runs = [run_one(p, s) for s in seeds]
        rows.append({"preset": p, "trial": PRESETS.get(p, "?"), "runs": runs})
    return rows


def _quartiles(v: np.ndarray) -> str:
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return f"{med:.4g} [{q1:.4g}–{q3:.4g}]"


def table(rows: list[dict]) -> str:
    out = [f"{'preset':<24} {'seeds':>5} {'final-mean reward: median [IQR]':>32} {'worst (seed)':>16} "
           f"{'speed m/s: median [IQR]':>26} {'dt/4 change: max':>17} {'start-sensitive':>15}"]
    for r in rows:
        runs = r["runs"]
        rew = np.array([x["reward"] for x in runs])
        spd = np.array([x["speed"] for x in runs])
        worst = int(np.argmin(rew))
        ver = [x["verification"] or {} for x in runs]
        dtc = max((v.get("dt_change", float("nan")) for v in ver), default=float("nan"))
        ss = sum(bool(v.get("start_sensitive")) for v in ver)
        out.append(f"{r['preset']:<24} {len(runs):>5} {_quartiles(rew):>32} {rew[worst]:>9.4g} ({runs[worst]['seed']}) "
                   f"{_quartiles(spd):>26} {100 * dtc:>16.3f}% {ss:>11} of {len(runs)}")
    out.append("(final mean: the search distribution's mean re-simulated; dt/4 change: |v(2 ms) − v(0.5 ms)| / v(0.5 ms) "
               "from each run's verification block; start-sensitive: runs whose perturbed starts spread past the tolerance)")
    return "\n".join(out)


if __name__ == "__main__":
    print(table(run(presets=sys.argv[1:] or None)))
