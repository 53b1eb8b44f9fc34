"""Batched rollouts: one call simulates B independent rollouts of a robot under a controller.

    rec = simulate("mubot-5", sine(10.0, 3.0, 0.8), SimConfig(duration=11.0))
    rec.head_xy  # (B, T, 2) m

Arrays have the batch axis first, then time. ``simulate`` builds an initial :class:`State` and
runs the compiled time loop over it, recording every ``1/record_rate`` s; :func:`advance` runs the
same loop on a :class:`State` in place, without a recording (the Gymnasium environments call it
once per control step). The default step and integrator (RK4, 2 ms) come from the convergence
study in docs/results.md (``benchmarks/convergence.py``).
"""

from __future__ import annotations

import atexit
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..errors import ConfigError
from ..physics.fluid import Fluid
from ..physics.model import model_for
from ..robot import Robot, load_robot
from . import lanes
from .config import DEFAULT_DT, SimConfig, whole_multiple
from .controllers import SCHEDULE, ControllerBatch
from .recording import Recording
from .state import Records, State

__all__ = ["simulate", "advance", "steps_per_command", "in_chunks"]

RECORD_MODES = ("full", "minimal")


class _Threads:
    """The thread pool batches are split over: one, created on first use, resized on demand,
    shut down at exit (its threads run compiled code that releases the GIL)."""

    def __init__(self) -> None:
        self._pool: ThreadPoolExecutor | None = None
        self._size = 0
        atexit.register(self.close)

    def get(self, size: int) -> ThreadPoolExecutor:
        if self._pool is None or self._size != size:
            self.close()
            self._pool = ThreadPoolExecutor(max_workers=size, thread_name_prefix="mubot-sim")
            self._size = size
        return self._pool

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


_THREADS = _Threads()


def _n_threads(threads: int | None, batch: int) -> int:
    n = threads if threads is not None else (os.cpu_count() or 1)
    return max(1, min(n, batch))


def in_chunks(batch: int, threads: int | None, work: Callable[[slice], None], align: int = 1) -> None:
    """Call ``work`` on contiguous slices covering range(batch), over the thread pool (``threads``;
    None: one per CPU), each starting at a multiple of ``align`` (the lane kernel's groups). For
    compiled code that releases the GIL and treats each item alone, so the result does not depend
    on the split."""
    groups = -(-batch // align)
    nt = _n_threads(threads, groups)
    # more chunks than threads: items differ in cost (impacts), the pool balances the load
    n_chunks = 1 if nt == 1 else min(groups, 4 * nt)
    bounds = np.minimum(np.linspace(0, groups, n_chunks + 1).round().astype(int) * align, batch)
    if nt == 1:
        work(slice(0, batch))
        return
    pool = _THREADS.get(nt)
    for f in [pool.submit(work, slice(bounds[i], bounds[i + 1])) for i in range(n_chunks)]:
        f.result()


def steps_per_command(controller: ControllerBatch, dt: float) -> int:
    """Physics steps per command of a sampled controller (1 for continuous ones)."""
    if controller.kind != SCHEDULE:
        return 1
    k = whole_multiple(1.0 / controller.control_rate_hz, dt)  # type: ignore[operator]
    if k is None:
        raise ConfigError(
            f"control_rate_hz: the control period 1/{controller.control_rate_hz:g} s must be a whole number of "
            f"steps of dt = {dt:g} s"
        )
    return k


def _check(robot: Robot, controller: ControllerBatch, state: State) -> None:
    if not isinstance(controller, ControllerBatch):
        raise TypeError(f"controller: expected a ControllerBatch, got {type(controller).__name__}")
    nj = robot.n_joints
    if controller.batch < 1:
        raise ConfigError("controller: empty batch")
    if controller.n_joints is not None and controller.n_joints != nj:
        if controller.kind == SCHEDULE:
            raise ConfigError(f"voltages: {robot.name} has {nj} joints; the commands have {controller.n_joints} columns")
        raise ConfigError(f"controller: {robot.name} has {nj} joints; the controller drives {controller.n_joints}")
    if controller.batch != state.batch or controller.z0.shape[1] != state.z.shape[1]:
        raise ValueError(f"state: {state.batch} rollouts of {state.z.shape[1]} controller states for a controller "
                         f"batch of {controller.batch} × {controller.z0.shape[1]}")
    if not np.all(np.isfinite(controller.rows)):
        raise ConfigError("controller: non-finite parameter")


def _tables(robot: Robot, fluid: Fluid, batch: int, variants: list[tuple[Robot, Fluid]] | None) -> np.ndarray:
    """(B, rows, N) packed model tables: the same for every rollout, or one per variant."""
    if variants is None:
        return np.repeat(model_for(robot, fluid)[1][None], batch, axis=0)  # a copy: writeable, C-contiguous
    if len(variants) != batch:
        raise ValueError(f"variants: {len(variants)} (robot, fluid) pairs for a batch of {batch}")
    tables = []
    for r, f in variants:
        if r.n_segments != robot.n_segments:
            raise ConfigError(f"variants: every robot needs {robot.n_segments} segments; {r.name} has {r.n_segments}")
        tables.append(model_for(r, Fluid() if f is None else f)[1])
    return np.ascontiguousarray(np.stack(tables))


def _run(robot: Robot, fluid: Fluid, controller: ControllerBatch, state: State, records: Records, n_records: int,
         steps_per_record: int, dt: float, threads: int | None, variants: list[tuple[Robot, Fluid]] | None = None) -> None:
    """The compiled loop over the batch, split in contiguous chunks over threads."""
    P = _tables(robot, fluid, controller.batch, variants)
    rows = np.ascontiguousarray(controller.rows, dtype=np.float64)
    spc = steps_per_command(controller, dt)
    # the lane kernel where it serves the batch (bit-identical numbers), else the Numba one
    if lanes.serves(controller.kind, P, state.z.shape[1]):
        run, align = lanes.rollout_batch, lanes.WIDTH
    else:
        from . import kernel  # only here: its import loads compiled code a lane-served run never needs

        run, align = kernel.rollout_batch, 1

    def chunk(s: slice) -> None:
        run(P[s], controller.kind, rows[s], spc, dt, n_records, steps_per_record, State(*(a[s] for a in state)),
            Records(*(a[s] for a in records)))

    in_chunks(rows.shape[0], threads, chunk, align)


def _pieces(n: int, k: int) -> list[tuple[int, int]]:
    """About ``k`` consecutive record ranges covering 0..n."""
    edges = np.unique(np.linspace(0, n, min(k, n) + 1).round().astype(int))
    return list(zip(edges[:-1], edges[1:]))


def advance(robot: Robot | str, controller: ControllerBatch, state: State, n_steps: int, dt: float = DEFAULT_DT,
            fluid: Fluid | None = None, threads: int | None = None) -> State:
    """Integrate every rollout of ``state`` for ``n_steps`` physics steps of ``dt`` s under
    ``controller``, in place; rollouts already diverged stay frozen. Returns ``state``."""
    robot = load_robot(robot)
    fluid = Fluid() if fluid is None else fluid
    _check(robot, controller, state)
    idx = np.nonzero(~state.diverged)[0]
    if idx.size == 0 or n_steps == 0:
        return state
    live = state if idx.size == state.batch else state.take(idx)
    ctrl = controller if idx.size == state.batch else controller.take(idx)
    records = Records.allocate(idx.size, 2, robot.n_segments, state.z.shape[1], full=False)
    _run(robot, fluid, ctrl, live, records, 1, n_steps, dt, threads)
    if live is not state:
        state.assign(idx, live)
    return state


def simulate(
    robot: Robot | str,
    controller: ControllerBatch,
    config: SimConfig | None = None,
    fluid: Fluid | None = None,
    initial: tuple[np.ndarray, np.ndarray] | None = None,
    record: str = "full",
    variants: list[tuple[Robot, Fluid | None]] | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> Recording:
    """Simulate ``controller.batch`` rollouts of ``robot`` from rest (or ``initial``: reduced
    coordinates (x, y, θ_1, φ_1…φ_{N−1}) and their rates).

    ``record='minimal'`` keeps only the pose and the actuator energies (for training).
    ``variants``: one (robot, fluid) per rollout, bodies of ``robot``'s segment count whose
    physics differ (calibration, randomised physics); the recording's model is ``robot``'s.
    ``progress(t, duration)`` (s), if given, is called about a hundred times along the way (the
    run is then integrated in pieces, with the same numbers)."""
    robot = load_robot(robot)
    config = config or SimConfig()
    fluid = Fluid() if fluid is None else fluid
    if record not in RECORD_MODES:
        raise ValueError(f"record: expected one of {', '.join(RECORD_MODES)}; got {record!r}")
    if not isinstance(controller, ControllerBatch):
        raise TypeError(f"controller: expected a ControllerBatch, got {type(controller).__name__}")
    state = State.initial(robot, controller.z0, *(initial if initial is not None else (None, None)))
    _check(robot, controller, state)
    T = config.n_records + 1  # type: ignore[operator]
    rec = Records.allocate(controller.batch, T, robot.n_segments, state.z.shape[1], full=record == "full")
    n, spr = config.n_records, config.steps_per_record
    pieces = [(0, n)] if progress is None else _pieces(n, 100)
    for r0, r1 in pieces:
        # a contiguous piece, copied in after: views would compile the loop a second time
        piece = rec if r1 - r0 == n else Records.allocate(controller.batch, r1 - r0 + 1, robot.n_segments, state.z.shape[1], rec.full)
        _run(robot, fluid, controller, state, piece, r1 - r0, spr, config.dt, config.threads, variants)  # type: ignore[arg-type]
        if piece is not rec:
            for whole, part in zip(rec, piece):
                whole[:, r0:r1 + 1] = part
        if progress is not None:
            progress(r1 / config.record_rate, config.duration)
    full = rec.full
    return Recording(
        robot=robot,
        config=config,
        t=np.arange(T) / config.record_rate,
        q=rec.q,
        qd=rec.qd if full else None,
        z=rec.z if full else None,
        command=rec.command if full else None,
        voltage=rec.voltage if full else None,
        current=rec.current if full else None,
        torque=rec.torque if full else None,
        energy=rec.energy,
        max_abs_joint_angle=state.max_abs_joint_angle,
        diverged=state.diverged,
        t_diverged=state.t_diverged,
        model=model_for(robot, fluid)[0],
        masses=None if variants is None else np.array([float(np.sum(model_for(r, Fluid() if f is None else f)[0].body_mass))
                                                       for r, f in variants]),
        lengths=None if variants is None else np.array([r.length for r, _ in variants]),
    )
