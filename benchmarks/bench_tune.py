"""30 trials of ``mubot tune examples/tune-trial1.toml`` (PGPE's step sizes and sampling for
trial 1 at the thesis's budget) against the thesis preset itself (thesis-trial1-in-loop, the example's base), and the best settings trained
again from the written ``best.toml``. Run: ``python benchmarks/run.py tune`` (minutes)."""

from __future__ import annotations

import tempfile
import time
from dataclasses import replace
from pathlib import Path

from mubot.cluster.study import run_tune
from mubot.cluster.tune import load_tune
from mubot.train.config import load_train_config, resolve
from mubot.train.loop import train

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "tune-trial1.toml"


def run(quick: bool = False) -> list[dict]:
    tune = load_tune(EXAMPLE)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        thesis = train(resolve(load_train_config("thesis-trial1-in-loop")), Path(tmp) / "thesis")
        t_thesis = time.perf_counter() - t0
        if quick:
            tune = replace(tune, trials=6)
        res = run_tune(tune, Path(tmp) / "study")
        again = train(resolve(load_train_config(res["best_toml"])), Path(tmp) / "again")
    return [dict(thesis=thesis, t_thesis=t_thesis, tune=res, again=again)]


def table(rows: list[dict]) -> str:
    r = rows[0]
    t, res, a = r["thesis"], r["tune"], r["again"]
    out = [f"{'':<34} {'final reward':>12} {'final speed m/s':>15} {'wall s':>8}",
           f"{'thesis-trial1 preset':<34} {t['final_reward']:>12.4f} {t['final_speed_m_s']:>15.4f} {r['t_thesis']:>8.1f}",
           f"{'best of ' + str(res['trials']) + ' trials (' + str(res['pruned']) + ' pruned)':<34} "
           f"{res['best_value']:>12.4f} {'':>15} {res['wall_s']:>8.1f}",
           f"{'best.toml trained again':<34} {a['final_reward']:>12.4f} {a['final_speed_m_s']:>15.4f} {a['wall_time_s']:>8.1f}",
           "best settings: " + ", ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}" for k, v in res["best_params"].items()),
           "importance: " + ", ".join(f"{k} {v:.2f}" for k, v in res["importance"].items())]
    return "\n".join(out)
