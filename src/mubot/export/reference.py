"""The Python reference the C export is held to: the network alone driven at a control rate,
the joint angles held over each control period (zero-order hold), as ``mubot_cpg_step`` runs it.

Inside the simulator the CPG is integrated together with the body (φ varies within a step); on
the robot each ``mubot_cpg_step(dt, φ_k, V)`` holds φ_k constant for dt. mubot has no integration
of the network alone with an input (:func:`mubot.cpg.integrate` runs it with φ = 0), so this is
that loop, written once: the right-hand side, the kink finder and the output map are mubot's
own compiled functions (:func:`mubot.sim.controllers.matsuoka.derivative`, ``first_kink``,
``command``), the RK4 step and the step cutting those of ``matsuoka.integrate_network`` in
NumPy (the tests hold it to :func:`mubot.cpg.integrate` open loop). Each control period of dt s
is cut into n = ceil(dt / step) equal RK4 steps (a whole multiple to rounding counts as one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..cpg import MatsuokaNetwork
from ..errors import ConfigError, check_int, check_number
from ..sim.controllers import matsuoka

__all__ = ["HeldTrajectory", "substeps", "held_rollout"]


@dataclass
class HeldTrajectory:
    """Per control period k = 0..ticks: t (s), the state z (x, x') at its start, the command O y
    and the applied voltage clip(O y, ±V_max) (V); ``kinks[k]``: cuts of period k's steps."""

    t: np.ndarray  # (ticks + 1,)
    z: np.ndarray  # (ticks + 1, 2n)
    command: np.ndarray  # (ticks + 1, n_joints)
    voltage: np.ndarray  # (ticks + 1, n_joints)
    kinks: np.ndarray  # (ticks,)


def substeps(dt: float, step_s: float, tol: float = 1e-9) -> int:
    """The number of equal RK4 steps a control period of ``dt`` s is cut into: ⌈dt / step⌉,
    dt / step itself when it is a whole number to ``tol`` (relative), as ``mubot_cpg_step``."""
    q = dt / step_s
    n = int(math.floor(q))
    if q - n > tol * q:
        n += 1
    return max(n, 1)


def _rk4(row: np.ndarray, z: np.ndarray, phi: np.ndarray, h: float, K: np.ndarray) -> np.ndarray:
    """One RK4 step of h s from z (matsuoka._network_step's arithmetic); stages left in K[0..3]."""
    matsuoka.derivative(row, z, phi, K[0])
    for r in range(1, 4):
        c = 0.5 * h if r < 3 else h
        K[4] = z + c * K[r - 1]
        matsuoka.derivative(row, K[4], phi, K[r])
    return z + h / 6.0 * (K[0] + 2.0 * K[1] + 2.0 * K[2] + K[3])


def _substep(row: np.ndarray, z: np.ndarray, phi: np.ndarray, h: float, K: np.ndarray, n: int) -> tuple[np.ndarray, int]:
    """One step of h s cut at the kinks of max(0, x), at most 2n times (integrate_network's loop)."""
    h_left = h
    cuts = 0
    for ev in range(2 * n + 1):
        z1 = _rk4(row, z, phi, h_left, K)
        s = matsuoka.first_kink(row, z, z1, K, h_left, 1e-9 / h_left)
        if s > 1.0 or ev == 2 * n:
            return z1, cuts
        h1 = s * h_left
        z = _rk4(row, z, phi, h1, K)
        h_left -= h1
        cuts += 1
    return z, cuts  # pragma: no cover - the loop always returns


def held_rollout(net: MatsuokaNetwork, dt: float, ticks: int, step_s: float, joint_angles: np.ndarray | None = None,
                 voltage_limit: np.ndarray | float = np.inf) -> HeldTrajectory:
    """``ticks`` control periods of ``dt`` s (RK4 steps of at most ``step_s`` s) from the
    network's initial state, ``joint_angles[k]`` (rad, (ticks, n_joints); None: 0) held over
    period k; the voltages clipped at ±``voltage_limit`` (V)."""
    check_number(dt, "dt", minimum=0.0, strict_min=True)
    check_number(step_s, "step_s", minimum=0.0, strict_min=True)
    ticks = check_int(ticks, "ticks", minimum=0)
    nj = net.n_outputs
    phi_all = np.zeros((ticks, max(nj, 1))) if joint_angles is None else np.asarray(joint_angles, dtype=float)
    if phi_all.shape != (ticks, max(nj, 1)):
        raise ConfigError(f"joint_angles: expected shape {(ticks, nj)}, got {phi_all.shape}")
    row = net.controller_row()
    z = net.z0().astype(float)
    K = np.zeros((5, z.size))
    n = substeps(dt, step_s)
    h = dt / n
    zs = np.zeros((ticks + 1, z.size))
    cmd = np.zeros((ticks + 1, nj))
    kinks = np.zeros(ticks, dtype=int)
    for k in range(ticks + 1):
        zs[k] = z
        matsuoka.command(row, z, cmd[k])
        if k == ticks:
            break
        phi = np.ascontiguousarray(phi_all[k])
        for _ in range(n):
            z, c = _substep(row, z, phi, h, K, net.n)
            kinks[k] += c
    vmax = np.broadcast_to(np.asarray(voltage_limit, dtype=float), (nj,))
    return HeldTrajectory(np.arange(ticks + 1) * dt, zs, cmd, np.clip(cmd, -vmax, vmax), kinks)
