"""Run mubot's benchmarks and print their tables: ``python benchmarks/run.py [NAME ...] [--quick]``.

NAME: sim (simulator throughput vs MuJoCo+NumPy), convergence (time-step study), phase (CPG
phase lags against coupling), train (the thesis's two trials end to end), env (Gymnasium steps/s vs Swimmer-v5),
modelling (how each modelling choice moves two gaits' speeds), gaits (the best sine gait beside the
learned travelling-wave CPG), optimizers (PGPE, CMA-ES and random
search on both trials, two budgets, four seeds: hours), cluster (an episode's rollouts over Ray
actors against this process), tune (30 Optuna trials on trial 1 against the thesis preset),
turning (steering asymmetry against turn rate and radius; the heading controller's step response),
perf (the performance table of docs/results.md: trial 1 warm and cold, against MuJoCo, B = 1,000, animate),
step (the step's cost by part, this tree against a baseline commit, in one run),
sample-efficiency (BO against CMA-ES, PGPE and random at a physical robot's budget, with noise),
noisy-robot (issue 28: wave-trial1-bo against Optuna's GP and TPE and BoTorch, 8 seeds, 5 % and 10 % noise),
warm-start (rollouts a simulated optimum saves on a mis-modelled stand-in robot), tracking
(mubot track on synthetic tank videos against the simulator's own trajectory),
references (each task's best known gait in each parameter space, written to benchmarks/references.json),
seeds (8 seeds of every training preset: median, IQR, worst, each run verified at a quarter of the
step), thesis (what moves the Table 4-1 speed: the 20 Hz hold, the body values, the stop model, the time
step), morphology (body mass, tail and head shape, segment count against the learned speed and cost of
transport, the gait re-learned per body; the co-designed body against mubot-5's best gait). No NAME: the suites of minutes; ``all``: every one.
Timings are wall-clock on this machine; compare ratios within one run.
"""

from __future__ import annotations

import argparse
import importlib
import os
import platform
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

SUITES = {
    "sim": "bench_sim",
    "convergence": "convergence",
    "phase": "phase_study",
    "train": "bench_train",
    "env": "bench_env",
    "gaits": "bench_gaits",
    "optimizers": "bench_optimizers",
    "modelling": "modelling",
    "cluster": "bench_cluster",
    "tune": "bench_tune",
    "turning": "bench_turning",
    "perf": "bench_perf",
    "step": "bench_step",
    "sample-efficiency": "bench_sample_efficiency",
    "noisy-robot": "bench_noisy_robot",
    "warm-start": "bench_warm_start",
    "tracking": "bench_tracking",
    "references": "references",
    "seeds": "bench_seeds",
    "thesis": "thesis_numbers",
    "morphology": "morphology",
}
#: what a plain ``run.py`` runs: the suites of minutes (gaits and optimizers train for hours)
DEFAULT = ("sim", "convergence", "phase", "train", "env", "modelling", "turning")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("names", nargs="*", help="suites to run (default: the fast ones; all: every one)")
    ap.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke run")
    ap.add_argument("--list", action="store_true", help="list the suites")
    args = ap.parse_args(argv)
    if args.list:
        print("\n".join(SUITES))
        return 0
    names = list(SUITES) if args.names == ["all"] else (args.names or list(DEFAULT))
    for n in names:
        if n not in SUITES:
            ap.error(f"unknown suite {n!r}; suites: {', '.join(SUITES)}")
    print(f"# mubot benchmarks — {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"python {platform.python_version()}")
    for n in names:
        mod = importlib.import_module(SUITES[n])
        t0 = time.perf_counter()
        rows = mod.run(quick=args.quick)
        print(f"\n## {n}  ({time.perf_counter() - t0:.1f} s)\n")
        print(mod.table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
