"""The reference table: each task's best known gait on mubot-5 in each parameter space, searched at
a converged step and written to ``benchmarks/references.json``, which the docs, the benchmarks'
percentage marks and ``tests/test_references.py`` read. Run: ``python benchmarks/run.py
references`` (or ``python benchmarks/references.py [--quick] [--only SPACE]``; every stage is
cached in ``benchmarks/out/references/``, ``--fresh`` reruns; ``--quick`` is a smoke run of a few
rollouts that writes ``benchmarks/out/references-quick.json``, never the reference file).

Spaces (``["mubot-5"][TASK]["spaces"][SPACE]``; the task's entry is the best of them):

- ``sine``: V_k = A sin(2π f t − (k − 1) lag) commanded, A 1–30 V (clipped by the actuator at
  15 V), f 0.5–15 Hz, lag 0–π rad. A grid (A 10–30 V by 5, f 2–15 Hz by 1, lag 0.2–3.0 rad by
  0.2: 1,050 rollouts of 20 s, scored for both tasks), then CMA-ES from each task's best point.
- ``wave``: the phase-bias Matsuoka chain (cpg ``wave``), preset ``wave-trial1``/``wave-trial2``
  at its 2 ms step, with a wider box than the preset's: τ1 from 1 ms (not 5), a up to 6 (not 4)
  and the amplitude up to 45 V (not 15). The time loop splits each step while the CPG is stiff
  (h λ ≤ 0.5 on its fastest mode, about (1 + a)/τ1: ``sim.kernel.controller_substeps``), so no
  bound of the box is the integrator's; a stiff CPG costs more parts per step (28 at τ1 = 1 ms,
  a = 6). Trial 1: CMA-ES with IPOP restarts from the preset's start; trial 2: from the earlier
  trial-2 answer (``WAVE_T2_BEST``).
- ``thesis``: the Table 4-1 CPG (cpg ``thesis-table-4-1``), presets ``thesis-trial1-cmaes``
  (= ``fast``) and ``fast-trial2``, τ1 from 1 ms (the preset's 5 ms) and its tonic input u up to
  60 (the preset stops at 30, where the earlier best sat). Trial 1: CMA-ES with IPOP restarts
  from the best rollout of ``mubot train thesis-trial1-cmaes --set optimizer.restarts=ipop
  --episodes 670`` (10,050 rollouts, seed 0: reward 2.883 at the code of then); trial 2: from
  the earlier trial-2 answer (``THESIS_T2_BEST``).

Every CPG rollout is the task's plain rollout from rest (``evaluation.starts = 1``, no soft
start: ``PLAIN``), whatever robust objective the preset trains with. Each CPG search has a
budget of rollouts (``CPG_SEARCH``; the issue's 10× where it fitted the machine).

``["mubot-5-stand-in"]["thesis-trial1"]``: the warm-start benchmark's stand-in for the physical
robot (mubot-5 with mis-modelled fluid coefficients, ``reference_data.STAND_INS``; stored as
``robot_sets``), the thesis's CPG only, searched in the same box from its earlier answer.

Every answer (the best rollouts seen and the final mean, best first) is re-simulated at a quarter
of its step; the first whose speed and reward both move < 1 % is the entry (both speeds stored;
better ones that moved more are kept as ``rejected_dt4``).
An answer within 0.5 % of the box's width of a bound lists it in ``on_bound`` with the reason the
bound is physical (``bound_notes``) or ``"box"`` where it is not."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import reference_quotes  # noqa: E402
import reference_search as rs  # noqa: E402
from reference_data import STAND_INS  # noqa: E402

HERE = Path(__file__).resolve().parent
FILE = HERE / "references.json"
COMMAND = "python benchmarks/run.py references"
TASKS = tuple(rs.DURATION)
SPACES = ("sine", "wave", "thesis")
GRID = {"amplitudes": np.arange(10.0, 30.1, 5.0), "frequencies": np.arange(2.0, 15.1, 1.0),
        "lags": np.round(np.arange(0.2, 3.01, 0.2), 10)}
QUICK_GRID = {"amplitudes": [15.0, 22.0], "frequencies": [8.0, 10.0], "lags": [1.0, 1.35]}
#: the best rollout of the 10,050-rollout IPOP run above (bench_warm_start's simulated optimum)
THESIS_IPOP_BEST = {"b": 1.1995067966511797, "tau1": 0.006583962832374248, "tau2": 0.12761601639768017,
                    "a": 1.4048890050250573, "w": 0.0059644775375739855, "u": 29.998771815092642}
#: a reference is the task's plain rollout from rest (the body's best, not the robust objective's
#: mean over perturbed starts with a soft start, which wave-trial1/-trial2 train with)
PLAIN = ["evaluation.starts=1", "evaluation.ramp_s=0.0"]
#: the CPG boxes, wider than the presets': the time loop splits a step while the CPG is stiff (h λ
#: ≤ 0.5 on its fastest mode, sim.kernel.controller_substeps), so τ1 and a bound no integrator
#: here; τ1 from 1 ms, a up to 6 and the wave's amplitude to 45 V (3× the actuator's clip)
WAVE_BOX = [*PLAIN, "cpg.bounds.tau1=[0.001, 0.2]", "cpg.bounds.a=[1.0, 6.0]", "cpg.bounds.amplitude=[1.0, 45.0]"]
THESIS_BOX = [*PLAIN, "cpg.bounds.tau1=[0.001, 0.2]", "cpg.bounds.u=[0.0, 60.0]"]
#: (space, task) → preset, extra settings, start (None: the preset's; a dict; a task: its answer
#: in this space), popsize, generations, sigma0 (share of the box), restarts, rollout budget
#: (None: the generations alone)
#: the earlier answers the searches start from where a fresh search at this budget fell short of
#: them (re-simulated under the kernel that splits stiff steps they moved by 3e-5 or less):
#: trial 2's wave (32.56) and thesis (19.98) answers and the stand-in's (1.9534)
WAVE_T2_BEST = {"b": 7.337138528686075, "tau1": 0.0037230659954688196, "tau2": 0.23295626729839441,
                "a": 1.6743020124864734, "w": 0.3228472060166903, "beta": 1.7269693299355326, "amplitude": 27.89753727921408}
THESIS_T2_BEST = {"b": 3.321783947749249, "tau1": 0.027878187636757604, "tau2": 0.10143395804141991,
                  "a": 2.12846785937396, "w": 0.002040417537322384, "u": 47.98322005813767}
STAND_IN_BEST = {"b": 1.872155681983445, "tau1": 0.0077002490580683185, "tau2": 0.15020638196584016,
                 "a": 1.5462502165260013, "w": 0.0015994732071409274, "u": 33.21810951748433}
#: budgets against the searches' of before the kernel split stiff steps (452, 152, 202, 202
#: rollouts): trial 1's wave CPG 5× (2,250), both thesis-CPG searches 10× (2,000), trial 2's wave 3× (450): what
#: fitted an hour of a 2-core machine shared with four other jobs (an 11 s wave rollout at
#: τ1 ≈ 3 ms, 4 parts a step, cost about 1 s of wall there; the thesis CPG's about a third).
#: The searches from an earlier answer take σ0 0.02 of the box: the box's τ1 spans 200 times the
#: answer's, so 0.1 of it samples mostly far from the answer
CPG_SEARCH = {
    ("wave", "thesis-trial1"): ("wave-trial1", WAVE_BOX, None, 15, 1000, 0.2, "ipop", 2250),
    ("wave", "thesis-trial2"): ("wave-trial2", WAVE_BOX, WAVE_T2_BEST, 10, 1000, 0.02, "ipop", 450),
    ("thesis", "thesis-trial1"): ("thesis-trial1-cmaes", THESIS_BOX, THESIS_IPOP_BEST, 10, 1000, 0.02, "ipop", 2000),
    ("thesis", "thesis-trial2"): ("fast-trial2", THESIS_BOX, THESIS_T2_BEST, 10, 1000, 0.02, "ipop", 2000),
}
#: the stand-ins' searches where they differ from mubot-5's: longer, with IPOP restarts (the
#: simulated optimum is a start on the mis-modelled body, not near its optimum), from its answer
STAND_IN_SEARCH = {("thesis", "thesis-trial1"): ("thesis-trial1-cmaes", THESIS_BOX, STAND_IN_BEST, 15, 60, 0.02, "ipop", None)}
#: the stand-ins' tasks (their spaces: the thesis's CPG, searched as on mubot-5)
STAND_IN_TASKS = ("thesis-trial1",)
#: further starts of the sine refinement: issue 22's clipped sine (22 V, 10 Hz, 1.35 rad: 0.3954 m/s)
SINE_STARTS = {"issue-22": [22.0, 10.0, 1.35]}
SINE_REFINE = {"popsize": 10, "generations": 25, "sigma0": 0.1}
#: why a bound an answer sits on is the body's, not the search box's
BOUND_NOTES = {
    "wave": {"w=lower": "model: w weighs the coupling between modules, w >= 0"},
    "thesis": {"w=lower": "model: w weighs the inhibition between modules (eq. 2.2), w >= 0; w = 0 uncouples them"},
}


def _out(quick: bool) -> Path:
    return HERE / "out" / ("references-quick" if quick else "references")


def _cached(path: Path, fresh: bool, compute, key=None):
    """The stage cached at ``path``, recomputed with ``fresh`` or when its settings ``key`` (any
    JSON value; None: any) differ from the cached ones."""
    if path.is_file() and not fresh:
        value = json.loads(path.read_text())
        if key is None or value.get("key") == key:
            return value
    value = compute() if key is None else {**compute(), "key": key}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(value, indent=1))
    os.replace(tmp, path)
    return value


def _verified(path: Path, fresh: bool, top: list, compute, settings=None) -> list[dict]:
    """The cached re-simulation of the candidates ``top``, recomputed when they or the
    ``settings`` they were simulated with changed."""
    return _cached(path, fresh, lambda: {"x": top, "rows": compute()}, key=[top, settings])["rows"]


def _sine_stage(task: str, quick: bool, fresh: bool) -> dict:
    out, dt = _out(quick), 0.002
    grid = _cached(out / "sine_grid.json", fresh, lambda: rs.sine_grid(**(QUICK_GRID if quick else GRID), dt=dt))
    lo, hi = np.array([rs.SINE_BOX[n] for n in rs.SINE_NAMES]).T
    ref = dict(SINE_REFINE, **({"popsize": 4, "generations": 2} if quick else {}))
    runs = [_cached(out / f"sine_{task}{'' if name == 'grid' else '_' + name}.json", fresh,
                    lambda x0=x0: rs.cmaes_search(rs.sine_objective(task, dt), x0, lo, hi, **ref, label=f"sine {task} {name}"))
            for name, x0 in (("grid", grid[task]["x"]), *SINE_STARTS.items())]
    found = {"top": sorted((c for r in runs for c in r["top"]), key=lambda c: -c["reward"]),
             "rollouts": sum(r["rollouts"] for r in runs)}
    top = [c["x"] for c in found["top"][:3]]
    checked = _verified(out / f"sine_{task}_verified.json", fresh, top, lambda: rs.verify_sine(task, np.array(top), dt))
    search = (f"grid of {grid['n']} sines (A {_span(GRID['amplitudes'])} V, f {_span(GRID['frequencies'])} Hz, lag "
              f"{_span(GRID['lags'])} rad), then CMA-ES ({ref['generations']} generations of {ref['popsize']}, σ0 "
              f"{ref['sigma0']} of the box) from the grid's best for this task and from "
              + ", ".join(f"{k} {v}" for k, v in SINE_STARTS.items()))
    return {"candidates": top, "checked": checked, "dt_s": dt, "rollouts": grid["n"] + found["rollouts"], "search": search,
            "box": {n: list(rs.SINE_BOX[n]) for n in rs.SINE_NAMES}, "names": list(rs.SINE_NAMES), "lower": lo.tolist(),
            "upper": hi.tolist(), "grid_best": grid[task]}


def _span(v) -> str:
    return f"{min(v):g}–{max(v):g}"


def _cpg_sets(space: str, task: str, quick: bool, fresh: bool, robot: str) -> tuple:
    search = STAND_IN_SEARCH if robot in STAND_INS else CPG_SEARCH
    preset, box, start, popsize, gens, sigma0, restarts, budget = search[(space, task)]
    if isinstance(start, str):
        start = _cpg_stage(space, start, quick, fresh, robot)["entry_gait"]
    sets = [*STAND_INS.get(robot, []), *box, *(f"cpg.parameters.{k}={v!r}" for k, v in (start or {}).items())]
    if quick:
        popsize, gens, budget = 4, 2, None
    return preset, sets, popsize, gens, sigma0, restarts, budget


def _cpg_stage(space: str, task: str, quick: bool, fresh: bool, robot: str = rs.ROBOT) -> dict:
    preset, sets, popsize, gens, sigma0, restarts, budget = _cpg_sets(space, task, quick, fresh, robot)
    cfg = rs.cpg_config(preset, sets)
    sp = cfg.space
    name = f"{space}_{task}" if robot == rs.ROBOT else f"{robot}_{space}_{task}"
    found = _cached(_out(quick) / f"{name}.json", fresh,
                    lambda: rs.cmaes_search(rs.cpg_objective(cfg), sp.defaults(), sp.lower(), sp.upper(), popsize, gens,
                                            sigma0, restarts=restarts, label=f"{robot} {name}", budget=budget),
                    key=[preset, sets, popsize, gens, sigma0, restarts, budget])
    top = [c["x"] for c in found["top"][:3]]
    checked = _verified(_out(quick) / f"{name}_verified.json", fresh, top, lambda: rs.verify_cpg(cfg, np.array(top)),
                        settings=[preset, sets])
    pick = _pick(checked)
    length = f"{budget:,} rollouts, from a population of {popsize}" if budget else f"{gens} generations of {popsize}"
    search = (f"CMA-ES{' with IPOP restarts' if restarts == 'ipop' else ''} ({length}, σ0 "
              f"{sigma0} of the box) on preset {preset} with {' '.join('--set ' + s for s in sets)}")
    return {"candidates": top, "checked": checked, "dt_s": cfg.sim.dt, "rollouts": found["rollouts"], "search": search,
            "box": {n: [float(a), float(b)] for n, a, b in zip(sp.names, sp.lower(), sp.upper())}, "names": sp.names,
            "lower": sp.lower().tolist(), "upper": sp.upper().tolist(), "preset": preset, "cpg": cfg.cpg.to_table().get("name"),
            "entry_gait": sp.as_dict(np.array(top[pick if pick is not None else 0])),
            "parts_per_step": rs.parts_per_step(cfg, top[pick if pick is not None else 0])}


def _pick(checked: list[dict], tol: float = 0.01) -> int | None:
    """The first candidate whose speed and reward both move < ``tol`` at a quarter of the step."""
    for i, c in enumerate(checked):
        if _change(c) < tol:
            return i
    return None


def _change(c: dict) -> float:
    return max(abs(c["speed_m_s_dt4"] - c["speed_m_s"]) / abs(c["speed_m_s_dt4"]),
               abs(c["reward_dt4"] - c["reward"]) / abs(c["reward_dt4"]))


def _gait(space: str, stage: dict, x: list[float]) -> dict:
    if space == "sine":
        a, f, lag = x
        return {"amplitude_v": a, "frequency_hz": f, "lag_rad": lag, "clipped": bool(a > 15.0), "v_max_v": 15.0}
    return {"cpg": stage["cpg"], "preset": stage["preset"], "dt_s": stage["dt_s"], **stage["entry_gait"]}


def _entry(space: str, task: str, stage: dict) -> dict:
    i = _pick(stage["checked"])
    if i is None:
        raise RuntimeError(f"{space}/{task}: no candidate converged within 1 % at dt/4: {stage['checked']}")
    c, x = stage["checked"][i], stage["candidates"][i]
    if space != "sine":
        x = [stage["entry_gait"][n] for n in stage["names"]]
    edges = rs.on_bounds(x, stage["lower"], stage["upper"], stage["names"])
    notes = BOUND_NOTES.get(space, {})
    return {"speed_m_s": c["speed_m_s"], "reward": c["reward"], "speed_m_s_dt4": c["speed_m_s_dt4"],
            "reward_dt4": c["reward_dt4"], "dt_s": stage["dt_s"], "relative_change_dt4": _change(c), "space": space,
            "gait": _gait(space, stage, x), "command": COMMAND, "search": stage["search"], "rollouts": stage["rollouts"],
            "box": stage["box"], "on_bound": {e: notes.get(e, "box") for e in edges},
            "rejected_dt4": [{k: r[k] for k in ("speed_m_s", "speed_m_s_dt4", "reward", "reward_dt4")} for r in stage["checked"][:i]],
            "speed_window_s": list(rs.REWARD_PRESETS[task].window(rs.DURATION[task]) or (0.0, rs.DURATION[task])),
            "parts_per_step": stage.get("parts_per_step", 1)}


def stage(space: str, task: str, quick: bool = False, fresh: bool = False, robot: str = rs.ROBOT) -> dict:
    return _sine_stage(task, quick, fresh) if space == "sine" else _cpg_stage(space, task, quick, fresh, robot)


def _robot(robot: str, tasks, spaces, quick: bool, fresh: bool) -> dict:
    out: dict[str, dict] = {}
    for task in tasks:
        entries = {s: _entry(s, task, stage(s, task, quick, fresh, robot)) for s in spaces}
        best = max(entries, key=lambda s: entries[s]["reward"])
        out[task] = {**entries[best], "spaces": entries}
        if robot in STAND_INS:
            out[task]["robot_sets"] = STAND_INS[robot]
    return out


def run(quick: bool = False, fresh: bool = False, only: tuple[str, ...] = SPACES) -> list[dict]:
    """Run (or read from the cache) every search; write the reference file (``--quick``: beside
    the cache) when every space ran; the rows of :func:`table`."""
    robots = {rs.ROBOT: _robot(rs.ROBOT, TASKS, only, quick, fresh)}
    if "thesis" in only:
        robots.update({r: _robot(r, STAND_IN_TASKS, ("thesis",), quick, fresh) for r in STAND_INS})
    if set(only) == set(SPACES):
        path = HERE / "out" / "references-quick.json" if quick else FILE
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(robots, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    return [{"robot": r, "task": t, "space": s, **e} for r, tasks in robots.items() for t, v in tasks.items()
            for s, e in v["spaces"].items()]


def table(rows: list[dict]) -> str:
    out = [f"{'robot':<16} {'task':<14} {'space':<7} {'speed m/s':>9} {'at dt/4':>9} {'change':>8} {'reward':>9} {'dt ms':>5} "
           f"{'parts':>5} {'rollouts':>8}  gait; on a bound"]
    for r in rows:
        g = r["gait"]
        gait = (f"{g['amplitude_v']:.2f} V, {g['frequency_hz']:.3f} Hz, lag {g['lag_rad']:.3f} rad" if r["space"] == "sine"
                else ", ".join(f"{k} {v:.4g}" for k, v in g.items() if isinstance(v, float) and k != "dt_s"))
        out.append(f"{r['robot']:<16} {r['task']:<14} {r['space']:<7} {r['speed_m_s']:>9.4f} {r['speed_m_s_dt4']:>9.4f} "
                   f"{100 * r['relative_change_dt4']:>7.3f}% {r['reward']:>9.4f} {1000 * r['dt_s']:>5g} {r['parts_per_step']:>5} {r['rollouts']:>8}  "
                   f"{gait}; {', '.join(f'{k} ({v})' for k, v in r['on_bound'].items()) or '-'}")
    out.append(f"(written to {FILE.relative_to(HERE.parent)} by {COMMAND}, to benchmarks/out/ with --quick; change: the larger relative move of speed or "
               f"reward at a quarter of the step; parts: the time loop's parts per step, h λ <= 0.5 on the CPG's fastest mode)")
    return "\n".join(out)


def markdown(refs: dict) -> str:
    """The docs' table of the file's references, each figure with the marker
    tests/test_references.py checks against the file (``--markdown``)."""
    out = ["| robot, task | parameter space | speed m/s (at dt/4) | reward | gait |", "| --- | --- | --- | --- | --- |"]
    for robot, tasks in refs.items():
        for task, e in tasks.items():
            for space, s in e["spaces"].items():
                where = f"{robot} {task}/{space}"
                g = s["gait"]
                gait = (f"{g['amplitude_v']:.2f} V commanded{' (clipped at 15 V)' if g['clipped'] else ''}, "
                        f"{g['frequency_hz']:.3f} Hz, lag {g['lag_rad']:.3f} rad" if space == "sine" else
                        ", ".join(f"{k} {v:.4g}" for k, v in g.items() if isinstance(v, float) and k != "dt_s")
                        + f" (dt {1000 * g['dt_s']:g} ms, {s['parts_per_step']} part{'s' if s['parts_per_step'] > 1 else ''} a step)")
                best = "**" if s["space"] == e["space"] else ""
                out.append(f"| {robot}, {task} | {best}{space}{best} | {s['speed_m_s']:.4f}<!-- ref {where} speed_m_s --> "
                           f"({s['speed_m_s_dt4']:.4f}<!-- ref {where} speed_m_s_dt4 -->) | "
                           f"{s['reward']:.4f}<!-- ref {where} reward --> | {gait} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="a smoke run of a few rollouts (never the reference file)")
    ap.add_argument("--fresh", action="store_true", help="ignore the cached stages")
    ap.add_argument("--only", action="append", choices=SPACES, help="only this space (repeatable; writes no file)")
    ap.add_argument("--markdown", action="store_true", help="print the docs' table of benchmarks/references.json")
    ap.add_argument("--quotes", action="store_true", help="rewrite the README's and docs' marked quotes and the "
                                                          "reference table from benchmarks/references.json")
    args = ap.parse_args(argv)
    if args.markdown or args.quotes:
        refs = json.loads(FILE.read_text(encoding="utf-8"))
        if args.quotes:
            docs = [HERE.parent / "README.md", *sorted((HERE.parent / "docs").glob("*.md"))]
            for path in reference_quotes.regenerate(docs, refs, markdown(refs)):
                print(f"rewrote {path.relative_to(HERE.parent)}")
        else:
            print(markdown(refs))
        return 0
    print(table(run(args.quick, args.fresh, tuple(args.only or SPACES))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
