"""The seed spread of every training preset the docs quote: 8 seeds each (0–7), the final mean's
reward and speed (what a training returns), its median, interquartile range and worst seed, and
each run's own verification (final.json's ``verification`` block: the answer re-simulated at a
quarter of the step and from perturbed starts). Run: ``python benchmarks/run.py seeds``
(``--quick``: two seeds of trial 1's presets); ``python benchmarks/bench_seeds.py [--markdown]
[--seeds N] SPEC ...`` runs the named rows only, a SPEC being a preset or a preset with
``--set`` overrides joined by commas (``thesis-trial1,robot=mubot-5-thesis``).

Each run is cached under ``benchmarks/out/seeds/`` by preset, seed and a hash of its resolved
configuration, so a changed preset is trained again and an interrupted study resumes. A cached
row keeps the final mean's parameters, gait and the learned CPG file (``cpg_learned``), so the
bad seeds of a spread can be looked at and re-simulated without training again."""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import tempfile
from pathlib import Path

import numpy as np

from mubot.sim import SimConfig
from mubot.train.config import apply_overrides, load_train_config, resolve
from mubot.train.loop import evaluate, train
from mubot.train.rundir import read_json

SEEDS = tuple(range(8))
#: row spec → the trial whose task it learns (the rows of docs/results.md's tables); a spec is a
#: preset, or a preset and its ``--set`` overrides joined by commas
PRESETS = {
    "thesis-trial1": "trial 1",
    "thesis-trial1-in-loop": "trial 1",
    "thesis-trial1-pgpe": "trial 1",
    "fast": "trial 1",
    "wave-trial1": "trial 1",
    "thesis-trial1,robot=mubot-5-thesis": "trial 1",
    "thesis-trial2": "trial 2",
    "thesis-trial2-in-loop": "trial 2",
    "thesis-trial2-pgpe": "trial 2",
    "fast-trial2": "trial 2",
    "wave-trial2": "trial 2",
    "thesis-trial2,robot=mubot-5-thesis": "trial 2",
}
OUT = Path(__file__).resolve().parent / "out" / "seeds"
#: a re-simulated figure that moves by more than this at a quarter of the step is not a result
TOLERANCE = 0.01


def parse_spec(spec: str) -> tuple[str, list[str]]:
    """``"preset,key=value,..."`` → (preset, ["key=value", ...]); a comma inside brackets, braces
    or quotes belongs to its value (``wave-trial1,cpg_bounds.tau1=[0.001,0.2]``)."""
    parts, depth, quote, cur = [], 0, None, ""
    for ch in spec:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
            continue
        cur += ch
    preset, *sets = [s.strip() for s in [*parts, cur] if s.strip()]
    return preset, sets


def label(spec: str) -> str:
    """The row's name as a command's arguments: ``thesis-trial1 --set robot=mubot-5-thesis``."""
    preset, sets = parse_spec(spec)
    return " ".join([preset, *(f"--set {s}" for s in sets)])


def _key(spec: str, seed: int) -> tuple[Path, object]:
    preset, sets = parse_spec(spec)
    cfg = resolve(apply_overrides(load_train_config(preset), [*sets, f"seed={seed}"]))
    digest = hashlib.sha256(cfg.to_toml().encode()).hexdigest()[:12]
    tag = re.sub(r"[^A-Za-z0-9.=-]+", "_", "+".join([preset, *sets]))
    return OUT / f"{tag}-{seed}-{digest}.json", cfg


def _cached_path(path: Path) -> Path | None:
    """The cached run of ``path``'s seed and configuration hash, under whichever row name it was
    trained (a preset's earlier configuration is found by the overrides that restore it)."""
    if path.is_file():
        return path
    suffix = "-".join(path.name.rsplit("-", 2)[-2:])
    return next(iter(sorted(OUT.glob(f"*-{suffix}"))), None) if OUT.is_dir() else None


def run_one(spec: str, seed: int) -> dict:
    """One training (cached): its final mean's reward, speed, parameters and gait, the learned CPG
    file and its verification block."""
    path, cfg = _key(spec, seed)
    found = _cached_path(path)
    if found is not None:
        return json.loads(found.read_text())
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        summary = train(cfg, run_dir)
        final = read_json(run_dir / "final.json")
        best = read_json(run_dir / "best.json")
        learned = (run_dir / "cpg_learned.toml").read_text(encoding="utf-8")
    fin = final["final"]
    row = {"preset": spec, "seed": seed, "reward": summary["final_reward"], "speed": summary["final_speed_m_s"],
           "power": summary.get("final_power_per_actuator_w"), "wall_s": summary["wall_time_s"],
           "lateral_speed": summary.get("final_lateral_speed_m_s"), "parameters": fin.get("parameters"),
           "sigma": fin.get("sigma"), "gait": fin.get("gait"),
           "final": {k: v for k, v in fin.items() if k not in ("parameters", "sigma", "gait")}, "best_reward": best.get("reward"),
           "fastest_m_s": best.get("fastest_m_s"), "cpg_learned": learned, "verification": final.get("verification"),
           "answer": final.get("answer")}
    OUT.mkdir(parents=True, exist_ok=True)
    tmp_path = path.with_suffix(".tmp")
    tmp_path.write_text(json.dumps(row))
    os.replace(tmp_path, path)  # whole or not at all: a killed study resumes with what it finished
    return row


def cached(spec: str, seed: int) -> dict | None:
    """The cached run of (spec, seed), or None (nothing is trained)."""
    found = _cached_path(_key(spec, seed)[0])
    return json.loads(found.read_text()) if found is not None else None


def run(quick: bool = False, presets: list[str] | None = None, seeds: tuple[int, ...] = SEEDS,
        cached_only: bool = False) -> list[dict]:
    """Rows of ``presets`` (default: every one listed) over ``seeds``; ``cached_only``: the cached runs
    only, none trained (rows without any are left out)."""
    names = presets or [p for p, t in PRESETS.items() if not quick or t == "trial 1"]
    seeds = seeds[:2] if quick else seeds
    rows = []
    for p in names:
        runs = [x for x in (cached(p, s) for s in seeds) if x] if cached_only else [run_one(p, s) for s in seeds]
        if not runs:
            continue
        rows.append({"preset": p, "trial": PRESETS.get(p, "trial 2" if "trial2" in p else "trial 1"), "runs": runs})
    return rows


def _rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-3)


def dt4_changes(run: dict) -> tuple[float, float]:
    """(speed, reward) relative change of the run's answer from dt to dt/4 (its verification)."""
    v = run.get("verification") or {}
    s, r = v.get("speeds_m_s"), v.get("rewards")
    if not s or not r:
        return float("nan"), float("nan")
    return _rel(s[0], s[2]), _rel(r[0], r[2])


def _q(v: np.ndarray, fmt: str) -> tuple[str, str, str]:
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return format(med, fmt), format(q1, fmt), format(q3, fmt)


def summary(r: dict) -> dict:
    """The row's figures: median, IQR, worst seed of reward, speed and power; the verification's counts."""
    runs = r["runs"]
    rew = np.array([x["reward"] for x in runs])
    spd = np.array([x["speed"] for x in runs])
    pwr = np.array([x["power"] if x["power"] is not None else np.nan for x in runs])
    worst = int(np.argmin(rew))
    ch = np.array([dt4_changes(x) for x in runs])
    ver = [x["verification"] or {} for x in runs]
    rest = np.array([(v.get("speeds_m_s") or [np.nan] * 3)[2] for v in ver])
    return {"rest_dt4": rest, "n": len(runs), "reward": rew, "speed": spd, "power": pwr, "worst": worst, "worst_seed": runs[worst]["seed"],
            "dt4_speed": ch[:, 0], "dt4_reward": ch[:, 1],
            "moved": int(np.sum(np.nanmax(ch, axis=1) > TOLERANCE)),
            "start_sensitive": sum(bool(v.get("start_sensitive")) for v in ver),
            "fell_back": [x["seed"] for x in runs if (x.get("answer") or {}).get("episode") is not None]}


def _pct(x: float) -> str:
    return f"{100 * x:.0f} %" if x >= 0.1 else f"{100 * x:.2g} %"


def _cells(r: dict) -> dict:
    s = summary(r)
    m, a, b = _q(s["reward"], ".4g")
    sm, sa, sb = _q(s["speed"], ".4g")
    finite = np.isfinite(s["power"])
    pm, pa, pb = _q(s["power"][finite], ".3g") if finite.any() else ("-", "-", "-")
    n = s["n"]
    rest = s["rest_dt4"][np.isfinite(s["rest_dt4"])]
    rm, ra, rb = _q(rest, ".4g") if rest.size else ("-", "-", "-")
    return {"rest": f"{rm} [{ra}–{rb}], worst {rest.min():.4g}" if rest.size else "-", "row": label(r["preset"]), "n": str(n), "reward": f"{m} [{a}–{b}]",
            "worst": f"{s['reward'][s['worst']]:.4g} (seed {s['worst_seed']})", "speed": f"{sm} [{sa}–{sb}]",
            "worst_speed": f"{s['speed'][s['worst']]:.4g}", "power": f"{pm} [{pa}–{pb}]",
            "dt4": f"{_pct(np.nanmax(s['dt4_speed']))}, {_pct(np.nanmax(s['dt4_reward']))}",
            "moved": f"{s['moved']} of {n}", "start": f"{s['start_sensitive']} of {n}",
            "answer": (f"{len(s['fell_back'])} of {n} (seed {', '.join(map(str, s['fell_back']))})" if s["fell_back"] else f"0 of {n}"),
            "result": "; ".join([*([f"**no**: {s['moved']} of {n} seeds move > 1 % at dt/4"] if s["moved"] else []),
                                *([f"**no**: {n} seeds, fewer than {len(SEEDS)}"] if n < len(SEEDS) else [])]) or "yes"}


COLUMNS = (("row", "row", 48), ("n", "seeds", 5), ("reward", "reward: median [IQR]", 26), ("worst", "worst (seed)", 17),
           ("speed", "speed m/s: median [IQR]", 26), ("worst_speed", "worst's speed", 13),
           ("rest", "from rest at dt/4 m/s: median [IQR], worst", 44), ("power", "power W/actuator: median [IQR]", 30), ("dt4", "dt/4 max (speed, reward)", 24),
           ("start", "start-sensitive", 15), ("answer", "answer fell back", 16), ("result", "a result?", 30))
NOTE = ("final mean: the search distribution's mean re-simulated (what a training returns; with [evaluation] "
        "starts > 1 the mean over those starts); from rest at dt/4: the final mean from rest (with the run's soft "
        "start) at a quarter of the step (the verification block); answer fell back: runs whose final mean moved by more than 1 % at dt/4, so that their answer is the best of the last 10 episode means that do not ([verification] fallback, final.json's answer block); dt/4: the largest "
        "|x(dt) − x(dt/4)| / |x(dt/4)| of the final mean's speed and reward over the seeds (each run's verification "
        "block); a result?: no where a seed's speed or reward moves by more than 1 % there (the row's figures are "
        "then not results); start-sensitive: runs whose 8 perturbed starts swim more than 1 % from the start from rest")


def table(rows: list[dict]) -> str:
    cells = [_cells(r) for r in rows]
    out = [" ".join(f"{h:>{w}}" if k != "row" else f"{h:<{w}}" for k, h, w in COLUMNS)]
    out += [" ".join(f"{c[k]:>{w}}" if k != "row" else f"{c[k]:<{w}}" for k, _, w in COLUMNS) for c in cells]
    return "\n".join([*out, f"({NOTE})"])


def markdown(rows: list[dict]) -> str:
    """The table as docs/results.md shows it."""
    out = ["| " + " | ".join(h for _, h, _ in COLUMNS) + " |", "|" + " --- |" * len(COLUMNS)]
    for c in (_cells(r) for r in rows):
        out.append("| " + " | ".join(f"`{c[k]}`" if k == "row" else c[k] for k, _, _ in COLUMNS) + " |")
    return "\n".join(out)


def detail(rows: list[dict]) -> str:
    """Each seed of each row: its final mean's figures, gait and parameters (what a bad seed converged to)."""
    out = ["| row | seed | reward | speed m/s | lateral m/s | W/actuator | Hz | phase lags rad | time on clip | dt/4 speed, reward | "
           "parameters |", "|" + " --- |" * 11]
    for r in rows:
        for x in sorted(r["runs"], key=lambda x: x["reward"]):
            g, p = x.get("gait") or {}, x.get("parameters") or {}
            lags = ", ".join(f"{v:.2f}" for v in g.get("phase_lags_rad", []))
            ds, dr = dt4_changes(x)
            lat = x.get("lateral_speed")
            out.append(f"| `{label(r['preset'])}` | {x['seed']} | {x['reward']:.4g} | {x['speed']:.4g} | "
                       f"{'-' if lat is None else format(lat, '.2g')} | {x['power'] or float('nan'):.3g} | "
                       f"{g.get('frequency_hz', float('nan')):.3g} | {lags} | {g.get('time_on_clip', float('nan')):.2f} | "
                       f"{_pct(ds)}, {_pct(dr)} | " + ", ".join(f"{k} {v:.4g}" for k, v in p.items()) + " |")
    return "\n".join(out)


def needle(rows: list[dict], rel: float = 1e-3, k: int = 16) -> str:
    """How sharp each seed's answer is: its final mean's reward beside the rewards of ``k`` copies
    of it with every parameter moved by a relative N(0, ``rel``) (seeded), in the run's own task."""
    out = [f"| row | seed | reward | {k} neighbours ±{100 * rel:g} %: median [min–max] | lateral speed of the neighbours mm/s |",
           "| --- | --- | --- | --- | --- |"]
    for r in rows:
        preset, sets = parse_spec(r["preset"])
        for x in sorted(r["runs"], key=lambda x: x["reward"]):
            if not x.get("parameters"):
                continue
            cfg = resolve(apply_overrides(load_train_config(preset), [*sets, f"seed={x['seed']}"]))
            x0 = np.array([x["parameters"][n] for n in cfg.space.names])
            X = x0 * (1 + rel * np.random.default_rng(x["seed"]).standard_normal((k, x0.size)))
            X = np.clip(np.vstack([x0, X]), cfg.space.lower(), cfg.space.upper())
            ev = evaluate(cfg, X)
            rw, vy = ev.rewards, 1e3 * ev.metrics["mean_lateral_speed_m_s"][1:]
            out.append(f"| `{label(r['preset'])}` | {x['seed']} | {rw[0]:.4g} | {np.median(rw[1:]):.3g} "
                       f"[{rw[1:].min():.3g}–{rw[1:].max():.3g}] | {vy.min():.2g} to {vy.max():.2g} |")
    return "\n".join(out)


def power_dt4(rows: list[dict]) -> str:
    """Each row's final means' power per actuator re-simulated at dt and dt/4 (the verification
    block re-simulates speed and reward only): the largest relative change."""
    out = ["| row | seeds | power W/actuator at dt: median [min–max] | largest change at dt/4 |", "| --- | --- | --- | --- |"]
    for r in rows:
        preset, sets = parse_spec(r["preset"])
        runs = [x for x in r["runs"] if x.get("parameters")]
        cfg = resolve(apply_overrides(load_train_config(preset), sets))
        X = np.array([[x["parameters"][n] for n in cfg.space.names] for x in runs])
        p = [evaluate(cfg, X, sim=SimConfig(duration=cfg.sim.duration, dt=dt, record_rate=cfg.sim.record_rate))
             .metrics["mean_power_per_actuator_w"] for dt in (cfg.sim.dt, cfg.sim.dt / 4)]
        change = float(np.max(np.abs(p[0] - p[1]) / p[1]))
        out.append(f"| `{label(r['preset'])}` | {len(runs)} | {np.median(p[0]):.3g} [{p[0].min():.3g}–{p[0].max():.3g}] | {_pct(change)} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("specs", nargs="*", help="rows: PRESET or PRESET,KEY=VALUE,... (default: every preset listed)")
    ap.add_argument("--seeds", type=int, default=len(SEEDS), help="seeds 0..N-1 (default 8)")
    ap.add_argument("--markdown", action="store_true", help="the table as markdown")
    ap.add_argument("--detail", action="store_true", help="each seed's figures, gait and parameters (markdown)")
    ap.add_argument("--needle", action="store_true", help="each seed's answer beside 16 neighbours 0.1 %% away (markdown)")
    ap.add_argument("--power-dt4", action="store_true", help="each row's power per actuator at dt and dt/4 (markdown)")
    ap.add_argument("--cached", action="store_true", help="only the runs already cached (trains nothing)")
    args = ap.parse_args(argv)
    rows = run(presets=args.specs or None, seeds=tuple(range(args.seeds)), cached_only=args.cached)
    print(power_dt4(rows) if args.power_dt4 else needle(rows) if args.needle else detail(rows) if args.detail else markdown(rows) if args.markdown else table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
