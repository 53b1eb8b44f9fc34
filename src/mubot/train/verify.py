"""Verification of an answer: a learned CPG re-simulated at half and a quarter of its time step
and from perturbed starts, with two flags (issue 22; the project's rule: a simulated number is a
result only if it moves by less than 1 % at a quarter of the step).

    block = verify(Problem.of(cfg), x, cfg.verification)
    block["dt_sensitive"], block["start_sensitive"]

The block (``final.json``'s ``verification``, ``mubot verify --json``):

``dt_s``, ``speeds_m_s``, ``rewards``   the answer from rest (with the run's soft start) at dt, dt/2,
                                          dt/4 (the speed over the reward's window, m/s)
``dt_change``                             |v(dt) − v(dt/4)| / max(|v(dt/4)|, 1 mm/s)
``dt_sensitive``                          dt_change > tolerance (or it diverges at one step only)
``start_speeds_m_s``, ``start_rewards``   the K perturbed starts at dt (:mod:`mubot.train.evaluation`)
``start_spread_m_s``, ``start_reward_spread``  max − min over the start from rest and the K others
``start_change``                          max_k |v_k − v(dt)| / max(|v(dt)|, 1 mm/s)
``start_sensitive``                       start_change > tolerance
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..cpg import Start, cpg_controller, cpg_rollout
from ..cpg.params import ParameterSpace
from ..physics.fluid import Fluid
from ..rewards import Reward
from ..robot import Robot
from ..sim import SimConfig
from .config import TrainConfig
from .evaluation import VerificationSettings, perturbed_starts

__all__ = ["Problem", "verify", "SPEED_FLOOR", "flag_line", "relative_change"]

#: m/s: the smallest speed a relative change is measured against (a gait that does not swim
#: moves by less than 1 % of 1 mm/s, not of nothing)
SPEED_FLOOR = 1.0e-3


@dataclass(frozen=True)
class Problem:
    """What an answer is simulated in: the body, the CPG's parameter space, the time settings,
    the CPG mode and control rate, the fluid, the reward and the soft start (s)."""

    robot: Robot
    space: ParameterSpace
    sim: SimConfig
    mode: str
    control_rate: float
    fluid: Fluid
    reward: Reward
    ramp_s: float = 0.0

    @staticmethod
    def of(cfg: TrainConfig) -> "Problem":
        """A training configuration's problem (its own time step, reward and soft start)."""
        return Problem(cfg.robot, cfg.space, cfg.sim, cfg.mode, cfg.control_rate, cfg.fluid, cfg.reward,
                       cfg.evaluation.ramp_s)


def _scores(pb: Problem, x: np.ndarray, dt: float, start: Start) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(speeds m/s, rewards, diverged) of the rows of ``x`` (B, d) at step ``dt`` from ``start``."""
    sim = SimConfig(duration=pb.sim.duration, dt=dt, record_rate=pb.sim.record_rate, threads=pb.sim.threads)
    rec = cpg_rollout(pb.robot, pb.space, x, sim, mode=pb.mode, control_rate=pb.control_rate, fluid=pb.fluid,
                      record="minimal", start=start).recording
    m = rec.metrics(pb.reward.window(sim.duration))
    return m["mean_forward_speed_m_s"], pb.reward(rec), rec.diverged


def relative_change(v: np.ndarray, ref: np.ndarray | float) -> np.ndarray:
    """|v − ref| / max(|ref|, SPEED_FLOOR), elementwise (speeds in m/s): the dt and start rules'
    measure of how far a speed moved."""
    ref = np.asarray(ref, dtype=float)
    return np.abs(np.asarray(v, dtype=float) - ref) / np.maximum(np.abs(ref), SPEED_FLOOR)


def _change(v: np.ndarray, ref: float) -> float:
    return float(np.max(relative_change(v, ref))) if np.size(v) else 0.0


def verify(pb: Problem, x: np.ndarray, settings: VerificationSettings) -> dict:
    """The verification block of parameter vector ``x`` (d,) in problem ``pb`` (module docstring)."""
    x = np.asarray(x, dtype=float)[None]
    dts = [pb.sim.dt, pb.sim.dt / 2, pb.sim.dt / 4]
    runs = [_scores(pb, x, dt, Start(pb.ramp_s)) for dt in dts]
    speeds = [float(r[0][0]) for r in runs]
    rewards = [float(r[1][0]) for r in runs]
    div = [bool(r[2][0]) for r in runs]
    diverged = any(div)
    k = settings.starts
    sv = sr = np.zeros(0)
    if k:
        nz = int(cpg_controller([pb.space.network(x[0])], pb.robot.n_joints).z0.shape[1])
        dz, pose = perturbed_starts(pb.robot, nz, k + 1, settings.perturbation)
        sv, sr, sd = _scores(pb, np.repeat(x, k, axis=0), pb.sim.dt, Start(pb.ramp_s, dz[1:], pose[1:]))
        diverged = diverged or bool(np.any(sd))
    dt_change = _change([speeds[0]], speeds[2])
    start_change = _change(sv, speeds[0])
    all_v, all_r = np.concatenate([[speeds[0]], sv]), np.concatenate([[rewards[0]], sr])
    return {
        "dt_s": dts, "speeds_m_s": speeds, "rewards": rewards,
        # a rollout that diverges at one step and not at another is as sensitive as it gets
        "dt_change": dt_change, "dt_sensitive": bool(dt_change > settings.tolerance or len(set(div)) > 1),
        **settings.to_dict(), "ramp_s": pb.ramp_s,
        "start_speeds_m_s": [float(v) for v in sv], "start_rewards": [float(r) for r in sr],
        "start_spread_m_s": float(np.ptp(all_v)), "start_reward_spread": float(np.ptp(all_r)),
        "start_change": start_change, "start_sensitive": bool(start_change > settings.tolerance),
        "diverged": diverged,
    }


def flag_line(block: dict) -> str | None:
    """One line saying which flags a verification block sets (None if neither)."""
    parts = []
    v = block["speeds_m_s"]
    if block["dt_sensitive"]:
        parts.append(f"dt_sensitive: {v[0]:.4g} m/s at dt = {block['dt_s'][0]:g} s, {v[2]:.4g} at dt/4 "
                     f"({100 * block['dt_change']:.2g} % > {100 * block['tolerance']:g} %)")
    if block["start_sensitive"]:
        sv = block["start_speeds_m_s"]
        parts.append(f"start_sensitive: {min(sv):.4g}–{max(sv):.4g} m/s from {len(sv)} perturbed starts against "
                     f"{v[0]:.4g} from rest ({100 * block['start_change']:.2g} % > {100 * block['tolerance']:g} %)")
    return "; ".join(parts) if parts else None
