"""The optimiser seam: what the training loop needs from an optimiser, and the registry that
maps ``[optimizer] name`` to one.

An optimiser maximises a reward over a box [lower, upper] by ask/tell over whole batches, in the
style of evosax: the state is an immutable value (``ask`` and ``tell`` return a new one and never
change the one they are given), the random stream is the caller's ``key`` (a NumPy ``Generator``,
the counterpart of a JAX key: the only thing an optimiser draws from), and ``tell`` is given the
batch it scores, so no pending batch lives in the state::

    opt = build_optimizer("pgpe", config, mean0, sigma0, lower, upper)
    key = new_key(seed)
    state = opt.init(key)
    x, state = opt.ask(state, key)     # x (popsize, d), inside the bounds
    state = opt.tell(state, x, f)      # f (popsize,) rewards of x
    opt.mean(state), opt.std(state)    # the search distribution, parameter units

A checkpoint is ``opt.state_to_dict(state)`` and ``key_to_dict(key)``: plain JSON values (lists,
numbers, strings), never a pickle, so a resumed run continues bit for bit and reading a run
directory someone sent cannot execute code.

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

__all__ = ["Optimizer", "checked_batch", "config_from_table", "config_table", "new_key", "key_to_dict", "key_from_dict"]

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


def new_key(seed: int) -> np.random.Generator:
    """The random stream of a run seeded by ``seed`` (PCG64)."""
    return np.random.Generator(np.random.PCG64(seed))


def key_to_dict(key: np.random.Generator) -> dict[str, Any]:
    """The stream's position as plain JSON values."""
    return key.bit_generator.state


def key_from_dict(data: Any) -> np.random.Generator:
    """The stream back from :func:`key_to_dict` (ValueError/TypeError/KeyError if corrupt)."""
    key = np.random.Generator(np.random.PCG64())
    if not isinstance(data, dict) or data.get("bit_generator") != "PCG64":
        raise ValueError("key: expected a PCG64 bit-generator state")
    key.bit_generator.state = data
    return key


@runtime_checkable
class Optimizer(Protocol):
    """A batch ask/tell maximiser with an explicit, JSON-serialisable state."""

    @property
    def popsize(self) -> int:
        """Parameter vectors per ``ask``."""
        ...

    def init(self, key: np.random.Generator) -> Any:
        """The initial state (the few optimisers with a random initial design draw it from ``key``)."""
        ...

    def ask(self, state: Any, key: np.random.Generator) -> tuple[np.ndarray, Any]:
        """(the batch (popsize, d) in parameter units, inside the bounds; the state to tell it
        to). ``state`` is not changed; the samples are drawn from ``key``."""
        ...

    def tell(self, state: Any, x: np.ndarray, f: np.ndarray) -> Any:
        """The state updated by the rewards ``f`` (n,) of the batch ``x`` (n, d) that ``ask``
        returned with ``state``; ``state`` is not changed, and telling it again gives the same result."""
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


def checked_batch(x: np.ndarray, f: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """(x, f) as float arrays, checked: x (n, d) finite, f (n,) finite (ValueError otherwise)."""
    x, f = np.asarray(x, dtype=float), np.asarray(f, dtype=float)
    if x.ndim != 2 or x.shape[1] != d or not np.all(np.isfinite(x)):
        raise ValueError(f"optimizer: expected a batch of finite {d}-parameter vectors, got shape {x.shape}")
    if f.shape != (x.shape[0],) or not np.all(np.isfinite(f)):
        raise ValueError(f"optimizer: expected {x.shape[0]} finite rewards, got {np.size(f)} "
                         f"({int(np.sum(~np.isfinite(f)))} not finite)")
    return x, f
