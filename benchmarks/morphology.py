"""The morphology study (issue 27; thesis ch. 6): how body mass, the tail's shape, the head's shape
and the segment count (5, 7, 9) change the best learned speed and cost of transport, the gait
re-learned on every body, and the co-designed body (``codesign-trial1``) against the best gait
known on the fixed mubot-5 body under the same constraints. Run: ``python benchmarks/run.py
morphology`` (``--quick``: one seed, a few episodes); ``python benchmarks/morphology.py
[--markdown] [--figures DIR] [--codesign] [--robust] [--cached]`` (``--codesign``: a line a seed of the
co-design rows; ``--robust``: codesign-trial1 trained on the robust objective, ``evaluation.starts = 2``,
beside the plain preset; ``--cached``: the co-design seeds already run, no codesign-trial1 training).

Every body is mubot-5 redesigned by ``mubot.robot.design`` (the law ``[search] body`` uses), one
value changed at a time: ``mass_scale`` 0.5, 1, 2 (``mass = "free"``: ballast, the planar model
ignores buoyancy), ``tail.shape`` and ``head.shape`` blunt, rounded, pointed (the tip's section 1,
0.6, 0.3 of the joint's; the thesis's fluid model, form drag off), 5, 7, 9 segments of 32 mm. On
each the travelling-wave CPG is learned from the preset's start by CMA-ES (``wave-trial1`` from
rest, no soft start, one start) at a small budget, ``SEEDS`` seeds; each answer (the final mean)
is re-simulated at a quarter of the step by the run's own verification. Runs are cached under
``benchmarks/out/morphology/`` by a hash of their resolved configuration (a killed study resumes).

The co-design rows: ``codesign-trial1`` at its own budget, and the same preset with the body held
at mubot-5's (no ``[search] body``: the gait alone at the same budget), beside the best gait known
on mubot-5 (``benchmarks/references.json`` through ``reference_data``). The robust rows
(``--robust``): ``codesign-trial1 --set evaluation.starts=2`` (each rollout's reward the mean from rest
and from one perturbed start; twice the simulation), ``ROBUST_SEEDS`` seeds, cached the same way, each
speed the answer's from rest at 2 ms (m/s), as the plain preset's."""

from __future__ import annotations

import argparse
import copy
import hashlib
import json
import os
import shutil
import sys
import tomllib
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import reference_data  # noqa: E402
from mubot.report.style import new_figure, save  # noqa: E402
from mubot.robot import PRESETS as ROBOTS  # noqa: E402
from mubot.robot import robot_from_dict  # noqa: E402
from mubot.robot.design import BodySpace, design_table, on_bound  # noqa: E402
from mubot.train.config import load_train_config, resolve, set_values  # noqa: E402
from mubot.train.loop import train  # noqa: E402
from mubot.train.rundir import read_json  # noqa: E402

OUT = Path(__file__).resolve().parent / "out" / "morphology"
COMMAND = "python benchmarks/run.py morphology"
#: seeds per body: the project's 8 for tables
SEEDS = tuple(range(8))
#: the gait's budget per body: episodes x rollouts of CMA-ES
EPISODES, ROLLOUTS = 20, 10
#: the co-design rows' seeds (each a full codesign-trial1 run)
CODESIGN_SEEDS = tuple(range(8))
#: the fixed-body comparison's seeds (the same search with the body held at mubot-5's)
FIXED_SEEDS = tuple(range(8))
#: the robust objective's seeds: codesign-trial1 with each rollout scored over 2 starts
ROBUST_SEEDS = tuple(range(8))
#: the robust objective: the mean reward from rest and from one perturbed start (``[evaluation]``)
ROBUST = [("evaluation.starts", 2)]
FACTORS = {
    "body mass (mass_scale)": ("mass_scale", [0.5, 1.0, 2.0]),
    "tail shape": ("tail.shape", ["blunt", "rounded", "pointed"]),
    "head shape": ("head.shape", ["blunt", "rounded", "pointed"]),
    "segment count": ("segments", [5, 7, 9]),
}
TOLERANCE = 0.01
#: the factors' values that are mubot-5's own
BASE_VALUES = {("mass_scale", 1.0), ("tail.shape", "blunt"), ("head.shape", "blunt"), ("segments", 5)}
PLAIN = [("evaluation.starts", 1), ("evaluation.ramp_s", 0.0)]


def body_table(key: str, value) -> dict:
    """mubot-5 with one value changed (``segments``: that many 32 mm segments)."""
    base_table = tomllib.loads(ROBOTS.source_text("mubot-5"))
    if (key, value) in BASE_VALUES:  # mubot-5 itself: one body (and one cache entry) for every factor's base row
        key, value = None, None
    if key == "segments":
        base_table = copy.deepcopy(base_table)
        base_table["body"].update({"segments": value, "length_m": 0.032 * value})
        key, value = None, None
    base = robot_from_dict(copy.deepcopy(base_table))
    space = BodySpace({}, {}, base_table, base, True, "free" if key == "mass_scale" else "neutral")
    table = design_table(space, {} if key is None else {key: value})
    table["name"] = f"mubot-{base.n_segments}" + ("" if key is None else f"-{key}-{value}")
    table["description"] = ""
    return table


def _config(sets: list[tuple[str, object]], preset: str = "wave-trial1"):
    return resolve(set_values(load_train_config(preset), sets))


def _cached(cfg, tag: str, cached_only: bool = False) -> dict | None:
    """The row of one training (``cached_only``: None where it has not run)."""
    digest = hashlib.sha256(cfg.to_toml().encode()).hexdigest()[:12]
    path = OUT / f"{tag}-{cfg.seed}-{digest}.json"
    for hit in sorted(OUT.glob(f"*-{cfg.seed}-{digest}.json")):  # one run per configuration, whichever row it came from
        return json.loads(hit.read_text())
    if cached_only:
        return None
    run_dir = OUT / "runs" / path.stem  # kept: its robot_learned.toml, cpg_learned.toml and report
    if run_dir.exists():  # a run killed before its row was written starts again
        shutil.rmtree(run_dir)
    summary = train(cfg, run_dir)
    final = read_json(run_dir / "final.json")
    robot = (run_dir / ("robot_learned.toml" if cfg.design.body else "robot.toml")).read_text()
    fin = final["final"]
    row = {"tag": tag, "seed": cfg.seed, "speed": summary["final_speed_m_s"], "reward": summary["final_reward"],
           "cot": fin.get("cost_of_transport_j_per_kg_m"), "power": fin["power_per_actuator_w"],
           "mass_kg": robot_from_dict(tomllib.loads(robot)).mass(), "wall_s": summary["wall_time_s"],
           "verification": final["verification"], "body": fin.get("body"), "constraints": fin.get("constraints"),
           "parameters": fin["parameters"], "robot_toml": robot}
    OUT.mkdir(parents=True, exist_ok=True)
    tmp_path = path.with_suffix(".tmp")
    tmp_path.write_text(json.dumps(row))
    os.replace(tmp_path, path)
    return row


def _budget(quick: bool) -> list[tuple[str, object]]:
    return [("episodes", 3 if quick else EPISODES), ("optimizer.rollouts", 6 if quick else ROLLOUTS)]


def factor_rows(quick: bool = False) -> list[dict]:
    seeds = SEEDS[:1] if quick else SEEDS
    rows = []
    for factor, (key, values) in FACTORS.items():
        for v in values:
            table = body_table(key, v)
            runs = [_cached(_config([("robot", table), *PLAIN, *_budget(quick), ("seed", s)]), f"{key}={v}") for s in seeds]
            rows.append({"factor": factor, "value": v, "body": table["name"], "runs": runs})
    return rows


def codesign_rows(quick: bool = False, cached_only: bool = False) -> list[dict]:
    """The co-design rows (``cached_only``: the seeds that have run, none trained here)."""
    seeds = CODESIGN_SEEDS
    extra = [("episodes", 3), ("optimizer.rollouts", 6)] if quick else []
    co = [_cached(_config([*extra, ("seed", s)], "codesign-trial1"), "codesign-trial1", cached_only) for s in seeds]
    fixed = []
    for s in FIXED_SEEDS:
        data = load_train_config("codesign-trial1")
        data.pop("search")
        fixed.append(_cached(resolve(set_values(data, [*extra, ("seed", s)])), "codesign-trial1-fixed-body", cached_only))
    co, fixed = [r for r in co if r is not None], [r for r in fixed if r is not None]
    return [{"factor": "co-design", "value": "codesign-trial1", "body": "learned", "runs": co},
            {"factor": "co-design", "value": "same, body held at mubot-5", "body": "mubot-5", "runs": fixed}]


def from_rest(row: dict) -> dict:
    """A run's row with ``speed`` its answer's from rest at 2 ms (the verification's first speed);
    with ``[evaluation] starts`` > 1 final.json's speed is the mean over the starts (kept as
    ``speed_over_starts``). For one start the two are the same number."""
    return {**row, "speed": row["verification"]["speeds_m_s"][0], "speed_over_starts": row["speed"]}


def robust_rows(quick: bool = False, cached_only: bool = False) -> list[dict]:
    """The plain codesign-trial1 seeds (cached only) beside the same preset trained on the robust
    objective (``evaluation.starts = 2``: each rollout's reward the mean from rest and from one
    perturbed start, 2 x the simulation), ``ROBUST_SEEDS`` seeds; every speed from rest
    (:func:`from_rest`), the answer ``robot_learned.toml`` reproduces."""
    extra = [("episodes", 3), ("optimizer.rollouts", 6)] if quick else []
    plain = codesign_rows(quick, True)[0]
    runs = [_cached(_config([*ROBUST, *extra, ("seed", s)], "codesign-trial1"), "codesign-trial1-starts2", cached_only)
            for s in ROBUST_SEEDS]
    robust = {"factor": "co-design", "value": "codesign-trial1, evaluation.starts=2", "body": "learned",
              "runs": [from_rest(r) for r in runs if r is not None]}
    return [{**plain, "runs": [from_rest(r) for r in plain["runs"]]}, robust]


def robust_markdown(rows: list[dict]) -> str:
    """One line per objective: the speed from rest over its seeds (median [IQR], worst), the largest
    change at dt/4, the seeds moving > 1 % there, the seeds start-sensitive (> 1 % over the 8
    perturbed starts of the verification) with the median of their largest change, and each seed's
    slowest perturbed start (median over the seeds, and the slowest of all), m/s."""
    out = ["| objective | seeds | from rest m/s: median [IQR] | worst (seed) | dt/4 max | > 1 % at dt/4 "
           "| start-sensitive | 8 perturbed starts' largest change: median [max] | slowest perturbed start m/s: median [worst] |",
           "|" + " --- |" * 9]
    for row in rows:
        rs = row["runs"]
        if not rs:
            out.append(f"| {row['value']} | 0 | – | – | – | – | – | – | – |")
            continue
        c = cells(row)
        ch = np.array([r["verification"]["start_change"] for r in rs])
        sens = sum(r["verification"]["start_sensitive"] for r in rs)
        slow = np.array([min(r["verification"]["start_speeds_m_s"]) for r in rs])
        out.append(f"| {row['value']} | {c['n']} | {c['speed']} | {c['worst']} | {c['dt4']} | {c['moved']} | "
                   f"{sens} of {len(rs)} | {100 * np.median(ch):.2g} % [{100 * ch.max():.2g} %] | "
                   f"{np.median(slow):.4f} [{slow.min():.4f}] |")
    return "\n".join(out)


def run(quick: bool = False) -> list[dict]:
    co = codesign_rows(quick)  # first: the study's headline, cached before the factors' runs
    return factor_rows(quick) + co


def _dt4(r: dict) -> float:
    v = r["verification"]["speeds_m_s"]
    return abs(v[0] - v[2]) / max(abs(v[2]), 1e-3)


def cells(row: dict) -> dict:
    runs = row["runs"]
    spd = np.array([r["speed"] for r in runs])
    cot = np.array([r["cot"] if r["cot"] is not None else np.inf for r in runs])
    q = np.percentile(spd, [25, 50, 75])
    c = np.percentile(cot, [25, 50, 75])
    worst = int(np.argmin(spd))
    moved = sum(_dt4(r) > TOLERANCE for r in runs)
    return {"factor": row["factor"], "value": str(row["value"]), "n": str(len(runs)),
            "speed": f"{q[1]:.4g} [{q[0]:.4g}–{q[2]:.4g}]", "worst": f"{spd[worst]:.4g} (seed {runs[worst]['seed']})",
            "cot": f"{c[1]:.3g} [{c[0]:.3g}–{c[2]:.3g}]", "mass": f"{1e3 * np.median([r['mass_kg'] for r in runs]):.1f}",
            "dt4": f"{100 * max(_dt4(r) for r in runs):.2g} %", "moved": f"{moved} of {len(runs)}",
            "sensitive": f"{sum(r['verification']['start_sensitive'] for r in runs)} of {len(runs)}"}


COLUMNS = (("factor", "factor", 22), ("value", "value", 27), ("n", "seeds", 5), ("speed", "speed m/s: median [IQR]", 26),
           ("worst", "worst (seed)", 16), ("cot", "CoT J/(kg m): median [IQR]", 26), ("mass", "mass g", 6),
           ("dt4", "dt/4 max", 8), ("moved", ">1 % at dt/4", 12), ("sensitive", "start-sensitive", 15))


def _verdict(r: dict) -> str:
    v = r["verification"]
    if _dt4(r) > TOLERANCE:
        return f"**not a result** ({100 * _dt4(r):.2g} % at dt/4)"
    return "result" + (f", start-sensitive ({100 * v['start_change']:.2g} %)" if v["start_sensitive"] else "")


def seed_markdown(row: dict) -> str:
    """One co-design row's runs, a line a seed: the speed at 2 ms and at dt/4, the perturbed starts'
    largest change, the verdict by the project's rule, the cost of transport, the body's values on a
    bound and the constraints active at it."""
    out = ["| seed | speed 2 ms m/s | at dt/4 (change) | 8 perturbed starts m/s (largest change) | verdict | CoT J/(kg m) "
           "| body: head, tail, trailing edge | on a bound | active constraints |", "|" + " --- |" * 9]
    space = _config([], "codesign-trial1").design.body
    for r in row["runs"]:
        v, c, b = r["verification"], r.get("constraints") or {}, r.get("body")
        sv = v["start_speeds_m_s"]
        bounds = on_bound(space, b) if b else {}  # by this tree's labels (a run's own: final.json)
        bound = ", ".join(f"{k} {x}" for k, x in bounds.items()) or "–"
        shape = (f"{b['head.shape']}, {b['tail.shape']}, {1e3 * b['fin.height_m']:.1f} mm deep" if b else "mubot-5")
        out.append(f"| {r['seed']} | {r['speed']:.4f} | {v['speeds_m_s'][2]:.4f} ({100 * _dt4(r):.2g} %) | "
                   f"{min(sv):.4f}–{max(sv):.4f} ({100 * v['start_change']:.2g} %) | {_verdict(r)} | {r['cot']:.3g} | "
                   f"{shape} | {bound} | {', '.join(c.get('active', [])) or '–'} |")
    return "\n".join(out)


def summary_line(row: dict) -> str:
    """Median [IQR] and worst of a row's speeds: over every seed at 2 ms, and over its results."""
    runs = row["runs"]
    ok = [r for r in runs if _dt4(r) <= TOLERANCE]

    def stats(rs):
        if not rs:
            return "none"
        v = np.array([r["speed"] for r in rs])
        q = np.percentile(v, [25, 50, 75])
        w = int(np.argmin(v))
        return f"{q[1]:.4f} [{q[0]:.4f}–{q[2]:.4f}], worst {v[w]:.4f} (seed {rs[w]['seed']})"
    return (f"{row['value']}: {len(runs)} seed{'s' * (len(runs) != 1)}, {len(runs) - len(ok)} not a result (> 1 % at dt/4); "
            f"all {len(runs)} at 2 ms: {stats(runs)}; the {len(ok)} results: {stats(ok)}")


def reference_line() -> str:
    e = reference_data.entry("thesis-trial1")
    return (f"best gait known on mubot-5 (benchmarks/references.json, {e['space']} space): {e['speed_m_s']:.4g} m/s, "
            f"{e['speed_m_s_dt4']:.4g} at dt/4")


def note(rows: list[dict]) -> str:
    n = len(rows[0]["runs"]) if rows else 0
    return (f"{n} seeds per body, the gait re-learned on each "
            f"body by CMA-ES in {EPISODES} x {ROLLOUTS} rollouts; co-design rows: {len(CODESIGN_SEEDS)} seeds of "
            f"codesign-trial1 and {len(FIXED_SEEDS)} of the same search with the body held at mubot-5's, each at "
            f"codesign-trial1's budget (90 x 16). Speed: the final mean's over 8-11 s; dt/4: its largest relative change at a "
            f"quarter of the step; a row with runs moving > 1 % there is not a result; start-sensitive: runs whose 8 "
            f"perturbed starts swim > 1 % from the start from rest. {reference_line()}.")


def table(rows: list[dict]) -> str:
    out = [" ".join(f"{h:<{w}}" for _, h, w in COLUMNS)]
    out += [" ".join(f"{c[k]:<{w}}" for k, _, w in COLUMNS) for c in map(cells, rows)]
    return "\n".join([*out, f"({note(rows)})"])


def markdown(rows: list[dict]) -> str:
    out = ["| " + " | ".join(h for _, h, _ in COLUMNS) + " |", "|" + " --- |" * len(COLUMNS)]
    out += ["| " + " | ".join(c[k] for k, _, _ in COLUMNS) + " |" for c in map(cells, rows)]
    return "\n".join(out)


def flag_lines(rows: list[dict]) -> str:
    """Under the table, a line for each row with a run that is not a result: the seeds moving > 1 %
    at dt/4 (by how much), and the median [IQR] and worst of the row's results (:func:`summary_line`)."""
    out = []
    for row in rows:
        moved = [r for r in row["runs"] if _dt4(r) > TOLERANCE]
        if moved:
            seeds = ", ".join(f"seed {r['seed']} ({100 * _dt4(r):.2g} %)" for r in moved)
            out.append(f"- {row['factor']} {row['value']}: > 1 % at dt/4: {seeds}; " + summary_line(row).split("; ", 2)[2])
    return "\n".join(out)


def figures(rows: list[dict], out_dir: Path) -> list[Path]:
    """One figure per factor: each seed's learned speed and cost of transport against the value."""
    paths = []
    for factor in FACTORS:
        sub = [r for r in rows if r["factor"] == factor]
        fig, axes = new_figure(1, 2, width=8.0, height=3.0)
        for ax, key, label in ((axes[0, 0], "speed", "learned speed (m/s)"), (axes[0, 1], "cot", "cost of transport (J/(kg m))")):
            for i, r in enumerate(sub):
                ys = [x[key] if x[key] is not None else np.nan for x in r["runs"]]
                ax.plot(np.full(len(ys), i), ys, "o", color="C0", alpha=0.6)
                ax.plot([i - 0.2, i + 0.2], [np.nanmedian(ys)] * 2, color="k")
            ax.set_xticks(range(len(sub)), [str(r["value"]) for r in sub])
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
        axes[0, 0].set_title(f"{factor}: gait re-learned per body")
        path = out_dir / f"morphology_{FACTORS[factor][0].replace('.', '_')}.png"
        save(fig, path)
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--figures", type=Path, help="write one figure per factor into this folder")
    ap.add_argument("--codesign", action="store_true", help="only the co-design rows: a line a seed")
    ap.add_argument("--cached", action="store_true", help="the co-design rows' seeds already run only (no codesign-trial1 training)")
    ap.add_argument("--robust", action="store_true",
                    help="only codesign-trial1 with evaluation.starts=2 beside the plain preset: a table, then a line a seed")
    args = ap.parse_args(argv)
    if args.robust:
        rows = robust_rows(args.quick, args.cached)
        print(robust_markdown(rows))
        for row in rows:
            print(f"\n{summary_line(row)}\n\n{seed_markdown(row)}")
        print(f"\n({reference_line()})")
        return 0
    if args.codesign:
        for row in codesign_rows(args.quick, args.cached):
            print(f"\n{summary_line(row)}\n\n{seed_markdown(row)}")
        print(f"\n({reference_line()})")
        return 0
    rows = factor_rows(args.quick) + codesign_rows(args.quick, True) if args.cached else run(args.quick)
    print(f"{markdown(rows)}\n\n{flag_lines(rows)}" if args.markdown else table(rows))
    if args.figures:
        for p in figures(rows, args.figures):
            print(p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
