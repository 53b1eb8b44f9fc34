"""Issue 28's measurement: learning on a noisy robot. The robot-learning preset ``wave-trial1-bo``
(the project's BO) beside the libraries' samplers over its box with its answer (Optuna's GPSampler
and TPESampler, BoTorch's qLogNEI where installed: ``mubot[bo-libraries]``), the same runs — 8
seeds, 100 rollouts, ``[evaluation] noise`` of 5 % and 10 % of the wave space's best known reward
(benchmarks/references.json) — scored on the answer re-simulated without noise, and each seed's
answer re-simulated at a quarter of the step. A table of bench_sample_efficiency.py (its cache).

Run: ``python benchmarks/run.py noisy-robot`` (64 runs; on the shared 2-core machine at load 8–10 a BO run took 2–8 min,
an Optuna GP run 2–3 min, a TPE run 1 min)."""

from __future__ import annotations

import importlib.util
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bench_sample_efficiency  # noqa: E402

TRIAL = "trial 1, wave CPG"
NOISES = (0.10, 0.05)  # the 10 % runs first
SEEDS = 8
BUDGET = 100


def methods() -> list[str]:
    """The project's BO and the libraries installed here."""
    out = ["BO", "Optuna TPE"]
    if importlib.util.find_spec("torch") is not None:  # Optuna's GPSampler runs on PyTorch
        out.append("Optuna GP")
    if importlib.util.find_spec("botorch") is not None:
        out.append("BoTorch")
    return out


def run(quick: bool = False) -> list[dict]:
    return bench_sample_efficiency.run(trials=[TRIAL], noises=list(NOISES[:1] if quick else NOISES), methods=methods(),
                                       n_seeds=2 if quick else SEEDS, budget=BUDGET)


def table(rows: list[dict]) -> str:
    return bench_sample_efficiency.table(rows)


if __name__ == "__main__":
    print(table(run("--quick" in sys.argv)))
