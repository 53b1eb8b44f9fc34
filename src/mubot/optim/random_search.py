"""Uniform random search in the bounds: the floor every optimiser must beat.

``mean`` is the best parameter vector seen (random search has no distribution to report)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError, check_int
from .base import checked_batch, config_from_table

__all__ = ["RandomConfig", "RandomSearch", "random_config_from_dict"]


@dataclass(frozen=True)
class RandomConfig:
    popsize: int = 15

    def __post_init__(self) -> None:
        object.__setattr__(self, "popsize", check_int(self.popsize, "optimizer.rollouts", minimum=1))  # 5.0 -> 5

    def to_dict(self) -> dict[str, Any]:
        return {"rollouts": self.popsize}


def random_config_from_dict(data: dict[str, Any]) -> RandomConfig:
    """A :class:`RandomConfig` from an ``[optimizer]`` table (without ``name``)."""
    return config_from_table(RandomConfig, data)


@dataclass(frozen=True)
class RandomState:
    best_reward: float = -math.inf
    best: np.ndarray | None = None


class RandomSearch:
    """Uniform samples in [lower, upper]; keeps the best."""

    def __init__(self, config: RandomConfig, mu0: np.ndarray, sigma0: np.ndarray, lower: np.ndarray, upper: np.ndarray):
        self.config = config
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        if not (np.all(np.isfinite(self.lower)) and np.all(np.isfinite(self.upper))) or np.any(self.lower >= self.upper):
            raise ConfigError("optimizer: random search needs finite bounds with lower < upper")
        self._mu0 = np.asarray(mu0, dtype=float)

    @property
    def popsize(self) -> int:
        return self.config.popsize

    def init(self, key: np.random.Generator | None = None) -> RandomState:
        return RandomState()

    def ask(self, state: RandomState, key: np.random.Generator) -> tuple[np.ndarray, RandomState]:
        return self.lower + key.random((self.popsize, self.lower.size)) * (self.upper - self.lower), state

    def tell(self, state: RandomState, x: np.ndarray, f: np.ndarray) -> RandomState:
        x, r = checked_batch(x, f, self.lower.size)
        i = int(np.argmax(r))
        if r[i] > state.best_reward:
            return RandomState(float(r[i]), x[i].copy())
        return state

    def mean(self, state: RandomState) -> np.ndarray:
        """The best parameters seen (the initial mean before any)."""
        return self._mu0.copy() if state.best is None else state.best.copy()

    def std(self, state: RandomState) -> np.ndarray:
        """The sampling distribution's standard deviation, (upper − lower)/√12."""
        return (self.upper - self.lower) / math.sqrt(12.0)

    def state_to_dict(self, state: RandomState) -> dict[str, Any]:
        return {"best_reward": state.best_reward if state.best is not None else None,
                "best": None if state.best is None else state.best.tolist()}

    def state_from_dict(self, data: dict[str, Any]) -> RandomState:
        best = data["best"]  # (the previous release's "rng" is now the caller's key)
        if best is None:
            return RandomState()
        best = np.asarray(best, dtype=float)
        if best.shape != self.lower.shape or not np.all(np.isfinite(best)):
            raise ValueError(f"best: expected {self.lower.size} finite values")
        return RandomState(float(data["best_reward"]), best)
