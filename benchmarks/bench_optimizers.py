"""Optimisers on the thesis's two trials: PGPE as the thesis set it, PGPE with this project's
defaults, CMA-ES (with and without IPOP restarts; on trial 2 also 15 a generation) and uniform
random search, each at the thesis's budget (trial 1: 1,005 rollouts, trial 2: 830) and at
10,050 rollouts, over 4 seeds. Run: ``python benchmarks/run.py optimizers`` (about 2 hours on two
cores; ``--quick``: one seed, the small budget, a few minutes).

Per trial, optimiser and budget: the final mean's reward and speed (the search distribution's
mean, re-simulated: what the learning returns), the best rollout seen, the final mean's power
per actuator, and the rollouts each run needed before its mean (and its best rollout) first
reached 90 % of the best reward known for the trial in the thesis CPG's parameter space
(``benchmarks/references.json``, ``python benchmarks/run.py references``). The learning curves of all optimisers (the mean's reward against rollouts, median and
range over the seeds) go to ``benchmarks/out/optimizers.png``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import reference_data
from trainings import median_range, run_training

from mubot.report.style import new_figure, save
from mubot.train.config import apply_overrides, load_train_config, resolve

SEEDS = (0, 1, 2, 3)
#: label → (preset, budgets in rollouts: the thesis's, and 10,050)
TRIALS = {"trial 1": ("thesis-trial1", (1005, 10050)), "trial 2": ("thesis-trial2", (830, 10050))}
#: label → the task of benchmarks/references.json its marks are taken against
TASKS = {"trial 1": "thesis-trial1", "trial 2": "thesis-trial2"}
#: label → (preset suffix, extra settings, the trials it runs on)
OPTIMIZERS = {
    "PGPE (thesis)": ("-in-loop", [], ("trial 1", "trial 2")),  # the thesis's settings, every row's in-loop CPG
    "PGPE (mubot)": ("-pgpe", [], ("trial 1", "trial 2")),
    "CMA-ES": ("-cmaes", [], ("trial 1", "trial 2")),
    "CMA-ES, 15 a generation": ("-cmaes", ["optimizer.rollouts=15"], ("trial 2",)),  # trial 1's CMA-ES has 15
    "CMA-ES IPOP": ("-cmaes", ["optimizer.restarts=ipop"], ("trial 1", "trial 2")),
    "random": ("-in-loop", ["optimizer.name=random"], ("trial 1", "trial 2")),
}
OUT = Path(__file__).resolve().parent / "out"


def run(quick: bool = False) -> list[dict]:
    rows = []
    for trial, (preset, budgets) in TRIALS.items():
        for label, (suffix, sets, on) in OPTIMIZERS.items():
            if trial not in on:
                continue
            per_episode = resolve(apply_overrides(load_train_config(preset + suffix), sets)).optimizer.popsize
            for budget in budgets[:1] if quick else budgets:
                episodes = budget // per_episode
                runs = []
                for seed in SEEDS[:1] if quick else SEEDS:
                    r = run_training(preset + suffix, [*sets, f"episodes={episodes}"], seed)
                    runs.append(r)
                rows.append(dict(trial=trial, optimizer=label, budget=episodes * per_episode, runs=runs))
    _figure(rows)
    return rows


def _best_known(rows: list[dict]) -> dict[str, float]:
    """Each trial's best known reward in the thesis CPG's space (benchmarks/references.json)."""
    return {r["trial"]: reference_data.reward(TASKS[r["trial"]], "thesis") for r in rows}


def _rollouts_to(run: dict, column: str, target: float) -> float | None:
    m = run["metrics"]
    hit = np.nonzero(m[column] >= target)[0]
    return float(np.cumsum(m["rollouts"])[hit[0]]) if hit.size else None


def table(rows: list[dict]) -> str:
    best = _best_known(rows)
    out = [f"{'trial':<8} {'optimiser':<14} {'rollouts':>8} {'final-mean reward':>22} {'final-mean m/s':>24} "
           f"{'best seen reward':>22} {'W/act':>6} {'to 90% (mean)':>14} {'to 90% (best)':>14} {'wall s':>7}"]
    for r in rows:
        runs = r["runs"]
        target = 0.9 * best[r["trial"]]
        to_mean = [_rollouts_to(run, "mean_params_reward", target) for run in runs]
        to_best = [_rollouts_to(run, "best_so_far_reward", target) for run in runs]

        def reached(xs):
            hit = [x for x in xs if x is not None]
            return f"{np.median(hit):.0f} ({len(hit)}/{len(xs)})" if hit else f"— (0/{len(xs)})"

        out.append(
            f"{r['trial']:<8} {r['optimizer']:<14} {r['budget']:>8} {median_range(run['final']['reward'] for run in runs):>22} "
            f"{median_range(run['final']['speed_m_s'] for run in runs):>24} "
            f"{median_range(run['metrics']['best_so_far_reward'].max() for run in runs):>22} "
            f"{np.median([run['final']['power_per_actuator_w'] for run in runs]):>6.3f} {reached(to_mean):>14} "
            f"{reached(to_best):>14} {np.median([run['summary']['wall_s'] for run in runs]):>7.0f}")
    out.append("(median (min–max) over the seeds; best known reward: " +
               ", ".join(f"{k} {v:.4g}" for k, v in best.items()) + "; 'to 90 %': median rollouts of the runs that got there,"
               " and how many did; figure: benchmarks/out/optimizers.png)")
    return "\n".join(out)


def _figure(rows: list[dict]) -> None:
    trials = list(dict.fromkeys(r["trial"] for r in rows))
    budgets = sorted({r["budget"] for r in rows})
    fig, axes = new_figure(len(trials), len(budgets), width=6.0 * len(budgets), height=3.6, sharex=False)
    for i, trial in enumerate(trials):
        for j, budget in enumerate(budgets):
            ax = axes[i, j]
            for r in rows:
                if r["trial"] != trial or r["budget"] != budget:
                    continue
                n = min(len(run["metrics"]["episode"]) for run in r["runs"])
                x = np.cumsum(r["runs"][0]["metrics"]["rollouts"][:n])
                y = np.array([run["metrics"]["mean_params_reward"][:n] for run in r["runs"]])
                line = ax.plot(x, np.median(y, axis=0), lw=1.4, label=r["optimizer"])[0]
                ax.fill_between(x, y.min(axis=0), y.max(axis=0), color=line.get_color(), alpha=0.15)
            ax.set_title(f"{trial}, {budget} rollouts")
            ax.set_xlabel("rollouts")
            ax.set_ylabel("reward of the mean")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    OUT.mkdir(exist_ok=True)
    save(fig, OUT / "optimizers.png")
