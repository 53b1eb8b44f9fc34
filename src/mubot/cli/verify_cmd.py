"""``mubot verify``: an answer (a run's learned CPG, or a CPG file) re-simulated at dt/2 and dt/4
and from perturbed starts, with the flags ``dt_sensitive`` and ``start_sensitive``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ConfigError, check_int, check_number
from .common import emit

#: what a CPG file is scored with (a run directory has its own reward)
CPG_FILE_REWARD = "thesis-trial1"


def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("target", metavar="RUN_DIR_OR_CPG_TOML", help="a training run directory, or a CPG preset or TOML file")
    p.add_argument("--which", choices=("learned", "best", "best-final"), default="learned",
                   help="of a run: the learned mean (default), the best rollout, or the final episode's best")
    p.add_argument("--robot", help="of a CPG file: robot preset or TOML file (default mubot-5)")
    p.add_argument("--duration", type=float, help="of a CPG file: seconds (default 11)")
    p.add_argument("--dt", type=float, help="of a CPG file: the physics step in s (default 2 ms)")
    p.add_argument("--ramp", type=float, help="of a CPG file: the soft start in s (default 0)")
    p.add_argument("--starts", type=int, help="perturbed starts (default the run's [verification] starts, else 8)")
    p.add_argument("--json", action="store_true", help="print the verification block as one JSON object")


def _of_run(args: argparse.Namespace, run_dir: Path):
    import numpy as np

    from ..train.runfiles import open_run
    from ..train.verify import Problem

    for opt in ("robot", "duration", "dt", "ramp"):
        if getattr(args, opt) is not None:
            raise ConfigError(f"--{opt}: only for a CPG file (a run directory verifies with its own settings)")
    run = open_run(run_dir)
    p, label = run.parameters(args.which)
    return Problem.of(run.cfg), np.array([p[n] for n in run.cfg.space.names]), run.cfg.verification, f"{run.cfg.name}: {label}"


def _of_cpg_file(args: argparse.Namespace):
    from ..cpg import load_cpg
    from ..physics.fluid import Fluid
    from ..rewards import reward_from_spec
    from ..robot import load_robot
    from ..sim import SimConfig
    from ..train.evaluation import VerificationSettings
    from ..train.verify import Problem

    for opt, lo, hi in (("duration", 0.0, 1.0e5), ("dt", 1.0e-6, 0.05), ("ramp", 0.0, 1.0e3)):
        if getattr(args, opt) is not None:
            check_number(getattr(args, opt), f"--{opt}", minimum=lo, strict_min=opt == "duration", maximum=hi)
    robot = load_robot(args.robot or "mubot-5")
    spec = load_cpg(args.target).resized(robot.n_joints)
    if spec.space is None:
        raise ConfigError(f"{args.target}: a modular CPG (model = \"modular\") is needed to verify it")
    kw = {"duration": 11.0 if args.duration is None else args.duration, "record_rate": 10.0}
    if args.dt is not None:
        steps = 1.0 / (kw["record_rate"] * args.dt)
        if abs(steps - round(steps)) > 1e-9 * steps:
            raise ConfigError(f"--dt: the speeds are recorded every 0.1 s, a whole number of steps; got {args.dt:g} s "
                              "(e.g. 0.002, 0.0025, 0.004, 0.005, 0.01)")
        kw["dt"] = args.dt
    sim = SimConfig(**kw)
    reward = reward_from_spec(CPG_FILE_REWARD)
    reward.check_duration(sim.duration)
    pb = Problem(robot, spec.space, sim, "in-loop", 20.0, Fluid(), reward, args.ramp or 0.0)
    return pb, spec.space.defaults(), VerificationSettings(), str(args.target)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from ..train.verify import flag_line, verify

    target = Path(args.target)
    if target.is_dir():
        pb, x, settings, label = _of_run(args, target)
    else:
        if args.which != "learned":
            raise ConfigError("--which: only for a run directory")
        pb, x, settings, label = _of_cpg_file(args)
    if args.starts is not None:
        settings = replace(settings, starts=check_int(args.starts, "--starts", minimum=0, maximum=1000))
    block = verify(pb, x, settings)
    line = flag_line(block)
    if line:
        sys.stderr.write(f"mubot verify: {label}: {line}\n")
    if args.json:
        emit({"target": str(args.target), **block}, True)
        return 0
    print(f"mubot verify: {label}, {pb.sim.duration:g} s on {pb.robot.name}")
    v, r = block["speeds_m_s"], block["rewards"]
    rows = [(f"speed at dt = {d:g} s", s, "m/s") for d, s in zip(block["dt_s"], v)]
    rows += [(f"reward at dt = {d:g} s", x_, "") for d, x_ in zip(block["dt_s"], r)]
    rows += [("dt_change", block["dt_change"], ""), ("dt_sensitive", block["dt_sensitive"], "")]
    if block["start_speeds_m_s"]:
        rows += [(f"speeds from {settings.starts} perturbed starts", block["start_speeds_m_s"], "m/s"),
                 ("start_spread_m_s", block["start_spread_m_s"], "m/s"), ("start_change", block["start_change"], "")]
    rows.append(("start_sensitive", block["start_sensitive"], ""))
    emit(block, False, rows)
    return 0
