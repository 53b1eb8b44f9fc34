"""Sim-to-real warm start, with the simulator standing in for the robot: the "real" robot is
mubot-5 with other fluid coefficients (lateral drag c_d 2.5 instead of 1.75, skin friction c_f
0.02 instead of 0.01, added mass c_m 0.8 instead of 1.0: a model that got the hydrodynamics
wrong), the simulated optimum is trial 1's best known on the nominal model. Each optimiser
learns trial 1 on the "real" robot for 200 rollouts, 5 seeds, cold (the thesis's Table 4-1
start, the whole box) and warm (from the simulated optimum: BO searches the box mean ± 3 σ of
the CPG's search sigma, its first rollout the optimum itself; CMA-ES starts there with step
0.1 of the box instead of 0.25); the table gives the rollouts each needs to reach 80 % and
90 % of the real robot's best known reward, and what the warm start saves.

In a training configuration the warm start is ``cpg = "RUN/cpg_learned.toml"`` (a simulated
run's learned CPG: its parameters are the mean, its search sigma the width) with ``--set
optimizer.prior=mean``; here the parameters are set inline so the benchmark stands alone.

Run: ``python benchmarks/bench_warm_start.py [--quick] [--jobs N]`` (runs cached in
``benchmarks/out/warm_start/``), or ``python benchmarks/run.py warm-start``.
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

import reference_data  # noqa: E402
from mubot.train.config import apply_overrides, load_train_config, resolve  # noqa: E402
from mubot.train.loop import evaluate  # noqa: E402
from sample_efficiency import cache_tag, curve_of, median_hits, rollouts_to, run_curve, value_at  # noqa: E402

OUT = Path(__file__).resolve().parent / "out" / "warm_start"
SEEDS = (0, 1, 2, 3, 4)
BUDGET = 200
NOISES = (0.0, 0.10)
#: the stand-in for the physical robot: mubot-5 with mis-modelled fluid coefficients
STAND_IN = "mubot-5-stand-in"
REAL = reference_data.STAND_INS[STAND_IN]
#: trial 1's best rollout on the nominal model (CMA-ES IPOP, 10,050 rollouts, seed 0: ``mubot train
#: thesis-trial1-cmaes --set optimizer.restarts=ipop --episodes 670``), inside the presets' box
SIM_OPTIMUM = {"b": 1.1995067966511797, "tau1": 0.006583962832374248, "tau2": 0.12761601639768017,
               "a": 1.4048890050250573, "w": 0.0059644775375739855, "u": 29.998771815092642}
#: the real robot's best known trial-1 reward, from benchmarks/references.json (``python
#: benchmarks/run.py references``: CMA-ES from the simulated optimum in the thesis CPG's space)
REAL_BEST_KNOWN = reference_data.reward("thesis-trial1", "thesis", robot=STAND_IN)
WARM = [f"cpg.parameters.{k}={v!r}" for k, v in SIM_OPTIMUM.items()]
#: label → (preset, extra settings)
METHODS = {
    "BO cold": ("thesis-trial1-bo", []),
    "BO warm": ("thesis-trial1-bo", [*WARM, "optimizer.prior=mean", "optimizer.prior_width=3.0"]),
    "CMA-ES cold": ("thesis-trial1-cmaes", []),
    "CMA-ES warm": ("thesis-trial1-cmaes", [*WARM, "optimizer.sigma0=0.1"]),
}


def _job(args: tuple) -> dict:
    method, noise, seed, budget, fresh = args
    path = OUT / f"{method.replace(' ', '-')}_{cache_tag(noise)}_s{seed}_b{budget}.json"
    if path.is_file() and not fresh:
        return json.loads(path.read_text())
    preset, sets = METHODS[method]
    curve = run_curve(preset, ["sim.threads=1", *REAL, *sets], seed, budget, noise, REAL_BEST_KNOWN)
    row = {"method": method, "noise": noise, "seed": seed, "budget": budget, **{k: v.tolist() for k, v in curve.items()}}
    OUT.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(row))
    return row


def run(quick: bool = False, n_jobs: int = 1, fresh: bool = False, noises=None, methods=None) -> list[dict]:
    seeds, budget = (SEEDS[:2], 60) if quick else (SEEDS, BUDGET)
    todo = [(m, n, s, budget, fresh) for m in methods or METHODS for n in noises or (NOISES[:1] if quick else NOISES)
            for s in seeds]
    if n_jobs > 1:
        with Pool(n_jobs) as pool:
            return pool.map(_job, todo, chunksize=1)
    return [_job(j) for j in todo]


def _hits(runs: list[dict], key: str, target: float) -> list[float | None]:
    return [rollouts_to(curve_of(r), key, target, r["budget"]) for r in runs]


def table(rows: list[dict]) -> str:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["method"], r["noise"]), []).append(r)
    out = [f"{'method':<12} {'noise':>5} {'answer to 80%':>14} {'answer to 90%':>14} {'best to 80%':>12} {'best to 90%':>12} "
           f"{'answer @ 50':>12} {'answer @ budget':>16}"]
    for (method, noise), runs in groups.items():
        cells = [median_hits(_hits(runs, key, f * REAL_BEST_KNOWN)) for key in ("rec", "best") for f in (0.8, 0.9)]
        at50 = np.median([value_at(curve_of(r), "rec", 50) for r in runs]) / REAL_BEST_KNOWN
        final = np.median([value_at(curve_of(r), "rec", r["budget"]) for r in runs]) / REAL_BEST_KNOWN
        out.append(f"{method:<12} {noise:>5.0%} {cells[0]:>14} {cells[1]:>14} {cells[2]:>12} {cells[3]:>12} {at50:>12.0%} {final:>16.0%}")
    out.append(f"(real robot: mubot-5 with {', '.join(s.removeprefix('robot.hydrodynamics.') for s in REAL)}; its best known reward "
               f"{REAL_BEST_KNOWN:.4g}; the simulated optimum scores {_sim_optimum_on_real():.4g} there before any rollout; "
               f"rollouts: median over the seeds, a miss counting as never, (seeds that got there))")
    return "\n".join(out)


def _sim_optimum_on_real() -> float:
    cfg = resolve(apply_overrides(load_train_config("thesis-trial1-in-loop"), [*REAL, *WARM]))
    return float(evaluate(cfg, cfg.space.defaults()[None]).rewards[0])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="2 seeds, 60 rollouts, no noise")
    ap.add_argument("--jobs", type=int, default=1, help="runs in parallel (processes)")
    ap.add_argument("--fresh", action="store_true", help="ignore cached runs")
    ap.add_argument("--noise", action="append", type=float, help="only this noise level (repeatable)")
    ap.add_argument("--method", action="append", choices=list(METHODS), help="only this method (repeatable)")
    args = ap.parse_args(argv)
    print(table(run(args.quick, args.jobs, args.fresh, args.noise, args.method)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
