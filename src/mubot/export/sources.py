"""What an export starts from: a training run's learned CPG, or a CPG description and a robot.

:class:`ExportSource` is the network (thesis eq. 2.1 / 2.2 before compilation), the robot whose
joints it drives (their count and the actuator's ±voltage limit, V), the integrator's step (s),
the control rate (Hz) and the lines that say where it came from (written at the top of every
generated file).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cpg import CPGSpec, MatsuokaNetwork, ModularNetwork, OriginalNetwork, load_cpg
from ..errors import ConfigError
from ..robot import Robot, load_robot
from ..sim.config import DEFAULT_DT
from ..train.runfiles import open_run

__all__ = ["ExportSource", "WHICH", "from_run", "from_cpg", "resolve_source", "network_lines"]

#: the parameters of a run that can be exported (mubot.train.runfiles.RunFiles.parameters)
WHICH = ("learned", "best", "best-final")

Network = ModularNetwork | OriginalNetwork | MatsuokaNetwork


@dataclass(frozen=True)
class ExportSource:
    """A network to export and its context (see the module docstring)."""

    network: Network
    robot: Robot
    step_s: float = DEFAULT_DT  # s: the RK4 step mubot integrated the network with
    control_rate_hz: float = 20.0  # Hz: the rate of the run's voltages.csv
    name: str = "cpg"
    provenance: tuple[str, ...] = field(default_factory=tuple)
    parameters: dict[str, float] = field(default_factory=dict)  # the learned values, by name


def _format_values(v: np.ndarray | float) -> str:
    a = np.atleast_1d(np.asarray(v, dtype=float))
    if a.size == 1 or np.ptp(a) == 0:
        return f"{float(a[0])!r}"
    return "[" + ", ".join(repr(float(x)) for x in a) + "]"


def network_lines(net: Network) -> list[str]:
    """Human-readable lines describing a network's structure and values (for the file headers)."""
    if isinstance(net, ModularNetwork):
        lines = [f"modular Matsuoka network (thesis eq. 2.2): {net.modules} modules, coupling {net.coupling!r}, "
                 f"chain {str(net.chain).lower()}, feedback_from {net.feedback_from}"]
        names = ["b", "tau1", "tau2", "a", "w", "u"] + (["beta"] if net.coupling == "phase-bias" else [])
        vals = [f"{p} = {_format_values(getattr(net, p))}" for p in names]
        if net.amplitude is not None:
            vals.append(f"amplitude = {_format_values(net.amplitude)} V")
        else:
            vals.append(f"gain_v = {_format_values(net.gain)} V")
        vals.append(f"feedback_gain = {_format_values(net.feedback_gain)} per rad")
        return lines + ["values: " + ", ".join(vals)]
    if isinstance(net, OriginalNetwork):
        return [f"original Matsuoka network (thesis eq. 2.1): {net.n} neurons"]
    return [f"general Matsuoka network: {net.n} neurons, {net.n_outputs} outputs"]


def from_cpg(spec: str | Path | CPGSpec, robot: Robot | str = "mubot-5", step_s: float = DEFAULT_DT) -> ExportSource:
    """A CPG preset or TOML (resized to the robot's joints, one module each) on ``robot``."""
    s = load_cpg(spec)
    rob = load_robot(robot)
    if s.model != "modular":
        raise ConfigError(f"cpg {s.name!r}: the original model (eq. 2.1) has no joint outputs; export a modular network")
    s = s.resized(rob.n_joints)
    src = s.name if isinstance(spec, CPGSpec) else str(Path(spec).resolve()) if Path(spec).is_file() else str(spec)
    prov = (f"source: CPG {src!r} ({s.description or s.name}) at its own parameter values",
            f"robot: {rob.name}, {rob.n_joints} joints")
    return ExportSource(s.network, rob, step_s, 20.0, s.name, prov)


def from_run(run_dir: str | Path, which: str = "learned") -> ExportSource:
    """The CPG of a training run (``which``: the learned mean, the best rollout, or the best of
    the final episode) on the run's robot, at the run's step: the physics step ``sim.dt_s`` in
    the in-loop mode, min(dt, 1 ms) in the precomputed mode (as :func:`mubot.cpg.cpg_rollout`)."""
    if which not in WHICH:
        raise ConfigError(f"--which: expected one of {', '.join(WHICH)}; got {which!r}")
    run = open_run(run_dir)
    cfg = run.cfg
    params, label = run.parameters(which)
    x = np.array([float(params[n]) for n in cfg.space.names])
    net = cfg.space.network(x)
    step = cfg.sim.dt if cfg.mode == "in-loop" else min(cfg.sim.dt, 1e-3)
    files = {"learned": "final.json (cpg_learned.toml)", "best": "best.json (cpg_best.toml, voltages.csv)",
             "best-final": "final.json best_of_final_episode"}[which]
    prov = (f"source: run directory {str(Path(run_dir).resolve())!r} ({cfg.name}, {run.episodes} episodes, "
            f"{'finished' if run.finished else 'unfinished'}): {which} = {label}, from {files}",
            f"CPG: {cfg.cpg.name!r}, layout {cfg.space.layout!r}, mode {cfg.mode!r}, control rate {cfg.control_rate:g} Hz",
            f"robot: {cfg.robot.name}, {cfg.robot.n_joints} joints (the run's robot.toml)")
    if cfg.evaluation.ramp_s > 0:  # the run's soft start is not in the exported step: the caller ramps
        prov += (f"soft start: the run scored its rollouts with the voltages ramped in over {cfg.evaluation.ramp_s:g} s "
                 f"([evaluation] ramp_s), r = 6s^5 - 15s^4 + 10s^3, s = t / {cfg.evaluation.ramp_s:g} s; this code does not "
                 f"ramp: scale its voltages by r while t < {cfg.evaluation.ramp_s:g} s",)
    return ExportSource(net, cfg.robot, float(step), float(cfg.control_rate), f"{cfg.name}-{which}", prov, params)


def resolve_source(source: str | Path, which: str | None = None, robot: str | None = None) -> ExportSource:
    """The export source of a command line's ``RUN_DIR_OR_CPG_TOML``: a run directory (``which``,
    default learned; no ``robot``: the run's), or a CPG TOML or preset name (no ``which``;
    ``robot`` default mubot-5)."""
    p = Path(source)
    if p.is_dir():
        if robot is not None:
            raise ConfigError("--robot: not with a run directory (the run's robot is exported; its robot.toml)")
        return from_run(p, which or "learned")
    if which is not None:
        raise ConfigError("--which: only with a run directory (a CPG preset or TOML has one set of parameters)")
    if ("/" in str(source) or p.suffix == ".toml") and not p.exists():
        raise ConfigError(f"RUN_DIR_OR_CPG_TOML: {str(source)!r} not found (a run directory, a CPG TOML or a CPG preset name)")
    return from_cpg(source, robot or "mubot-5")
