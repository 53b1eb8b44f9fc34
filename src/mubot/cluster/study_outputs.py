"""A study's outputs: which trials count (an interrupted trial's rerun stands for it), best.toml,
trials.csv and importance.png."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

import tomli_w

from ..errors import ConfigError
from ..plain import plain
from ..report.style import plt, save
from ..train.rundir import write_atomic
from .tune import Dimension, Tune

try:  # optional: pip install ".[cluster]"
    import optuna
except ImportError:  # pragma: no cover - depends on the environment
    optuna = None

__all__ = ["write_outputs", "interrupted", "counted"]


def interrupted(t) -> bool:
    """A trial that did not end by itself: killed (left running) or stopped by Ctrl-C."""
    return t.state == optuna.trial.TrialState.FAIL and "error" not in t.user_attrs

def counted(study) -> list:
    """The study's trials but the interrupted ones (their reruns stand in for them)."""
    return [t for t in study.get_trials(deepcopy=False) if not interrupted(t)]

def write_outputs(study, tune: Tune, root: Path) -> dict[str, Any]:
    kept = counted(study)
    done = [t for t in kept if t.state == optuna.trial.TrialState.COMPLETE]
    if not done:
        raise ConfigError("mubot tune: no trial completed (all pruned or failed)")
    best = study.best_trial
    table = tune.table(best.params, tune.seeds[0])
    table["name"] = f"{tune.name}-best"
    table["description"] = (f"settings found by mubot tune ({len(kept)} trials, trial {best.number}: "
                            f"{tune.objective} {best.value:.6g})")
    write_atomic(root / "best.toml", "# mubot train best.toml reproduces the best trial (seed "
                 f"{tune.seeds[0]})\n" + tomli_w.dumps(plain(table)))
    buf = io.StringIO()
    keys = [d.key for d in tune.space]
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["trial", "state", *keys, tune.objective, "episodes_run", "rerun_of"])
    for t in study.trials:
        w.writerow([t.number, "interrupted" if interrupted(t) else t.state.name.lower(), *(t.params.get(k) for k in keys),
                    "" if t.value is None else repr(t.value), max(t.intermediate_values, default=0),
                    t.user_attrs.get("rerun_of", "")])
    write_atomic(root / "trials.csv", buf.getvalue())
    importance = optuna.importance.get_param_importances(study) if len(done) > 1 and len(keys) > 1 else {k: 1.0 for k in keys}
    _figure(study, tune, importance, root / "importance.png")
    return {"best_value": best.value, "best_trial": best.number, "best_params": best.params, "importance": importance,
            "trials": len(kept), "completed": len(done),
            "pruned": sum(t.state == optuna.trial.TrialState.PRUNED for t in kept),
            "interrupted": len(study.trials) - len(kept)}


def _figure(study, tune: Tune, importance: dict[str, float], path: Path) -> None:
    """Importance of each setting (left) and each completed trial's settings against its value,
    as parallel coordinates on [0, 1] (right)."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 3.8))
    names = list(importance)
    a.barh(names[::-1], [importance[n] for n in names][::-1])
    a.set_xlabel("importance (PED-ANOVA)")
    done = [t for t in study.trials if t.value is not None]
    vals = [t.value for t in done]
    lo, hi = min(vals), max(vals)
    cmap = plt.get_cmap("viridis")
    for t in done:
        ys = [_unit(d, t.params[d.key]) for d in tune.space]
        b.plot(range(len(ys)), ys, color=cmap((t.value - lo) / (hi - lo) if hi > lo else 1.0), alpha=0.8, lw=1)
    b.set_xticks(range(len(tune.space)), [d.key for d in tune.space], rotation=15, fontsize=8)
    b.set_ylabel("setting (0 = low, 1 = high)")
    b.set_title(f"trials coloured by {tune.objective} ({lo:.3g} … {hi:.3g})", fontsize=9)
    fig.tight_layout()
    save(fig, path)


def _unit(d: Dimension, v: Any) -> float:
    if d.choices is not None:
        return d.choices.index(v) / max(1, len(d.choices) - 1)
    if d.log:
        return (math.log(v) - math.log(d.low)) / (math.log(d.high) - math.log(d.low))
    return (v - d.low) / (d.high - d.low)
