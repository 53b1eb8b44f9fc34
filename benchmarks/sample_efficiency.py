"""Shared by the sample-efficiency benchmarks: one optimiser run on a training preset with a
budget of rollouts and optional measurement noise, recording after every batch the true
(noise-free) reward of what the optimiser would return and of the best measured rollout.

The noise is the tool's own (``[evaluation] noise``, :func:`mubot.train.evaluation.measured`, as
``mubot train --set evaluation.noise=σ`` draws it): Gaussian, standard deviation ``noise`` × the
trial's best known reward (``evaluation.noise_reference``), the same for every rollout (near the
optimum, where the 80 % and 90 % marks lie, this is ``noise`` of the reward itself). The
optimiser sees only the noisy rewards; the curves are scored on the true ones."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

import library_samplers
import reference_data

from mubot.optim import new_key
from mubot.train.config import apply_overrides, load_train_config, resolve
from mubot.train.evaluation import measured
from mubot.train.loop import evaluate

#: best known rewards (noise-free), from benchmarks/references.json (``python benchmarks/run.py
#: references``), each the best gait known in the CPG's own parameter space: the thesis's CPG on
#: trial 1 and trial 2, the travelling-wave CPG on trial 1 (issue 28's reference)
BEST_KNOWN = {"thesis-trial1": reference_data.reward("thesis-trial1", "thesis"),
              "wave-trial1": reference_data.reward("thesis-trial1", "wave"),
              "thesis-trial2": reference_data.reward("thesis-trial2", "thesis")}
#: the cache files' version: runs written before the noise was the tool's own are not reused
CACHE_VERSION = "v4"  # v3: noise_reference from references.json as it is now; v4: wave-trial1-bo to 45 V


def run_curve(preset: str, sets: list[str], seed: int, budget: int, noise: float = 0.0, ref: float = 1.0,
              library: str | None = None) -> dict:
    """Train ``preset`` (with ``--set`` style ``sets``) for ``budget`` rollouts, the rewards the
    optimiser sees carrying the tool's measurement noise (``evaluation.noise = noise``,
    ``evaluation.noise_reference = ref``: standard deviation ``noise`` × ``ref``); ``library``
    (one of :data:`library_samplers.SAMPLERS`): that library's sampler over the box of the
    preset's BO instead of the preset's optimiser.

    Whole batches run until the budget is spent (the last may pass it; marks reached past the
    budget count as missed). Returns per batch: ``rollouts`` (cumulative), ``rec`` (true reward of ``opt.mean``, the
    optimiser's answer; simulated again only when the answer moved), ``answer`` (its parameters), ``best`` (true reward of the rollout of highest measured reward so
    far), and ``ask_s`` (seconds in ask + tell)."""
    cfg = resolve(apply_overrides(load_train_config(preset), [*sets, f"seed={seed}", f"evaluation.noise={noise!r}",
                                                              f"evaluation.noise_reference={ref!r}"]))
    opt = cfg.make_optimizer() if library is None else library_samplers.make(library, cfg.make_optimizer(), seed)
    key = new_key(seed)
    state = opt.init(key)
    n, episode, best_measured, best_true = 0, 0, -np.inf, -np.inf
    out: dict[str, list] = {"rollouts": [], "rec": [], "answer": [], "best": [], "ask_s": []}
    while n < budget:
        t0 = time.perf_counter()
        X, state = opt.ask(state, key)
        t_ask = time.perf_counter() - t0
        r = evaluate(cfg, X).rewards
        episode += 1
        seen = measured(r, cfg.evaluation, cfg.seed, episode)  # what mubot train's optimiser sees
        t0 = time.perf_counter()
        state = opt.tell(state, X, seen)
        t_tell = time.perf_counter() - t0
        i = int(np.argmax(seen))
        if seen[i] > best_measured:
            best_measured, best_true = float(seen[i]), float(r[i])
        n += X.shape[0]
        out["rollouts"].append(n)
        answer = opt.mean(state)
        same = bool(out["answer"]) and np.array_equal(answer, out["answer"][-1])
        out["rec"].append(out["rec"][-1] if same else float(evaluate(cfg, answer[None]).rewards[0]))
        out["answer"].append(answer)
        out["best"].append(best_true)
        out["ask_s"].append(t_ask + t_tell)
    return {k: np.asarray(v) for k, v in out.items()}


def curve_of(run: dict) -> dict:
    """A cached run (JSON lists) as the arrays of :func:`run_curve`."""
    return {k: np.asarray(v) for k, v in run.items() if isinstance(v, list)}


def rollouts_to(curve: dict, key: str, target: float, budget: float = np.inf) -> float | None:
    """Rollouts before ``curve[key]`` first reached ``target`` within ``budget`` rollouts (None
    if it did not: a mark first reached in a batch that ends past the budget counts as missed)."""
    hit = np.nonzero((curve[key] >= target) & (curve["rollouts"] <= budget))[0]
    return float(curve["rollouts"][hit[0]]) if hit.size else None


def value_at(curve: dict, key: str, n: float) -> float:
    """``curve[key]`` after the last batch that ended within ``n`` rollouts (NaN before the first)."""
    i = int(np.searchsorted(curve["rollouts"], n, side="right")) - 1
    return float(curve[key][i]) if i >= 0 else float("nan")


def cache_tag(noise: float) -> str:
    """A noise level in a cache file's name: whole per mille, so 0.05 and 0.057 do not share a file."""
    return f"n{round(noise * 1000):03d}{CACHE_VERSION}"


def median_hits(values: list[float | None]) -> str:
    """'median (reached/seeds)' over the seeds that reached the mark; a run that did not counts
    as the budget's end in the median only when most did not (then '>budget')."""
    hit = [v for v in values if v is not None]
    if len(hit) * 2 > len(values):
        # the median over all seeds, a miss counting as infinity: defined when most reached it
        med = float(np.median([v if v is not None else np.inf for v in values]))
        return f"{med:.0f} ({len(hit)}/{len(values)})"
    return f"— ({len(hit)}/{len(values)})"


def worst_hit(values: list[float | None], budget: float) -> str:
    """The rollouts of the last seed to reach a mark ('>budget' if one did not)."""
    return f">{budget:.0f}" if any(v is None for v in values) else f"{max(values):.0f}"


def answer_dt4_change(preset: str, sets: list[str], answer, seed: int = 0) -> float:
    """Relative change of an answer's (noise-free) reward re-simulated at a quarter of the preset's
    time step: the project's rule, a figure moving > 1 % is not a result."""
    cfg = resolve(apply_overrides(load_train_config(preset), [*sets, f"seed={seed}"]))
    x = np.asarray(answer, dtype=float)[None]
    a = float(evaluate(cfg, x).rewards[0])
    b = float(evaluate(cfg, x, sim=dataclasses.replace(cfg.sim, dt=cfg.sim.dt / 4)).rewards[0])
    return abs(a - b) / abs(b)
