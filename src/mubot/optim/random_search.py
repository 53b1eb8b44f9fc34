"""Uniform random search in the bounds: the floor every optimiser must beat.

``mean`` is the best parameter vector seen (random search has no distribution to report)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError, check_int
from .base import config_from_table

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


@dataclass
class RandomState:
    rng: np.random.Generator
    best_reward: float = -math.inf
    best: np.ndarray | None = None
    pending: np.ndarray | None = None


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

    def init(self, seed: int) -> RandomState:
        return RandomState(np.random.Generator(np.random.PCG64(seed)))

    def ask(self, state: RandomState) -> tuple[RandomState, np.ndarray]:
        X = self.lower + state.rng.random((self.popsize, self.lower.size)) * (self.upper - self.lower)
        state.pending = X
        return state, X.copy()

    def tell(self, state: RandomState, rewards: np.ndarray) -> tuple[RandomState, dict[str, float]]:
        r = np.asarray(rewards, dtype=float)
        if state.pending is None:
            raise RuntimeError("optimizer: tell() without a pending ask()")
        if r.shape != (state.pending.shape[0],) or not np.all(np.isfinite(r)):
            raise ValueError(f"optimizer: expected {state.pending.shape[0]} finite rewards, got {np.shape(rewards)}")
        i = int(np.argmax(r))
        if r[i] > state.best_reward:
            state.best_reward, state.best = float(r[i]), state.pending[i].copy()
        state.pending = None
        return state, {"best_reward": state.best_reward}

    def mean(self, state: RandomState) -> np.ndarray:
        """The best parameters seen (the initial mean before any)."""
        return self._mu0.copy() if state.best is None else state.best.copy()

    def std(self, state: RandomState) -> np.ndarray:
        """The sampling distribution's standard deviation, (upper − lower)/√12."""
        return (self.upper - self.lower) / math.sqrt(12.0)

    def state_to_dict(self, state: RandomState) -> dict[str, Any]:
        return {"rng": state.rng.bit_generator.state, "best_reward": state.best_reward if state.best is not None else None,
                "best": None if state.best is None else state.best.tolist()}

    def state_from_dict(self, data: dict[str, Any]) -> RandomState:
        rng = np.random.Generator(np.random.PCG64())
        rng.bit_generator.state = data["rng"]
        best = data["best"]
        return RandomState(rng, -math.inf if best is None else float(data["best_reward"]),
                           None if best is None else np.asarray(best, dtype=float))
