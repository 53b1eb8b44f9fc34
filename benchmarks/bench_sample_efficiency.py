"""Sample efficiency for the physical robot's budget: Bayesian optimisation against CMA-ES, PGPE
and random search on the thesis's two trials and on trial 1 with the travelling-wave CPG, 200
rollouts a run, 5 seeds, with and without
measurement noise (5 % and 10 % of the best known reward, Gaussian, on every rollout); on the
wave CPG's trial also the libraries' samplers over BO's box with BO's answer (Optuna's GPSampler
and TPESampler, BoTorch's qLogNEI: library_samplers.py; GP and BoTorch need ``mubot[bo-libraries]``).

Per trial, optimiser and noise level: the median rollouts before the optimiser's answer (its
``mean``: the incumbent for BO, the distribution mean for CMA-ES and PGPE, the best measured
rollout for random search) first scored 80 % and 90 % of the best known reward, re-simulated
without noise — what the robot would swim with — and the same for the best *measured* rollout
(under noise, the luckiest measurement, scored on its true reward); with how many seeds got
there within the budget. A seed that did not counts as never in the median (so the median is
shown only when most seeds got there).

Run: ``python benchmarks/bench_sample_efficiency.py [--quick] [--jobs N]`` (each run is cached
in ``benchmarks/out/sample_efficiency/``: a rerun prints the table at once; ``--fresh`` reruns),
or ``python benchmarks/run.py sample-efficiency``. Full: 180 runs; BO's are the slow ones (about
half a minute each on one core), the others seconds (about 25 minutes with ``--jobs 2``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from multiprocessing import Pool
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from sample_efficiency import (BEST_KNOWN, answer_dt4_change, cache_tag, curve_of, median_hits, rollouts_to, run_curve,  # noqa: E402
                               value_at, worst_hit)

OUT = Path(__file__).resolve().parent / "out" / "sample_efficiency"
SEEDS = (0, 1, 2, 3, 4)
BUDGET = 200
NOISES = (0.0, 0.05, 0.10)
#: label → the trial's preset (its PGPE run: the thesis's settings; the travelling-wave CPG's
#: preset is CMA-ES, so its PGPE row switches the optimiser)
TRIALS = {"trial 1": "thesis-trial1", "trial 1, wave CPG": "wave-trial1", "trial 2": "thesis-trial2"}
#: label → (preset suffix, extra settings); every method keeps its preset's rollouts per batch
#: but BO, which takes 5 (a smaller batch is more sample-efficient; 5 still fill a simulated batch)
METHODS = {
    "BO": ("-bo", []),
    "Optuna GP": ("-bo", []),  # library samplers over the BO preset's box, the answer as BO's (library_samplers.py)
    "Optuna TPE": ("-bo", []),
    "BoTorch": ("-bo", []),
    "BO+rep": ("-bo", ["optimizer.replicates=1"]),  # one of each batch of 5 re-measures the incumbent
    "CMA-ES": ("-cmaes", []),
    "PGPE": ("-in-loop", []),  # the thesis's settings with every row's in-loop CPG
    "random": ("-in-loop", ["optimizer.name=random"]),
}
#: (trial preset, method) whose preset is not the pattern above
PRESETS = {("wave-trial1", "CMA-ES"): ("wave-trial1", []), ("wave-trial1", "PGPE"): ("wave-trial1", ["optimizer.name=pgpe"]),
           ("wave-trial1", "random"): ("wave-trial1", ["optimizer.name=random"])}
MARKS = (0.8, 0.9)
#: method → the library sampler it runs (library_samplers.SAMPLERS)
LIBRARIES = {"Optuna GP": "optuna-gp", "Optuna TPE": "optuna-tpe", "BoTorch": "botorch-qlognei"}
LIBRARY_TRIAL = "trial 1, wave CPG"


def preset_of(method: str, trial: str) -> tuple[str, list[str]]:
    """(training preset, --set style settings) of a method on a trial."""
    suffix, sets = METHODS[method]
    return PRESETS.get((TRIALS[trial], method), (TRIALS[trial] + suffix, sets))


def _job(args: tuple) -> dict:
    method, trial, noise, seed, budget, fresh = args
    preset, sets = preset_of(method, trial)
    path = OUT / f"{method.replace(' ', '-')}_{preset}_{cache_tag(noise)}_s{seed}_b{budget}.json"
    if path.is_file() and not fresh:
        return json.loads(path.read_text())
    curve = run_curve(preset, ["sim.threads=1", *sets], seed, budget, noise, BEST_KNOWN[TRIALS[trial]], LIBRARIES.get(method))
    row = {"method": method, "trial": trial, "noise": noise, "seed": seed, "budget": budget,
           **{k: v.tolist() for k, v in curve.items()}}
    OUT.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(row))
    return row


def jobs(quick: bool, fresh: bool = False, trials=None, noises=None, methods=None, n_seeds=None, budget=None) -> list[tuple]:
    seeds = tuple(range(n_seeds)) if n_seeds else (SEEDS[:2] if quick else SEEDS)
    budget = budget or (60 if quick else BUDGET)
    noises = noises if noises is not None else (NOISES[::2] if quick else NOISES)
    # BO first: the long runs start while the pool is fresh; by default the library samplers run on
    # the wave CPG's trial (the robot-learning preset's), where the done-when of issue 28 is measured
    out = [(m, t, n, s, budget, fresh) for m in methods or METHODS for t in trials or TRIALS for n in noises for s in seeds]
    return [j for j in out if methods or j[0] not in (*LIBRARIES, "BO+rep") or j[1] == LIBRARY_TRIAL]


def run(quick: bool = False, n_jobs: int = 1, fresh: bool = False, trials=None, noises=None, methods=None, n_seeds=None,
        budget=None) -> list[dict]:
    todo = jobs(quick, fresh, trials, noises, methods, n_seeds, budget)
    if n_jobs > 1:
        with Pool(n_jobs) as pool:
            return pool.map(_job, todo, chunksize=1)
    return [_job(j) for j in todo]


def table(rows: list[dict]) -> str:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["trial"], r["method"], r["noise"]), []).append(r)
    budget = max(r["budget"] for r in rows)
    head = (f"{'trial':<17} {'method':<10} {'noise':>5} {'answer to 50%':>14} {'answer to 80%':>14} {'answer to 90%':>14} "
            f"{'worst to 90%':>12} {'best to 80%':>12} {'best to 90%':>12} {f'answer @{min(150, budget)}':>20} {f'answer @{budget}':>20} {f'best @{budget}':>20} {'s/batch':>8} {'dt/4':>9}")
    out = [head]
    for (trial, method, noise), runs in groups.items():
        ref = BEST_KNOWN[TRIALS[trial]]
        curves = [curve_of(r) for r in runs]
        cells = [median_hits([rollouts_to(c, key, f * ref, budget) for c in curves]) for key, f in
                 (("rec", 0.5), ("rec", 0.8), ("rec", 0.9), ("best", 0.8), ("best", 0.9))]

        def share(key: str, n: int) -> str:
            v = np.array([value_at(c, key, n) for c in curves]) / ref
            return f"{np.median(v):.0%} ({v.min():.0%}–{v.max():.0%})"

        worst = worst_hit([rollouts_to(c, "rec", 0.9 * ref, budget) for c in curves], budget)
        dt4 = _dt4(trial, method, curves, 0.9 * ref, budget)
        out.append(f"{trial:<17} {method:<10} {noise:>5.0%} " + " ".join(f"{c:>14}" for c in cells[:3]) + f" {worst:>12} "
                   + " ".join(f"{c:>12}" for c in cells[3:]) + f" {share('rec', min(150, budget)):>20} {share('rec', budget):>20} "
                   f"{share('best', budget):>20} {np.median([np.mean(r['ask_s']) for r in runs]):>8.2f} {dt4:>9}")
    out.append(f"(rollouts: median over {len(next(iter(groups.values())))} seeds, a miss counting as never, and how many "
               f"seeds got there within {budget} rollouts; worst: the last seed to get there; 'answer': the optimiser's mean re-simulated without noise, "
               f"'best': the true reward of the best measured rollout; @N: share of the best known after N rollouts, "
               f"median (min–max); best known: " + ", ".join(f"{t} {BEST_KNOWN[p]:.4g}" for t, p in TRIALS.items())
               + "; s/batch: ask + tell, wall-clock; dt/4: the largest change of an answer's reward re-simulated at a quarter "
               "of the step, over every seed's answer when it first reached 90 % and after the budget)")
    return "\n".join(out)


def _dt4(trial: str, method: str, curves: list[dict], target: float, budget: int) -> str:
    """The largest relative change at dt/4 of the answers (at the first 90 % and at the budget)."""
    if any("answer" not in c for c in curves):
        return "—"  # a run cached before the answers were kept
    preset, sets = preset_of(method, trial)
    changes = []
    for c in curves:
        hit = rollouts_to(c, "rec", target, budget)
        last = int(np.searchsorted(c["rollouts"], budget, side="right")) - 1
        rows = {last} | ({int(np.nonzero(c["rollouts"] == hit)[0][0])} if hit is not None else set())
        changes += [answer_dt4_change(preset, ["sim.threads=1", *sets], c["answer"][i]) for i in rows]
    return f"{max(changes):.2%}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="2 seeds, 60 rollouts, noise 0 and 10 %%")
    ap.add_argument("--jobs", type=int, default=1, help="runs in parallel (processes)")
    ap.add_argument("--fresh", action="store_true", help="ignore cached runs")
    ap.add_argument("--trial", action="append", choices=list(TRIALS), help="only this trial (repeatable)")
    ap.add_argument("--noise", action="append", type=float, help="only this noise level (repeatable)")
    ap.add_argument("--method", action="append", choices=list(METHODS),
                    help="only this method (repeatable; the library samplers Optuna GP, Optuna TPE and BoTorch run only when named)")
    ap.add_argument("--seeds", type=int, help="seeds 0..N-1 instead of the suite's")
    ap.add_argument("--budget", type=int, help="rollouts a run instead of the suite's")
    args = ap.parse_args(argv)
    print(table(run(args.quick, args.jobs, args.fresh, args.trial, args.noise, args.method, args.seeds, args.budget)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
