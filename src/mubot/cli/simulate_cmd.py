"""``mubot simulate``: one rollout of a robot under a sine wave, a voltage file or a CPG."""

from __future__ import annotations

import argparse
import json
import shlex
from pathlib import Path

from .. import outputs
from ..errors import ConfigError, check_number
from ..plain import plain
from .common import PLOT_SUFFIXES, atomic_dir, emit, inside, parse_floats, writable_dir, writable_file
from .progress import Bar

SUMMARY_KEYS = (
    ("mean_forward_speed_m_s", "m/s"),
    ("body_lengths_per_s", "BL/s"),
    ("mean_lateral_speed_m_s", "m/s"),
    ("final_x_m", "m"),
    ("final_y_m", "m"),
    ("mean_power_per_actuator_w", "W"),
    ("cost_of_transport", ""),
    ("max_joint_angle_rad", "rad"),
    ("path_speed_m_s", "m/s"),
    ("mean_yaw_rate_rad_s", "rad/s"),
    ("final_heading_rad", "rad"),
)


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", default="mubot-5", help="preset name or robot TOML file (default mubot-5)")
    p.add_argument("--duration", type=float, default=11.0, help="seconds (default 11)")
    p.add_argument("--dt", type=float, default=None, help="physics step in s (default from the convergence study)")
    p.add_argument("--record-rate", type=float, default=100.0, help="recording rate in Hz (default 100)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--sine", metavar="AMP_V,FREQ_HZ,PHASE_LAG_RAD", help="travelling sine wave of voltages")
    src.add_argument("--voltages", metavar="FILE.csv", help="voltage commands, held between rows (zero-order hold)")
    src.add_argument("--cpg", metavar="PRESET_OR_TOML", help="Matsuoka CPG preset or TOML file (see --mode)")
    p.add_argument("--mode", choices=("in-loop", "precomputed"), default=None,
                   help="with --cpg: in-loop (the CPG advances with the body) or precomputed (solved first and held at "
                        "--control-rate, 20 Hz by default, as the thesis did); default in-loop, or the mode of the run "
                        "whose config.toml lies beside the CPG file")
    p.add_argument("--ramp", type=float, metavar="S",
                   help="with --cpg: the soft start, the CPG output ramped in smoothly over S seconds (default 0, or "
                        "the [evaluation] ramp_s of the run whose config.toml lies beside the CPG file)")
    src.add_argument("--controller", metavar="KIND:V1,V2,...",
                     help="any controller kind of mubot.sim.controllers.KINDS built from numbers, e.g. sine:10,3,0.8 "
                          "(a wrong KIND is answered with the list)")
    p.add_argument("--heading", type=float, metavar="DEG",
                   help="with --cpg: steer onto this heading (deg, > 0 to the left) with the PD heading controller")
    p.add_argument("--heading-gains", metavar="KP,KD", help="the heading controller's gains (steer per rad, per rad/s; default 1,0.5)")
    p.add_argument("--control-rate", type=float, default=None,
                   help="rate of --voltages rows in Hz when the file has no t_s column, or the hold rate of --mode precomputed "
                        "(default 20, or the run's)")
    p.add_argument("--window", metavar="T0,T1", help="time window of the mean metrics in s (default: the final 3 s)")
    p.add_argument("--out", metavar="DIR", help="write trajectory.npz, trajectory.csv, summary.json and what reruns it")
    p.add_argument("--overwrite", action="store_true", help="replace a non-empty --out directory")
    p.add_argument("--plot", metavar="FILE.png", help="draw joint angles, voltages, speed and power (.png, .pdf or .svg; "
                   "a path inside --out is written into it)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress output on stderr")


def default_window(duration: float) -> tuple[float, float]:
    """The final 3 s (the thesis's steady-state window), or the whole rollout if shorter."""
    return (max(0.0, duration - 3.0), duration)


def _controller(args: argparse.Namespace, robot):
    """(controller batch, description for the summary, files to copy into --out)."""
    from ..sim import DEFAULT_DT, schedule, sine
    from ..sim.io import read_voltages_csv

    if args.voltages:
        v, rate = read_voltages_csv(args.voltages, robot.n_joints, field="--voltages")
        if rate is not None and args.control_rate is not None and abs(rate - args.control_rate) > 1e-6 * rate:
            raise ConfigError(f"--control-rate: {args.control_rate:g} Hz disagrees with the file's t_s column ({rate:g} Hz)")
        rate = rate or (20.0 if args.control_rate is None else args.control_rate)
        return schedule(v, rate), {"voltages": str(args.voltages), "control_rate_hz": rate}, ("voltages", v, rate)
    if args.cpg:
        from ..cpg import cpg_controller_from_spec

        mode, rate, ramp = cpg_mode(args)
        ctrl, spec = cpg_controller_from_spec(args.cpg, robot.n_joints, mode=mode, duration=args.duration,
                                              control_rate=rate, dt=args.dt if args.dt is not None else DEFAULT_DT,
                                              ramp_s=ramp)
        source = {"cpg": str(args.cpg), "mode": mode, **({"control_rate_hz": rate} if mode == "precomputed" else {}),
                  **({"ramp_s": ramp} if ramp > 0 else {})}
        return ctrl, source, ("cpg", spec, None)
    if args.controller:
        return _numbers_controller(args.controller)
    a, f, lag = parse_floats("10,3,0.8" if args.sine is None else args.sine, "--sine", 3)
    return sine(a, f, lag), {"sine": {"amplitude_v": a, "frequency_hz": f, "phase_lag_rad": lag}}, None


def cpg_mode(args: argparse.Namespace) -> tuple[str, float, float]:
    """(mode, hold rate in Hz, soft start in s) of a --cpg rollout: --mode, --control-rate and
    --ramp, else those of the training run whose config.toml lies beside the CPG file, else
    in-loop at 20 Hz, switched on at once."""
    from ..train.rundir import run_cpg_settings

    run = run_cpg_settings(args.cpg) or {}
    mode = args.mode or run.get("mode", "in-loop")
    rate = args.control_rate if args.control_rate is not None else run.get("control_rate_hz", 20.0)
    ramp = run.get("ramp_s", 0.0) if args.ramp is None else check_number(args.ramp, "--ramp", minimum=0.0)
    if mode == "in-loop" and args.control_rate is not None:
        raise ConfigError("--control-rate: with --cpg, only for --mode precomputed (the in-loop CPG has no hold rate)")
    if mode == "precomputed" and args.heading is not None:
        raise ConfigError("--heading: needs --mode in-loop (the heading controller steers the running CPG)")
    return mode, rate, ramp


def _numbers_controller(text: str):
    """(controller, summary entry, None) of ``--controller KIND:V1,V2,…`` (a kind of KINDS built
    from numbers)."""
    from ..sim.controllers import KINDS

    built = {name: k for name, k in KINDS.items() if k.build}
    name, _, values = text.partition(":")
    if name not in built:
        kinds = "; ".join(f"{n}:{','.join(k.numbers)}" for n, k in built.items())
        raise ConfigError(f"--controller: expected KIND:V1,V2,... with KIND one of {kinds}; got {text!r}")
    kind = built[name]
    numbers = parse_floats(values, f"--controller {name}", len(kind.numbers))
    return kind.build(*numbers), {"controller": {"kind": name, **dict(zip(kind.numbers, numbers))}}, None


def _checks(args: argparse.Namespace, cfg) -> tuple[tuple[float, float], Path | None]:
    """Everything about the request that can be wrong, before the work: (the metrics' window,
    the --plot path relative to --out when it lies inside it)."""
    window = default_window(cfg.duration)
    if args.window:
        t0, t1 = parse_floats(args.window, "--window", 2)
        if not 0 <= t0 < t1 <= cfg.duration:
            raise ConfigError(f"--window: expected 0 <= T0 < T1 <= {cfg.duration:g} (the duration), got {args.window!r}")
        window = (t0, t1)
    if args.control_rate is not None:
        check_number(args.control_rate, "--control-rate", minimum=0.0, strict_min=True)
    if args.mode is not None and not args.cpg:
        raise ConfigError("--mode: only with --cpg (in-loop or precomputed CPG)")
    if args.heading_gains is not None and args.heading is None:
        raise ConfigError("--heading-gains: only with --heading (the gains of its heading controller)")
    if args.ramp is not None and (not args.cpg or args.heading is not None):
        raise ConfigError("--ramp: only with --cpg (and without --heading)")
    plot_in_out = None
    if args.out:
        writable_dir(args.out, "--out", empty=False)
        outputs.check_target(args.out, overwrite=args.overwrite, field="--out")
    if args.plot:
        plot_in_out = inside(args.plot, args.out) if args.out else None
        if plot_in_out is None:
            writable_file(args.plot, "--plot", PLOT_SUFFIXES)
        elif plot_in_out.suffix.lower() not in PLOT_SUFFIXES:
            raise ConfigError(f"--plot: expected a {' or '.join(PLOT_SUFFIXES)} file, got {plot_in_out.name!r}")
    return window, plot_in_out


def _heading(args: argparse.Namespace, robot, cfg):
    """(recording, summary) of a heading-controlled rollout (``--heading``)."""
    import math

    from ..control import HeadingPD, step_response, steer_heading

    if not args.cpg:
        raise ConfigError("--heading: needs --cpg (the controller steers the CPG)")
    if cfg.record_rate % 20.0:
        raise ConfigError(f"--record-rate: with --heading, a multiple of the 20 Hz control rate, got {cfg.record_rate:g}")
    kp, kd = parse_floats(args.heading_gains, "--heading-gains", 2) if args.heading_gains else (1.0, 0.5)
    gains = HeadingPD(kp=kp, kd=kd)
    target = math.radians(check_number(args.heading, "--heading", minimum=-180.0, maximum=180.0))
    run = steer_heading(robot, args.cpg, target, duration=cfg.duration, gains=gains, record_rate=cfg.record_rate, dt=cfg.dt)
    resp = step_response(run, target) if abs(target) > 1e-9 else {}
    return run.recording, {"command_deg": args.heading, "kp": kp, "kd": kd, "limit": gains.limit, **resp}


def _write_out(d: Path, args: argparse.Namespace, rec, cfg, window, source: dict, extra, summary: dict) -> None:
    """Fill the --out directory ``d``: the recording, the robot and what reruns it."""
    from ..robot import PRESETS as ROBOT_PRESETS
    from ..sim.io import save_recording, write_voltages_csv

    save_recording(rec, d)
    (d / "robot.toml").write_text(ROBOT_PRESETS.source_text(args.robot), encoding="utf-8")
    cmd = ["mubot", "simulate", "--robot", "robot.toml", "--duration", repr(cfg.duration), "--dt", repr(cfg.dt),
           "--record-rate", repr(cfg.record_rate), "--window", f"{window[0]!r},{window[1]!r}"]
    if extra and extra[0] == "voltages":
        write_voltages_csv(d / "voltages.csv", extra[1], extra[2])
        cmd += ["--voltages", "voltages.csv"]
    elif extra and extra[0] == "cpg":
        from ..cpg import write_cpg_toml

        write_cpg_toml(d / "cpg.toml", extra[1])
        cmd += ["--cpg", "cpg.toml", "--mode", source["mode"]]
        if source["mode"] == "precomputed":
            cmd += ["--control-rate", repr(source["control_rate_hz"])]
        if "ramp_s" in source:
            cmd += ["--ramp", repr(source["ramp_s"])]
        if args.heading is not None:
            cmd += ["--heading", repr(args.heading)] + (["--heading-gains", args.heading_gains] if args.heading_gains else [])
    elif "controller" in source:
        c = dict(source["controller"])
        cmd += ["--controller", f"{c.pop('kind')}:" + ",".join(repr(v) for v in c.values())]
    else:
        s = source["sine"]
        cmd += ["--sine", f"{s['amplitude_v']!r},{s['frequency_hz']!r},{s['phase_lag_rad']!r}"]
    (d / "command.txt").write_text("# run from this directory to reproduce trajectory.*\n" + shlex.join(cmd) + "\n", encoding="utf-8")
    (d / "summary.json").write_text(json.dumps(plain(summary), indent=2) + "\n", encoding="utf-8")


def run(args: argparse.Namespace) -> int:
    from ..report.style import save as save_figure
    from ..robot import load_robot
    from ..sim import SimConfig, simulate

    robot = load_robot(args.robot)
    kw = {"duration": args.duration, "record_rate": args.record_rate}
    if args.dt is not None:
        kw["dt"] = args.dt
    cfg = SimConfig(**kw)
    window, plot_in_out = _checks(args, cfg)
    ctrl, source, extra = _controller(args, robot)
    if args.heading is None:
        rec = simulate(robot, ctrl, cfg, progress=Bar("mubot simulate", not (args.json or args.quiet), " s"))
        heading = None
    else:
        rec, heading = _heading(args, robot, cfg)
    m = rec.metrics(window)
    summary = {k: float(m[k][0]) for k, _ in SUMMARY_KEYS}
    summary.update(
        robot=robot.name,
        duration_s=cfg.duration,
        dt_s=cfg.dt,
        window_s=list(window),
        total_power_w=float(m["total_power_w"][0]),
        diverged=bool(rec.diverged[0]),
        controller=source,
    )
    if heading is not None:
        summary["heading"] = heading
    if rec.diverged[0]:
        summary["t_diverged_s"] = float(rec.t_diverged[0])
    if args.plot:
        from ..report.figures import simulation_figure

        if heading is not None:  # where it went matters more than the wiggle
            from ..report.figures import trajectory_figure

            fig = trajectory_figure(rec, 0, title=f"{robot.name}: heading {args.heading:g}°")
        else:
            fig = simulation_figure(rec, 0, None, window=window)
        summary["plot"] = str(args.plot)
        if plot_in_out is None:
            save_figure(fig, args.plot)
    if args.out:
        with atomic_dir(args.out, overwrite=args.overwrite) as d:
            if plot_in_out is not None:
                (d / plot_in_out).parent.mkdir(parents=True, exist_ok=True)
                save_figure(fig, d / plot_in_out)
            _write_out(d, args, rec, cfg, window, source, extra, summary)
        summary["out"] = str(args.out)
    if args.json:
        emit(summary, True)
    else:
        print(f"mubot simulate: {robot.name}, {cfg.duration:g} s, window {window[0]:g}–{window[1]:g} s")
        rows = [(k, summary[k], u) for k, u in SUMMARY_KEYS]
        if rec.diverged[0]:
            rows.append(("DIVERGED at", summary["t_diverged_s"], "s"))
        emit(summary, False, rows)
        if args.out:
            print(f"  wrote {args.out}/trajectory.npz, trajectory.csv, summary.json")
    return 0 if not rec.diverged[0] else 1
