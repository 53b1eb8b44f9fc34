"""``mubot animate``: an animation of the robot swimming (top view, to scale)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..errors import ConfigError, check_number
from .common import emit, writable_file
from .progress import Bar


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", metavar="PARAMS_OR_RUN_DIR",
                   help="a training run directory, a CPG preset or TOML, or a JSON of CPG parameters")
    p.add_argument("--which", choices=("learned", "best", "best-final"), default=None,
                   help="with a run directory: the learned mean (default), the best rollout, or the final episode's best")
    p.add_argument("--robot", help="robot preset or TOML (default: the run's, or mubot-5)")
    p.add_argument("--duration", type=float, help="seconds (default: the run's rollout, or 11)")
    p.add_argument("--fps", type=float, default=None, help="frames per second (default 20; 30 with --tank)")
    p.add_argument("--trail", type=float, default=3.0, help="seconds of head path drawn behind it (default 3; 0: the whole path)")
    p.add_argument("--out", default=None, metavar="FILE", help="swim.gif (Pillow) or swim.mp4 (needs ffmpeg); with --tank "
                   "tank.mp4 or .avi (OpenCV; default tank.mp4)")
    p.add_argument("--tank", action="store_true", help="a synthetic top-view tank video for mubot track: water, uneven light, "
                   "a checkerboard, head and tail markers; its calibration and empty tank written beside it")
    p.add_argument("--tilt", type=float, metavar="DEG", help="with --tank: the camera's tilt from the vertical (default 5)")
    p.add_argument("--noise", type=float, metavar="S", help="with --tank: sensor noise, σ in grey levels (default 0)")
    p.add_argument("--blur", type=float, metavar="PX", help="with --tank: lens blur, Gaussian σ in px (default 0)")
    p.add_argument("--size", metavar="WxH", help="with --tank: frame size in px (default 1280x720)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress output on stderr")


def _parameters_file(src: Path, space) -> dict:
    """The parameters of a JSON file: an object of name → value, or one with a "parameters" object
    (best.json, final.json's blocks)."""
    try:
        data = json.loads(src.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(f"PARAMS_OR_RUN_DIR: {src}: not UTF-8 text (byte {exc.start}); expected a JSON of parameters") from None
    except json.JSONDecodeError as exc:
        raise ConfigError(f"PARAMS_OR_RUN_DIR: {src}: not valid JSON ({exc})") from None
    params = data.get("parameters", data) if isinstance(data, dict) else data
    if not isinstance(params, dict):
        raise ConfigError(f"PARAMS_OR_RUN_DIR: {src}: expected a JSON object of parameters "
                          f"({', '.join(space.names)}), got a {type(params).__name__}")
    missing = [n for n in space.names if n not in params]
    if missing:
        raise ConfigError(f"parameters: missing {', '.join(missing)} (expected {', '.join(space.names)})")
    bad = [n for n in space.names if isinstance(params[n], bool) or not isinstance(params[n], (int, float))]
    if bad:
        raise ConfigError(f"parameters: {bad[0]} must be a number, got {params[bad[0]]!r}")
    return params


def _rollout(args, progress, record_rate: float = 100.0):
    import numpy as np

    from ..cpg import Start, cpg_rollout, load_cpg
    from ..robot import load_robot
    from ..sim import SimConfig
    from ..train.runfiles import open_run

    src = Path(args.source)
    if ("/" in args.source or src.suffix in (".json", ".toml")) and not src.exists():
        raise ConfigError(f"PARAMS_OR_RUN_DIR: {args.source!r} not found (a run directory, a CPG preset or TOML, or a JSON of parameters)")
    if args.duration is not None:
        check_number(args.duration, "--duration", minimum=0.0, strict_min=True, maximum=3600.0)
    if src.is_dir():
        run = open_run(src)
        params, _ = run.parameters(args.which or "learned")
        # a co-designed run's parameters include its body: the animation swims that body
        body = run.cfg.design.robot_of(np.array([float(params[n]) for n in run.cfg.design.names]), run.cfg.robot)
        robot = load_robot(args.robot) if args.robot else (body or run.cfg.robot)
        space, fluid, mode = run.cfg.space, run.cfg.fluid, run.cfg.mode
        ramp = run.cfg.evaluation.ramp_s  # the run's soft start: the rollout it scored from rest
        duration = args.duration or run.cfg.sim.duration
        label = f"{run.cfg.name}: {args.which or 'learned'}"
    else:
        if args.which is not None:
            raise ConfigError("--which: only with a run directory (a preset, TOML or JSON has one set of parameters)")
        robot = load_robot(args.robot or "mubot-5")
        fluid, mode, ramp = None, "in-loop", 0.0
        duration = args.duration or 11.0
        if src.suffix == ".json":
            space = load_cpg("thesis-table-4-1").resized(robot.n_joints).space
            params = _parameters_file(src, space)
            label = src.name
        else:
            spec = load_cpg(args.source).resized(robot.n_joints)
            space, params, label = spec.space, None, spec.name
    x = space.defaults() if params is None else np.array([float(params[n]) for n in space.names])
    roll = cpg_rollout(robot, space, x[None], SimConfig(duration=duration, record_rate=record_rate), mode=mode, fluid=fluid,
                       start=Start(ramp))
    return roll.recording, label


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--size: expected WxH in px (e.g. 1280x720), got {text!r}") from None
    if not (32 <= w <= 4096 and 32 <= h <= 4096) or w % 2 or h % 2:
        raise ConfigError(f"--size: expected even W and H from 32 to 4096 px, got {text!r}")
    return w, h


def _tank(args: argparse.Namespace) -> int:
    """``--tank``: the synthetic video of :mod:`mubot.track.synthetic`."""
    from ..track.synthetic import write_tank_video

    out = writable_file(args.out or "tank.mp4", "--out", (".mp4", ".avi"))
    fps = check_number(30.0 if args.fps is None else args.fps, "--fps", minimum=1.0, maximum=240.0)
    tilt = check_number(5.0 if args.tilt is None else args.tilt, "--tilt", minimum=0.0, maximum=30.0)
    noise = check_number(args.noise or 0.0, "--noise", minimum=0.0, maximum=50.0)
    blur = check_number(args.blur or 0.0, "--blur", minimum=0.0, maximum=10.0)
    size = _size(args.size or "1280x720")
    bar = Bar("mubot animate", not (args.json or args.quiet), " frames")
    rec, label = _rollout(args, bar, record_rate=500.0)
    res = write_tank_video(rec, out, fps=fps, size=size, tilt_deg=tilt, noise=noise, blur=blur, progress=bar)
    m = rec.metrics((max(0.0, rec.t[-1] - 3.0), rec.t[-1]))
    res.update({k: float(m[k][0]) for k in ("mean_forward_speed_m_s", "path_speed_m_s", "mean_yaw_rate_rad_s")},
               final_heading_deg=float(m["final_heading_rad"][0]) * 57.29577951308232, source=label)
    if args.json:
        emit(res, True)
    else:
        print(f"mubot animate: {res['frames']} frames at {fps:g} fps, {size[0]}x{size[1]}, tilt {tilt:g}° -> {res['out']} "
              f"(calibration {res['calibration']})")
    return 0


def run(args: argparse.Namespace) -> int:
    from ..report.animate import animate_recording

    if args.tank:
        return _tank(args)
    for opt in ("tilt", "noise", "blur", "size"):
        if getattr(args, opt) is not None:
            raise ConfigError(f"--{opt}: only with --tank")
    out = writable_file(args.out or "swim.gif", "--out", (".gif", ".mp4"))
    args.fps = 20.0 if args.fps is None else args.fps
    check_number(args.fps, "--fps", minimum=0.0, strict_min=True, maximum=100.0)
    check_number(args.trail, "--trail", minimum=0.0)
    bar = Bar("mubot animate", not (args.json or args.quiet), " frames")
    rec, label = _rollout(args, bar)
    res = animate_recording(rec, out, fps=args.fps, title=f"{label} on {rec.robot.name}", progress=bar,
                            trail_s=args.trail or float(rec.t[-1]))
    m = rec.metrics((max(0.0, rec.t[-1] - 3.0), rec.t[-1]))
    res["mean_forward_speed_m_s"] = float(m["mean_forward_speed_m_s"][0])
    if args.json:
        emit(res, True)
    else:
        print(f"mubot animate: {res['frames']} frames at {res['fps']:g} fps, {res['size'][0]}x{res['size'][1]} -> {res['out']}")
    return 0
