"""Controllers: what drives the joints, as the compiled time loop consumes them.

A :class:`ControllerBatch` is a controller kind with one packed parameter row and one initial
state per rollout. The kinds, one module each, are the entries of :data:`KINDS`:

``schedule`` (:func:`schedule`)  voltage commands at a control rate, zero-order hold;
``sine`` (:func:`sine`)          a travelling sine wave of voltages;
``matsuoka``                     a Matsuoka CPG integrated with the body, joint-angle feedback
                                 (rows built by :func:`mubot.cpg.cpg_controller`).

Adding a controller kind (``docs/extending.md`` has the same steps)
--------------------------------------------------------------------
1. Write ``sim/controllers/<kind>.py`` with ``KIND`` (the next free integer), ``pack(...)`` (its
   rows from its parameters: the kind's layout is parsed and written only in its module), a
   compiled ``command(...)`` that writes the joint commands (V, before the actuator clip), a
   Python constructor that validates its arguments and returns a :class:`ControllerBatch`, and,
   if the kind has a state integrated with the body, compiled ``derivative(row, z, phi, zd)``; if
   its right-hand side has kinks or its command jumps in time, compiled
   ``first_event(row, z, z1, K, t, h, s_min)`` and ``max_events(row)`` (the step is cut there).
2. Add its branch to each function of ``dispatch.py`` that it implements.
3. Add its entry to ``KINDS`` below: a kind built from numbers names them and its constructor,
   and ``mubot simulate --controller <kind>:V1,V2,…`` then runs it.
4. Test it against an independent integration or a closed form, through ``mubot.sim.simulate``
   (``tests/test_controllers.py`` runs every entry of ``KINDS`` through the dispatch).
Nothing else in the time loop or the CLI changes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType

from . import matsuoka
from . import schedule as _schedule_module
from . import sine as _sine_module
from .base import ControllerBatch
from .schedule import KIND as SCHEDULE
from .schedule import schedule
from .sine import KIND as SINE
from .sine import sine


@dataclass(frozen=True)
class Kind:
    """A controller kind: its ``module`` (``KIND``, ``pack``, the compiled functions) and, for a
    kind built from numbers, their names with units (``numbers``), its constructor taking them in
    that order (``build``) and an example of them (for the CLI's help and the contract test)."""

    module: ModuleType
    numbers: tuple[str, ...] = ()
    build: Callable[..., ControllerBatch] | None = None
    example: tuple[float, ...] = ()

    @property
    def code(self) -> int:
        """The kind's integer in the compiled loop (its module's ``KIND``)."""
        return int(self.module.KIND)


#: every controller kind by name: the dispatch's branches, ``mubot simulate --controller`` and
#: tests/test_controllers.py read this table
KINDS: dict[str, Kind] = {
    "schedule": Kind(_schedule_module),
    "sine": Kind(_sine_module, ("amplitude_v", "frequency_hz", "phase_lag_rad"), sine, (10.0, 3.0, 0.8)),
    "matsuoka": Kind(matsuoka),
}

__all__ = ["ControllerBatch", "KINDS", "Kind", "SCHEDULE", "SINE", "matsuoka", "schedule", "sine"]
