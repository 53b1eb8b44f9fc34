"""The optimiser seam: what the training loop needs from an optimiser, and the registry that
maps ``[optimizer] name`` to one.

An optimiser maximises a reward over a box [lower, upper] with ask/tell over whole batches and
an explicit state (so a checkpoint is its state as JSON and a resumed run continues bit for bit):

    opt = build_optimizer({"name": "pgpe", "rollouts": 15}, mean0, sigma0, lower, upper)
    state = opt.init(seed)
    state, X = opt.ask(state)          # (popsize, d), inside the bounds
    state, info = opt.tell(state, r)   # r (popsize,) rewards of X
    opt.mean(state), opt.std(state)    # the search distribution, parameter units

Adding an optimiser: a module with its config dataclass (``popsize`` among its fields, read
from the key ``rollouts``), a ``from_table`` parser (:func:`config_from_table` is one) and a
class implementing :class:`Optimizer`; one entry in :data:`OPTIMIZERS` (``registry.py``); tests
on functions with known optima.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any, Protocol, TypeVar, runtime_checkable

import numpy as np

from ..errors import check_keys

__all__ = ["Optimizer", "config_from_table", "config_table"]

C = TypeVar("C")


def config_from_table(cls: type[C], data: dict[str, Any]) -> C:
    """The config dataclass ``cls`` from an ``[optimizer]`` table: its fields by name, ``popsize``
    read from ``rollouts``; ``name`` (the registry's key) is allowed and dropped; any other key
    is a one-line error listing the allowed ones."""
    data = dict(data)
    allowed = [f.name for f in fields(cls) if f.name != "popsize"] + ["rollouts"]
    check_keys(data, "optimizer", allowed + ["name"])
    data.pop("name", None)
    if "rollouts" in data:
        data["popsize"] = data.pop("rollouts")
    return cls(**data)


def config_table(config: Any) -> dict[str, Any]:
    """The ``[optimizer]`` table of a config dataclass (without ``name``): ``popsize`` as ``rollouts``."""
    d = {f.name: getattr(config, f.name) for f in fields(config)}
    d["rollouts"] = d.pop("popsize")
    return d


@runtime_checkable
class Optimizer(Protocol):
    """A batch ask/tell maximiser with an explicit, JSON-serialisable state."""

    @property
    def popsize(self) -> int:
        """Parameter vectors per ``ask``."""
        ...

    def init(self, seed: int) -> Any:
        """The initial state, its random stream seeded by ``seed``."""
        ...

    def ask(self, state: Any) -> tuple[Any, np.ndarray]:
        """(state with the batch pending, the batch (popsize, d) in parameter units)."""
        ...

    def tell(self, state: Any, rewards: np.ndarray) -> tuple[Any, dict[str, float]]:
        """(updated state, diagnostics) from the rewards of the pending batch."""
        ...

    def mean(self, state: Any) -> np.ndarray:
        """The search distribution's mean (the learned parameters), parameter units."""
        ...

    def std(self, state: Any) -> np.ndarray:
        """Its per-parameter standard deviation, parameter units."""
        ...

    def state_to_dict(self, state: Any) -> dict[str, Any]:
        """The state as plain JSON values."""
        ...

    def state_from_dict(self, data: dict[str, Any]) -> Any:
        """The state back from :meth:`state_to_dict` (raises ValueError/KeyError/TypeError if corrupt)."""
        ...
