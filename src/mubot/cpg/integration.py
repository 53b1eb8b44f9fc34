"""Integrating Matsuoka networks: alone (batched RK4), or driving the robot.

Two modes for a CPG-driven rollout:
  ``in-loop``      the network is part of the simulator's state and advances with the body at
                   the physics step (default); the joint angles are there for feedback.
  ``precomputed``  the thesis's way (ch. 2, "Methodology…"): the whole output is solved first,
                   then sampled at the control rate (20 Hz) and held (zero-order hold).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import ConfigError, DivergenceError
from ..physics.fluid import Fluid
from ..robot import Robot, load_robot
from ..sim import Recording, SimConfig, simulate
from ..sim import lanes
from ..sim.rollout import in_chunks
from ..sim.controllers import ControllerBatch, matsuoka, schedule
from .network import MatsuokaNetwork, ModularNetwork, OriginalNetwork, compile_networks
from .params import ParameterSpace

__all__ = ["MODES", "NetworkTrajectory", "integrate", "cpg_controller", "precomputed_controller", "cpg_rollout", "CPGRollout",
           "Start", "soft_start"]

MODES = ("in-loop", "precomputed")
Network = MatsuokaNetwork | ModularNetwork | OriginalNetwork


@dataclass
class NetworkTrajectory:
    """A batch of networks integrated alone: t (T,), states z (B, T, 2n) = (x, x'), outputs."""

    t: np.ndarray
    z: np.ndarray
    voltage: np.ndarray  # (B, T, n_outputs): O y, before any actuator clip
    modules: int | None = None  # the modules of modular networks (their first 2m neurons)

    @property
    def n(self) -> int:
        return self.z.shape[-1] // 2

    @property
    def x(self) -> np.ndarray:
        return self.z[..., : self.n]

    @property
    def y(self) -> np.ndarray:
        """Neuron outputs y = max(0, x)."""
        return np.maximum(self.x, 0.0)

    def module_outputs(self) -> np.ndarray:
        """y_out,k = y_{1,k} − y_{2,k} (B, T, m) for modular networks (neuron order of eq. 2.5;
        the phase-bias interneurons come after the oscillators)."""
        m = self.modules if self.modules is not None else self.n // 2
        y = self.y
        return y[..., 0 : 2 * m : 2] - y[..., 1 : 2 * m : 2]


def integrate(networks: Network | list[Network], duration: float, dt: float = 1e-3, record_rate: float = 1000.0,
              dz: np.ndarray | None = None) -> NetworkTrajectory:
    """Integrate networks alone with fixed-step RK4 (``dt`` s), recording at ``record_rate`` Hz,
    from their initial states (moved by ``dz``, (B, 2n), if given)."""
    nets = [networks] if not isinstance(networks, list) else networks
    gen = compile_networks(nets)
    if len({(g.n, g.n_outputs) for g in gen}) != 1:
        raise ValueError("cpg: a batch of networks must share their size")
    cfg = SimConfig(duration=duration, dt=dt, record_rate=record_rate)  # same time checks as the simulator
    rows = np.stack([g.controller_row() for g in gen])
    z0 = np.stack([g.z0() for g in gen])
    if dz is not None:
        z0 = z0 + _offsets(dz, z0.shape)
    T = cfg.n_records + 1
    out_z = np.zeros((len(gen), T, z0.shape[1]))
    out_v = np.zeros((len(gen), T, gen[0].n_outputs))

    # the lane kernel where it is built (its numbers to the bit), else Numba
    run, align = (lanes.integrate_network, lanes.WIDTH) if lanes.available() else (matsuoka.integrate_network, 1)

    def chunk(s: slice) -> None:
        run(rows[s], z0[s], dt, cfg.n_records, cfg.steps_per_record, out_z[s], out_v[s])

    in_chunks(len(gen), None, chunk, align)  # each network alone: the same numbers whatever the split
    if not np.all(np.isfinite(out_z)):
        raise DivergenceError("cpg: the network diverged (non-finite state); check τ and the weights")
    modules = {n.modules for n in nets if isinstance(n, ModularNetwork)}
    return NetworkTrajectory(t=np.arange(T) / record_rate, z=out_z, voltage=out_v,
                             modules=modules.pop() if len(modules) == 1 else None)


def cpg_controller(networks: list[Network], n_joints: int, ramp_s: float = 0.0) -> ControllerBatch:
    """In-loop controller: one network per rollout, its outputs driving the joints; ``ramp_s``
    (s): the soft start, the output ramped in smoothly over that long (:mod:`mubot.sim.controllers.matsuoka`)."""
    gen = compile_networks(networks)
    for g in gen:
        if g.n_outputs != n_joints:
            raise ConfigError(f"cpg: the network has {g.n_outputs} outputs; the robot has {n_joints} joints")
    rows = np.stack([g.controller_row() for g in gen])
    rows = matsuoka.with_ramp(rows, ramp_s)
    z0 = np.stack([g.z0() for g in gen])
    return ControllerBatch(matsuoka.KIND, rows, z0, None, n_joints)


def soft_start(t: np.ndarray, ramp_s: float) -> np.ndarray:
    """The soft start's factor r(t) at times ``t`` (s): 6s⁵ − 15s⁴ + 10s³, s = t/ramp_s, then 1
    (the in-loop controller's ramp, :mod:`mubot.sim.controllers.matsuoka`); 1 if ramp_s = 0."""
    if ramp_s <= 0:
        return np.ones_like(np.asarray(t, dtype=float))
    s = np.clip(np.asarray(t, dtype=float) / ramp_s, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def precomputed_controller(networks: list[Network], n_joints: int, duration: float, control_rate: float = 20.0,
                           dt: float = 1e-3, ramp_s: float = 0.0, dz: np.ndarray | None = None) -> ControllerBatch:
    """Thesis mode: integrate the networks alone (their initial states moved by ``dz`` (B, 2n) if
    given), sample their outputs at ``control_rate`` Hz, each sample scaled by the soft start's
    factor at its time."""
    traj = integrate(networks, duration, dt=dt, record_rate=control_rate, dz=dz)
    if traj.voltage.shape[-1] != n_joints:
        raise ConfigError(f"cpg: the network has {traj.voltage.shape[-1]} outputs; the robot has {n_joints} joints")
    v = traj.voltage[:, :-1]
    if ramp_s > 0:
        v = v * soft_start(traj.t[:-1], ramp_s)[None, :, None]
    return schedule(v, control_rate)


@dataclass
class CPGRollout:
    """The simulator's recording plus the network's states and outputs on the same clock."""

    recording: Recording
    cpg_t: np.ndarray
    cpg_z: np.ndarray  # (B, T, 2n)
    cpg_voltage: np.ndarray  # (B, T, n_joints), before the ±limit clip
    mode: str


def _offsets(dz: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    dz = np.asarray(dz, dtype=float)
    if dz.shape != shape or not np.all(np.isfinite(dz)):
        raise ConfigError(f"start: the CPG state offsets must be finite, of shape {shape} (rollouts × states), got {dz.shape}")
    return dz


@dataclass(frozen=True)
class Start:
    """How a batch of rollouts starts: the soft start ``ramp_s`` (s; 0: switched on at once),
    and, where given, an offset ``dz`` (B, 2n) added to each network's initial state (x, x') and
    each body's pose ``pose`` (B, N + 2: reduced coordinates x, y, θ_1, φ_1…φ_{N−1}, rad, at rest)
    instead of a straight body at rest."""

    ramp_s: float = 0.0
    dz: np.ndarray | None = None
    pose: np.ndarray | None = None


def cpg_rollout(robot: Robot | str, space: ParameterSpace, vectors: np.ndarray, config: SimConfig | None = None,
                mode: str = "in-loop", control_rate: float = 20.0, fluid: Fluid | None = None,
                record: str = "full", start: Start = Start(),
                variants: list[tuple[Robot, Fluid | None]] | None = None) -> CPGRollout:
    """Simulate ``robot`` under the networks of a batch of parameter vectors (B, space.dim),
    started as ``start`` says; ``variants``: one (robot, fluid) per rollout, bodies of ``robot``'s
    segment count (:func:`mubot.sim.simulate`)."""
    robot = load_robot(robot)
    config = config or SimConfig()
    if mode not in MODES:
        raise ConfigError(f"cpg.mode: expected one of {', '.join(MODES)}; got {mode!r}")
    nets = [space.network(x) for x in space.check(vectors)]
    initial = None if start.pose is None else (start.pose, None)
    if mode == "in-loop":
        ctrl = cpg_controller(nets, robot.n_joints, start.ramp_s)
        if start.dz is not None:
            ctrl = replace(ctrl, z0=ctrl.z0 + _offsets(start.dz, ctrl.z0.shape))
        rec = simulate(robot, ctrl, config, fluid=fluid, record=record, initial=initial, variants=variants)
        if rec.z is None:
            empty = np.zeros((rec.batch, 0, 0))
            return CPGRollout(rec, rec.t, empty, empty, mode)
        return CPGRollout(rec, rec.t, rec.z, rec.command, mode)
    dt = min(config.dt, 1e-3)
    ctrl = precomputed_controller(nets, robot.n_joints, config.duration, control_rate=control_rate, dt=dt,
                                  ramp_s=start.ramp_s, dz=start.dz)
    rec = simulate(robot, ctrl, config, fluid=fluid, record=record, initial=initial, variants=variants)
    if rec.z is None:  # a minimal record keeps no controller states (as in the loop): no second solve
        empty = np.zeros((rec.batch, 0, 0))
        return CPGRollout(rec, rec.t, empty, empty, mode)
    traj = integrate(nets, config.duration, dt=dt, record_rate=config.record_rate, dz=start.dz)
    return CPGRollout(rec, traj.t, traj.z, traj.voltage * soft_start(traj.t, start.ramp_s)[None, :, None], mode)
