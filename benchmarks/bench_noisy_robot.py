"""Issue 28's measurement: learning on a noisy robot. The robot-learning preset ``wave-trial1-bo``
(the project's BO) beside the libraries' samplers over its box with its answer (Optuna's GPSampler
and TPESampler, BoTorch's qLogNEI where installed: ``mubot[bo-libraries]``), the same runs — 8
seeds, 100 rollouts, ``[evaluation] noise`` of 5 % and 10 % of the wave space's best known reward
(benchmarks/references.json) — scored on the answer re-simulated without noise, and each seed's
answer re-simulated at a quarter of the step. A table of bench_sample_efficiency.py (its cache).

Run: ``python benchmarks/run.py noisy-robot`` (64 runs; on the shared 2-core machine at load 8–10 a BO run took 2–8 min,
an Optuna GP run 2–3 min, a TPE run 1 min); ``python benchmarks/bench_noisy_robot.py --markdown``: the
table of docs/results.md from the same cache, every share a quote mark of the wave space's reward in
benchmarks/references.json (``reference_quotes``), and how many answers after the budget have a
parameter within 0.5 % of the box's width of a bound (``reference_search.on_bounds``)."""

from __future__ import annotations

import importlib.util
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bench_sample_efficiency  # noqa: E402
import numpy as np  # noqa: E402
import reference_data  # noqa: E402
import reference_quotes  # noqa: E402
import reference_search  # noqa: E402
from sample_efficiency import BEST_KNOWN, curve_of, median_hits, rollouts_to, value_at, worst_hit  # noqa: E402

from mubot.train.config import load_train_config, resolve  # noqa: E402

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


#: the mark's entry in benchmarks/references.json, as a quote mark names it
MARK = ("mubot-5", "thesis-trial1/wave", "reward")


def _share(reward: float) -> str:
    """A share of the mark as a quote mark: 100·reward/mark, regenerated from references.json."""
    return f"0 %<!-- share {reward:.6g} {' '.join(MARK)} -->"


def edges(rows: list[dict]) -> dict[str, list[list[str]]]:
    """Per method and noise (``"BO 10%"``): each seed's answer after the budget's parameters on a
    bound of the box (``name=lower|upper``, within ``reference_search.EDGE`` of its width)."""
    cfg = resolve(load_train_config(bench_sample_efficiency.preset_of("BO", TRIAL)[0]))
    lo, hi, names = cfg.space.lower(), cfg.space.upper(), cfg.space.names
    out: dict[str, list[list[str]]] = {}
    for r in rows:
        out.setdefault(f"{r['method']} {r['noise']:.0%}", []).append(reference_search.on_bounds(r["answer"][-1], lo, hi, names))
    return out


def _edge_cell(seeds: list[list[str]]) -> str:
    """'k/n (the bounds hit, with how many answers hit each)'."""
    hit = sorted({e for s in seeds for e in s})
    counts = ", ".join(f"{e} {sum(e in s for s in seeds)}" for e in hit)
    return f"{sum(bool(s) for s in seeds)}/{len(seeds)}" + (f" ({counts})" if counts else "")


def markdown(rows: list[dict]) -> str:
    """docs/results.md's table: per method and noise, rollouts to 90 % and 80 % of the mark (the
    answer re-simulated noise-free), the worst seed, the answer after the budget, answers on an
    edge, the largest dt/4 change of an answer and the seconds of ask + tell a batch."""
    ref, on_edge = BEST_KNOWN["wave-trial1"], edges(rows)
    out = ["| method | noise | rollouts to 90 %: median (seeds there within 100) | worst seed | to 80 % | answer after 100 "
           "rollouts: median (min–max) | answers on an edge | largest dt/4 change | ask + tell a batch |", "| --- " * 9 + "|"]
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["method"], r["noise"]), []).append(r)
    for (method, noise), runs in groups.items():
        curves = [curve_of(r) for r in runs]
        hits = [[rollouts_to(c, "rec", f * ref, BUDGET) for c in curves] for f in (0.9, 0.8)]
        v = np.array([value_at(c, "rec", BUDGET) for c in curves])
        dt4 = bench_sample_efficiency._dt4(TRIAL, method, curves, 0.9 * ref, BUDGET)
        out.append(f"| {method} | {noise:.0%} | {median_hits(hits[0])} | {worst_hit(hits[0], BUDGET)} | {median_hits(hits[1])} | "
                   f"{_share(float(np.median(v)))} ({_share(float(v.min()))} – {_share(float(v.max()))}) | "
                   f"{_edge_cell(on_edge[f'{method} {noise:.0%}'])} | {dt4} | {np.median([np.mean(r['ask_s']) for r in runs]):.1f} s |")
    return reference_quotes.requote("\n".join(out), reference_data.references())


if __name__ == "__main__":
    rows = run("--quick" in sys.argv)
    print(markdown(rows) if "--markdown" in sys.argv else table(rows))
