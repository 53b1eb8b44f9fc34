"""The co-designed robot's front of speed against cost of transport, from the ε-constraint sweep
``examples/codesign-pareto.toml`` (each point a ``codesign-trial1`` run whose reward is trial 1's
speed less 1 m/s per watt of total actuator power above the point's budget).

Run: ``mubot sweep examples/codesign-pareto.toml --out sweeps/codesign-pareto``, then
``python benchmarks/pareto_front.py sweeps/codesign-pareto [--figure docs/figures/codesign_pareto.png]``:
prints one markdown row per point (its final mean's speed over 8–11 s, total power, cost of
transport in J/(kg·m), the speed at a quarter of the step and the start spread of the run's own
``verification`` block, whether the budget is active) and marks the non-dominated points."""

from __future__ import annotations

import argparse
import json
import os
import sys
import tomllib
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from mubot.report.style import new_figure, save  # noqa: E402
from mubot.robot import load_robot  # noqa: E402


def points(sweep: Path) -> list[dict]:
    """One dict per finished run of the sweep directory ``sweep`` (unfinished runs are skipped)."""
    out = []
    for run in sorted((sweep / "runs").iterdir()):
        if not (run / "final.json").exists():
            continue
        final = json.loads((run / "final.json").read_text())
        config = tomllib.loads((run / "config.toml").read_text())
        budget = next(t["target"] for t in config["reward"]["terms"] if t["type"] == "power_over_budget")
        f, v = final["final"], final["verification"]
        # power_over_budget's budget is the total over the learned body's actuators
        power = f["power_per_actuator_w"] * load_robot(run / "robot_learned.toml").n_joints
        out.append({"run": run.name, "budget_w": budget, "speed_m_s": f["speed_m_s"], "power_w": power,
                    "cot": f["cost_of_transport_j_per_kg_m"], "speed_dt4": v["speeds_m_s"][-1],
                    "dt_change": v["dt_change"], "start_spread": v["start_spread_m_s"],
                    "start_sensitive": v["start_sensitive"], "active": power >= 0.99 * budget})
    for p in out:  # dominated: another point is at least as fast and at least as cheap, one strictly
        p["front"] = not any(q["speed_m_s"] >= p["speed_m_s"] and q["cot"] <= p["cot"] and
                             (q["speed_m_s"] > p["speed_m_s"] or q["cot"] < p["cot"]) for q in out)
    return out


def markdown(rows: list[dict]) -> str:
    lines = ["| power budget W (total) | speed m/s | total power W | budget active | cost of transport J/(kg·m) "
             "| speed at dt/4 (change) | start spread m/s | on the front |", "| --- " * 8 + "|"]
    for p in rows:
        lines.append(f"| {p['budget_w']:g} | {p['speed_m_s']:.4f} | {p['power_w']:.3f} | "
                     f"{'yes' if p['active'] else 'no'} | {p['cot']:.1f} | {p['speed_dt4']:.4f} "
                     f"({100 * p['dt_change']:.3f} %) | {p['start_spread']:.3f} | {'yes' if p['front'] else 'no'} |")
    return "\n".join(lines)


def figure(rows: list[dict], path: Path) -> None:
    fig, ax = new_figure(width=6.0, height=4.0)
    ax = ax[0][0]
    front = sorted((p for p in rows if p["front"]), key=lambda p: p["cot"])
    ax.plot([p["cot"] for p in front], [p["speed_m_s"] for p in front], "-", color="0.6", label="non-dominated")
    for p in rows:
        ax.plot(p["cot"], p["speed_m_s"], "o" if p["front"] else "x", color="C0" if p["front"] else "C3")
        ax.annotate(f"{p['budget_w']:g} W", (p["cot"], p["speed_m_s"]), textcoords="offset points", xytext=(5, -10))
    ax.set_xlabel("cost of transport (J/(kg·m))")
    ax.set_ylabel("speed over 8–11 s (m/s)")
    ax.legend(loc="lower right")
    save(fig, path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", type=Path, help="the sweep's --out directory")
    ap.add_argument("--figure", type=Path, help="write the front as a PNG")
    args = ap.parse_args(argv)
    if not (args.sweep / "runs").is_dir():
        ap.error(f"{args.sweep}: not a sweep directory (no runs/)")
    rows = points(args.sweep)
    print(markdown(rows))
    if args.figure:
        figure(rows, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
