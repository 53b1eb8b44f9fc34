"""A PD heading controller: each control step it measures the body heading, low-passes it (the
gait wiggles the body at the CPG's frequency) and sets every module's steering asymmetry to

    steer = clip(k_p e − k_d ψ̇_f, ±limit),  e = wrap(ψ_cmd − ψ_f)

where ψ_f is the filtered heading (first-order, time constant ``filter_s``) and ψ̇_f its rate.
Positive steer turns left (counter-clockwise), so a positive error steers toward the command.
The default gains come from the step response measured in ``benchmarks/run.py turning`` on the
wave CPG and mubot-5 (a 90° step: rise 10–90 % in ~6 s, the turn itself saturating the steer;
overshoot ~1 %; steady error < 0.5°); lower k_p gives no overshoot and a slower rise.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..cpg import CPGSpec, load_cpg
from ..cpg.network import ModularNetwork, steer_factors
from ..errors import ConfigError, check_number
from ..physics.fluid import Fluid
from ..physics.model import model_for
from ..robot import Robot, load_robot
from ..sim import DEFAULT_DT, ControllerBatch, Recording, SimConfig, State, advance
from ..sim.controllers import matsuoka
from ..sim.recording import body_heading

__all__ = ["HeadingPD", "HeadingRun", "steer_heading", "step_response", "steerable_controller", "steered_rows"]


@dataclass(frozen=True)
class HeadingPD:
    """Gains: ``kp`` steer per rad of heading error, ``kd`` steer per rad/s of heading rate,
    ``limit`` the largest |steer| (the CPG stops oscillating beyond ~0.14), ``filter_s`` (s) the
    heading filter's time constant."""

    kp: float = 1.0
    kd: float = 0.5
    limit: float = 0.12
    filter_s: float = 0.5

    def __post_init__(self) -> None:
        check_number(self.kp, "heading.kp", minimum=0.0)
        check_number(self.kd, "heading.kd", minimum=0.0)
        check_number(self.limit, "heading.limit", minimum=0.0, maximum=0.5)
        check_number(self.filter_s, "heading.filter_s", minimum=0.0)


@dataclass
class HeadingRun:
    """A heading-controlled rollout: its recording (pose, rates, CPG state, energies; no
    voltages) and, per control step, the command, the filtered heading and the steer."""

    recording: Recording
    t_control: np.ndarray  # s
    command: np.ndarray  # rad
    heading_filtered: np.ndarray  # rad, unwrapped
    steer: np.ndarray


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def steerable_controller(spec: CPGSpec, n_joints: int) -> tuple[ControllerBatch, np.ndarray]:
    """(controller of one rollout, its modules' tonic inputs without steer (2m)): rows steered by
    ``steer`` (one per rollout) are :func:`steered_rows` ``(rows, inputs, steer)``."""
    net = spec.resized(n_joints).network
    if not isinstance(net, ModularNetwork):
        raise ConfigError("cpg: heading control needs a modular network (model = \"modular\")")
    mat = net.to_matsuoka()
    row = mat.controller_row()
    m = net.modules
    # the tonic inputs without the network's own steer: the controller sets it each step
    u2 = matsuoka.inputs(row)[0, : 2 * m] / steer_factors(np.broadcast_to(np.asarray(net.steer, dtype=float), (m,)))
    ctrl = ControllerBatch(matsuoka.KIND, row[None].copy(), mat.z0()[None], None, n_joints)
    return ctrl, u2


def steered_rows(rows: np.ndarray, u2: np.ndarray, steer: np.ndarray) -> np.ndarray:
    """``rows`` (B, ·) with their modules' tonic inputs set to ``u2`` (2m, without steer) steered
    by ``steer`` (B,; > 0 turns left): a new array."""
    m = u2.shape[0] // 2
    s = matsuoka.inputs(rows)
    s[:, : 2 * m] = u2 * np.stack([steer_factors(np.full(m, v)) for v in np.atleast_1d(steer)])
    return matsuoka.with_inputs(rows, s)


def steer_heading(robot: Robot | str, cpg: str | CPGSpec, heading: float | Callable[[float], float], duration: float = 20.0,
                  gains: HeadingPD = HeadingPD(), control_rate: float = 20.0, record_rate: float = 100.0,
                  dt: float = DEFAULT_DT, fluid: Fluid | None = None) -> HeadingRun:
    """Swim ``duration`` s under the CPG ``cpg`` steered onto ``heading`` (rad, or a function of
    t in s), starting at heading 0; the CPG runs in the loop as in ``mubot simulate --cpg``."""
    robot = load_robot(robot)
    fluid = Fluid() if fluid is None else fluid
    cfg = SimConfig(duration=duration, dt=dt, record_rate=record_rate)
    per_control = cfg.steps_per_record * max(1, int(round(record_rate / control_rate)))
    if abs(per_control * dt - 1.0 / control_rate) > 1e-9:
        raise ConfigError(f"control_rate: 1/{control_rate:g} s must be a whole number of record periods (1/{record_rate:g} s)")
    command = heading if callable(heading) else (lambda t, h=float(heading): h)
    ctrl, u2 = steerable_controller(load_cpg(cpg), robot.n_joints)
    state = State.initial(robot, ctrl.z0)
    n_rec = cfg.n_records
    q, qd, z, e = (np.empty((1, n_rec + 1, a.shape[1])) for a in (state.q, state.qd, state.z, state.energy))
    log_t, log_cmd, log_psi, log_steer = [], [], [], []
    psi_f = psi_prev = 0.0
    steer = 0.0
    every = per_control // cfg.steps_per_record
    for r in range(n_rec + 1):
        if r % every == 0 and r < n_rec:  # a control step: measure, filter, steer
            t = r / record_rate
            psi = psi_f + _wrap(float(body_heading(state.q[0])) - psi_f)  # unwrapped next to the filter
            alpha = 1.0 if gains.filter_s == 0 else min(1.0, (1.0 / control_rate) / gains.filter_s)
            psi_prev, psi_f = psi_f, psi_f + alpha * (psi - psi_f)
            rate = (psi_f - psi_prev) * control_rate if r else 0.0
            steer = float(np.clip(gains.kp * _wrap(command(t) - psi_f) - gains.kd * rate, -gains.limit, gains.limit))
            ctrl.rows[:] = steered_rows(ctrl.rows, u2, np.array([steer]))
            log_t.append(t), log_cmd.append(command(t)), log_psi.append(psi_f), log_steer.append(steer)
        for buf, a in ((q, state.q), (qd, state.qd), (z, state.z), (e, state.energy)):
            buf[0, r] = a[0]
        if r < n_rec:
            advance(robot, ctrl, state, cfg.steps_per_record, dt, fluid)
    rec = Recording(robot=robot, config=cfg, t=np.arange(n_rec + 1) / record_rate, q=q, qd=qd, z=z, command=None,
                    voltage=None, current=None, torque=None, energy=e, max_abs_joint_angle=state.max_abs_joint_angle,
                    diverged=state.diverged, t_diverged=state.t_diverged, model=model_for(robot, fluid)[0])
    return HeadingRun(rec, np.array(log_t), np.array(log_cmd), np.array(log_psi), np.array(log_steer))


def step_response(run: HeadingRun, target: float, band_deg: float = 5.0) -> dict[str, float]:
    """Of a step from heading 0 to ``target`` (rad) at t = 0: rise time 10 → 90 % (s), overshoot
    (% of the step), settling time into ±``band_deg`` for good (s), and the steady-state error
    (mean |error| over the final 3 s, deg), all from the body heading averaged over 1 s windows
    (the gait's wiggle removed)."""
    rec = run.recording
    psi = np.unwrap(body_heading(rec.q[0]))
    k = max(1, int(round(rec.config.record_rate)))
    smooth = np.convolve(psi, np.ones(k) / k, mode="same")
    t = rec.t
    ok = (t >= t[0] + 0.5) & (t <= t[-1] - 0.5)  # the moving average is whole there
    t, smooth = t[ok], smooth[ok]
    frac = smooth / target
    t10 = t[np.argmax(frac >= 0.1)] if (frac >= 0.1).any() else math.nan
    t90 = t[np.argmax(frac >= 0.9)] if (frac >= 0.9).any() else math.nan
    err = np.degrees(np.abs(smooth - target))
    outside = np.nonzero(err > band_deg)[0]
    settle = t[outside[-1] + 1] if outside.size and outside[-1] + 1 < t.size else (t[0] if not outside.size else math.nan)
    late = t >= t[-1] - 3.0
    return {"rise_time_s": float(t90 - t10), "overshoot_pct": float(max(0.0, (frac.max() - 1.0) * 100)),
            "settling_time_s": float(settle), "steady_error_deg": float(err[late].mean()),
            "final_heading_deg": float(np.degrees(smooth[-1]))}
