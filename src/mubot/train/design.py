"""The search space of a training run: the CPG's parameters (:class:`~mubot.cpg.params.ParameterSpace`)
and, with ``[search] body``, the body's (:class:`~mubot.robot.design.BodySpace`) after them.

    X = [CPG parameters | body parameters]   (B, d): one row per rollout

Without a body search the design is the CPG's space and every run's numbers are those of before.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..cpg.params import ParameterSpace
from ..robot import Robot
from ..robot.design import Body, BodySpace

__all__ = ["Design"]


@dataclass(frozen=True)
class Design:
    """The CPG's space and, where searched, the body's: the optimiser's vector is both."""

    cpg: ParameterSpace
    body: BodySpace | None = None

    @property
    def names(self) -> list[str]:
        return self.cpg.names + (self.body.names if self.body else [])

    @property
    def dim(self) -> int:
        return len(self.names)

    def _join(self, a: np.ndarray, b) -> np.ndarray:
        return a if self.body is None else np.concatenate([a, b()])

    def lower(self) -> np.ndarray:
        return self._join(self.cpg.lower(), lambda: self.body.lower())

    def upper(self) -> np.ndarray:
        return self._join(self.cpg.upper(), lambda: self.body.upper())

    def defaults(self) -> np.ndarray:
        return self._join(self.cpg.defaults(), lambda: self.body.defaults())

    def sigma(self, cpg_sigma: np.ndarray) -> np.ndarray:
        """The initial standard deviations: the CPG's (its [search] sigma), the body's quarter ranges."""
        return self._join(np.asarray(cpg_sigma, dtype=float), lambda: self.body.sigma())

    def as_dict(self, x: np.ndarray) -> dict[str, float]:
        """Every coordinate of one vector by name (categorical body values as their coordinate)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        return dict(zip(self.names, (float(v) for v in x)))

    def cpg_part(self, X: np.ndarray) -> np.ndarray:
        """The CPG's columns of vectors X (B, d) or (d,)."""
        X = np.asarray(X, dtype=float)
        return X[..., : self.cpg.dim]

    def bodies(self, X: np.ndarray) -> list[Body] | None:
        """The body of each row of X (None without a body search)."""
        if self.body is None:
            return None
        X = np.atleast_2d(np.asarray(X, dtype=float))
        return [self.body.body(x[self.cpg.dim:]) for x in X]

    def robot_of(self, x: np.ndarray, base: Robot) -> Robot | None:
        """The robot one vector swims in: ``base`` without a body search; None if its body is refused."""
        if self.body is None:
            return base
        return self.body.body(np.asarray(x, dtype=float).reshape(-1)[self.cpg.dim:]).robot

    def body_values(self, x: np.ndarray) -> dict[str, Any]:
        """The body's values of one vector (categorical ones as their choice); {} without a body search."""
        if self.body is None:
            return {}
        return self.body.decode(np.asarray(x, dtype=float).reshape(-1)[self.cpg.dim:])
