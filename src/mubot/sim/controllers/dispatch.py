"""One compiled entry per controller operation, dispatching on the kind: what the time loop calls.

Branching on a small integer costs nothing next to a physics evaluation, and keeps one compiled
time loop for every kind (a loop specialised per kind would multiply the compile time). Numba
compiles these branches from the source, so each kind of ``KINDS`` (:mod:`mubot.sim.controllers`)
has its branch written here; ``tests/test_controllers.py`` runs every kind of ``KINDS`` through
these functions and fails, naming the kind, where its branch is missing.
"""

from __future__ import annotations

from ...numerics import jit
from . import matsuoka
from .schedule import KIND as SCHEDULE
from .schedule import command as schedule_command
from .sine import KIND as SINE
from .sine import command as sine_command

__all__ = ["command", "continuous_command", "derivative", "first_event", "max_events", "has_state", "fastest_rate"]


@jit(inline=True)
def command(kind, row, z, t, step, steps_per_cmd, nj, V):  # pragma: no cover - compiled
    """The joint commands (V, before the actuator's clip) at time ``t``, physics step ``step``."""
    if kind == SCHEDULE:
        schedule_command(row, step, steps_per_cmd, nj, V)
    elif kind == SINE:
        sine_command(row, t, nj, V)
    elif kind == matsuoka.KIND:
        matsuoka.command(row, z, V)
        matsuoka.ramp(row, t, V)


@jit(inline=True)
def has_state(kind):  # pragma: no cover - compiled
    """Whether the kind integrates a state of its own with the body."""
    return kind == matsuoka.KIND


@jit(inline=True)
def continuous_command(kind):  # pragma: no cover - compiled
    """Whether the kind's commands change inside a physics step (a sampled schedule's do not:
    its steps end on its control periods), so that their crossings of the actuator's clip are
    events the step is cut at."""
    return kind != SCHEDULE


@jit(inline=True)
def derivative(kind, row, z, phi, zd):  # pragma: no cover - compiled
    """ż of the controller state (``phi``: the joint angles, rad, for feedback)."""
    if kind == matsuoka.KIND:
        matsuoka.derivative(row, z, phi, zd)


@jit(inline=True)
def first_event(kind, row, z, z1, K, t, h, s_min):  # pragma: no cover - compiled
    """Earliest fraction of a tried step from time ``t`` (s) over ``h`` (s) (z → z1, stage
    derivatives K) at which the controller has an event the step must be cut at — a kink of its
    right-hand side, or a jump of its command in time; 2.0 if none."""
    if kind == matsuoka.KIND:
        return matsuoka.first_event(row, z, z1, K, t, h, s_min)
    return 2.0


@jit(inline=True)
def max_events(kind, row):  # pragma: no cover - compiled
    """Controller events one step may be cut at."""
    if kind == matsuoka.KIND:
        return matsuoka.max_events(row)
    return 0


@jit(inline=True)
def fastest_rate(kind, row):  # pragma: no cover - compiled
    """An upper bound (1/s) on the fastest rate of the controller's own dynamics (0 for a kind
    with no state): the time loop splits its step so that RK4 is accurate on it."""
    if kind == matsuoka.KIND:
        return matsuoka.fastest_rate(row)
    return 0.0
