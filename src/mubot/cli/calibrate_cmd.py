"""``mubot calibrate``: fit a robot's physical parameters to measurements of the real robot."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import emit, writable_file
from .progress import Bar


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("measurements", metavar="MEASUREMENTS.csv",
                   help="one row per measured gait: command, duration_s, window_s, speed_m_s, … (see examples/measurements.csv)")
    p.add_argument("--fit", required=True, metavar="P1,P2,…",
                   help="parameters to fit: c_d, c_f, c_m, form_drag, joint_damping, joint_stiffness, stop_stiffness, stop_damping, "
                        "width, depth, segment_mass")
    p.add_argument("--robot", default="mubot-5", help="robot preset or TOML file to start from (default mubot-5)")
    p.add_argument("--out", metavar="ROBOT.toml", help="write the calibrated robot description here")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _robot_toml(spec: str, result, source: str) -> str:
    import tomllib

    import tomli_w

    from ..calibrate.fit import _JOINT_FIELD, FITTABLE
    from ..plain import plain
    from ..robot import PRESETS

    table = tomllib.loads(PRESETS.source_text(spec))
    hydro = dict(table.get("hydrodynamics", {}))
    joints = dict(table.get("joints", {}))
    body = dict(table.get("body", {}))
    keys = {"damping": "damping_nms_per_rad", "stiffness": "stiffness_nm_per_rad", "stop_stiffness": "stop_stiffness_nm_per_rad",
            "stop_damping": "stop_damping_nms_per_rad"}
    for name, value in result.values.items():
        if FITTABLE[name][2] == "hydrodynamics":
            hydro[name] = value
        elif name in ("width", "depth"):
            body[f"{name}_m"] = value
        elif name == "segment_mass":
            segs = {s["index"]: dict(s) for s in table.get("segment", [])}
            for i in range(int(body.get("segments", result.robot.n_segments))):
                segs.setdefault(i, {"index": i})["mass_kg"] = value
            table["segment"] = [segs[i] for i in sorted(segs)]
        else:
            joints[keys[_JOINT_FIELD[name]]] = value
    table["hydrodynamics"] = hydro
    table["joints"] = joints
    table["body"] = body
    table["name"] = f"{table.get('name', Path(spec).stem)}-calibrated"
    table["description"] = f"{table.get('description', '')} — calibrated to {source} by mubot calibrate".strip(" —")
    head = "".join(f"# {n} = {result.values[n]:.6g}  (95 %: {result.lower95[n]:.6g} … {result.upper95[n]:.6g})\n"
                   for n in result.names)
    return f"# Calibrated by `mubot calibrate {source} --fit {','.join(result.names)}`\n{head}" + tomli_w.dumps(plain(table))


def run(args: argparse.Namespace) -> int:
    from ..calibrate import calibrate, read_measurements
    from ..robot import load_robot

    fit = [s.strip() for s in args.fit.split(",") if s.strip()]
    out = writable_file(args.out, "--out", suffixes=(".toml",)) if args.out else None
    robot = load_robot(args.robot)
    rows = read_measurements(args.measurements)
    res = calibrate(rows, fit, robot, progress=Bar("mubot calibrate", not args.json, " batches"))
    summary = {"robot": robot.name, "measurements": str(args.measurements), "rows": len(rows),
               "priors": sum(m.kind == "prior" for m in rows), **res.to_dict()}
    if out is not None:
        from ..train.rundir import write_atomic

        write_atomic(out, _robot_toml(args.robot, res, str(args.measurements)))
        summary["out"] = str(out)
    if args.json:
        emit(summary, True)
        return 0
    n_priors = sum(m.kind == "prior" for m in rows)
    print(f"mubot calibrate: {robot.name}, {len(rows) - n_priors} gaits, {n_priors} priors, {res.evaluations} evaluations, "
          f"{res.wall_s:.1f} s, chi2 {res.chi2:.3g} on {res.dof} degrees of freedom")
    for n in res.names:
        print(f"  {n:<16} {res.values[n]:.6g}  (95 %: {res.lower95[n]:.6g} … {res.upper95[n]:.6g})  start {res.start[n]:.6g}")
    print("  residuals (simulated − measured)/σ:")
    for r in res.rows:
        zs = ", ".join(f"{q} {c['z']:+.2f}" for q, c in r.items() if isinstance(c, dict))
        print(f"    line {r['line']:>3} {r['command']:<28} {zs}{'' if r['periodic'] else '   (aperiodic: hits its stops irregularly)'}")
    if not all(r["periodic"] for r in res.rows):
        print("  aperiodic gaits' window means are rough functions of the parameters: prefer periodic ones")
    if out is not None:
        print(f"  wrote {out}")
    return 0
