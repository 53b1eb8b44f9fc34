"""CMA-ES through pycma (Hansen's reference implementation, PyPI ``cma``), with optional IPOP or
BIPOP restarts, behind the optimiser seam.

The search runs in the box normalised to [0, 1] per parameter (pycma's ``BoundTransform`` keeps
every candidate inside it), from the initial mean with step size ``sigma0`` in those units.
pycma draws its samples from the ``randn`` it is given: here a NumPy ``Generator`` of our own,
pickled with the strategy into the checkpoint, and pycma's few uses of the global NumPy stream
run on a saved state of ours — so a resumed run continues bit for bit.

Restarts (``restarts``): ``ipop`` (Auger & Hansen 2005) starts a new run from a uniform random
mean with the population doubled each time a run stops (pycma's termination criteria); ``bipop``
(Hansen 2009) alternates those large-population runs with small-population local runs of a
smaller step, giving each regime the same budget. ``mean`` is the distribution mean of the run
that produced the best rollout so far (the current run's, unless a stopped run did better).
"""

from __future__ import annotations

import base64
import math
import pickle
import warnings
from dataclasses import dataclass
from typing import Any

import cma
import numpy as np

from ..errors import ConfigError, check_choice, check_int, check_number
from .base import config_from_table, config_table

__all__ = ["CMAESConfig", "CMAES", "cmaes_config_from_dict"]

RESTARTS = ("none", "ipop", "bipop")


@dataclass(frozen=True)
class CMAESConfig:
    popsize: int = 15
    sigma0: float = 0.25  # initial step size, in units of each parameter's bound range
    restarts: str = "none"
    max_restarts: int = 9
    popsize_factor: float = 2.0  # IPOP: population growth per restart
    tolfun: float = 1e-11  # pycma's stop on a flat objective (its default)

    def __post_init__(self) -> None:
        object.__setattr__(self, "popsize", check_int(self.popsize, "optimizer.rollouts", minimum=2))  # 5.0 -> 5
        check_number(self.sigma0, "optimizer.sigma0", minimum=0.0, strict_min=True, maximum=1.0)
        check_choice(self.restarts, "optimizer.restarts", RESTARTS)
        object.__setattr__(self, "max_restarts", check_int(self.max_restarts, "optimizer.max_restarts", minimum=0))  # 5.0 -> 5
        check_number(self.popsize_factor, "optimizer.popsize_factor", minimum=1.0)
        check_number(self.tolfun, "optimizer.tolfun", minimum=0.0)

    def to_dict(self) -> dict[str, Any]:
        return config_table(self)


def cmaes_config_from_dict(data: dict[str, Any]) -> CMAESConfig:
    """A :class:`CMAESConfig` from an ``[optimizer]`` table (without ``name``)."""
    return config_from_table(CMAESConfig, data)


class _Randn:
    """pycma's ``randn(*shape)`` drawn from our own Generator (picklable with the strategy)."""

    def __init__(self, gen: np.random.Generator):
        self.gen = gen

    def __call__(self, *shape: int) -> np.ndarray:
        return self.gen.standard_normal(shape)


@dataclass
class CMAESState:
    es: Any  # cma.CMAEvolutionStrategy of the current run
    rng: np.random.Generator  # restarts' draws (and, through _Randn, the samples)
    legacy: dict  # the global NumPy stream pycma may touch, as ours
    run: int = 0
    popsize: int = 0
    evaluations: int = 0
    regime: str = "large"  # BIPOP: the current run's regime, and the rollouts each has spent
    budget_large: int = 0
    budget_small: int = 0
    large_runs: int = 0
    best_reward: float = -math.inf
    best_mean: np.ndarray | None = None  # mean of the run that produced the best rollout (normalised)
    pending: Any = None  # the candidates of the last ask


class CMAES:
    """CMA-ES over a box [lower, upper] (finite), maximising the reward."""

    def __init__(self, config: CMAESConfig, mu0: np.ndarray, sigma0: np.ndarray, lower: np.ndarray, upper: np.ndarray):
        self.config = config
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        mu0 = np.asarray(mu0, dtype=float)
        if not (np.all(np.isfinite(self.lower)) and np.all(np.isfinite(self.upper))):
            raise ConfigError("optimizer: CMA-ES needs finite bounds on every parameter")
        if np.any(self.lower >= self.upper):
            raise ConfigError("optimizer: bounds must have lower < upper")
        if mu0.shape != self.lower.shape or np.any(mu0 < self.lower) or np.any(mu0 > self.upper):
            raise ConfigError("optimizer: initial mean outside the bounds")
        self.scale = self.upper - self.lower
        self._x0 = (mu0 - self.lower) / self.scale

    @property
    def popsize(self) -> int:
        return self.config.popsize

    def _new_es(self, x0: np.ndarray, sigma: float, popsize: int, rng: np.random.Generator):
        opts = {"popsize": popsize, "bounds": [0.0, 1.0], "randn": _Randn(rng), "verbose": -9, "tolfun": self.config.tolfun,
                "seed": np.nan}  # seeding happens through randn; nan silences pycma's "seed unused"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return cma.CMAEvolutionStrategy(list(np.clip(x0, 0.0, 1.0)), sigma, opts)

    def init(self, seed: int) -> CMAESState:
        rng = np.random.Generator(np.random.PCG64(seed))
        legacy = np.random.RandomState(seed).get_state(legacy=False)
        return CMAESState(self._new_es(self._x0, self.config.sigma0, self.popsize, rng), rng, legacy, popsize=self.popsize)

    def _with_our_stream(self, state: CMAESState, fn):
        saved = np.random.get_state(legacy=False)
        np.random.set_state(state.legacy)
        try:
            return fn()
        finally:
            state.legacy = np.random.get_state(legacy=False)
            np.random.set_state(saved)

    def ask(self, state: CMAESState) -> tuple[CMAESState, np.ndarray]:
        X = self._with_our_stream(state, state.es.ask)
        state.pending = X
        return state, self.lower + np.asarray(X) * self.scale

    def tell(self, state: CMAESState, rewards: np.ndarray) -> tuple[CMAESState, dict[str, float]]:
        r = np.asarray(rewards, dtype=float)
        if state.pending is None:
            raise RuntimeError("optimizer: tell() without a pending ask()")
        if r.shape != (len(state.pending),) or not np.all(np.isfinite(r)):
            raise ValueError(f"optimizer: expected {len(state.pending)} finite rewards, got {np.shape(rewards)}")
        if r.max() > state.best_reward:
            state.best_reward = float(r.max())
            state.best_mean = None  # the current run holds the best rollout
        self._with_our_stream(state, lambda: state.es.tell(state.pending, list(-r)))  # pycma minimises
        state.pending = None
        state.evaluations += r.size
        if state.regime == "large":
            state.budget_large += r.size
        else:
            state.budget_small += r.size
        info = {"sigma": float(state.es.sigma), "run": float(state.run), "popsize": float(state.popsize)}
        stop = state.es.stop()
        if self.config.restarts != "none" and stop and state.run < self.config.max_restarts:
            self._restart(state)
        return state, info

    def _restart(self, state: CMAESState) -> None:
        if state.best_mean is None:  # the run that stops is the incumbent: keep its mean
            state.best_mean = self._phenotype_mean(state.es)
        state.run += 1
        c = self.config
        sigma = c.sigma0
        if c.restarts == "ipop" or state.budget_large <= state.budget_small:
            state.regime = "large"
            state.large_runs += 1
            popsize = int(round(self.popsize * c.popsize_factor ** state.large_runs))
        else:  # BIPOP's local regime: a smaller population and step, budget-balanced
            state.regime = "small"
            u = state.rng.random()
            large = self.popsize * c.popsize_factor ** state.large_runs
            popsize = max(2, int(self.popsize * (large / self.popsize) ** (u * u)))
            sigma = c.sigma0 * 10.0 ** (-2.0 * state.rng.random())
        x0 = state.rng.random(self._x0.size)
        state.popsize = popsize
        state.es = self._new_es(x0, sigma, popsize, state.rng)

    @staticmethod
    def _phenotype_mean(es) -> np.ndarray:
        """The distribution mean mapped into the box (pycma's ``result.xfavorite``): the mean
        itself lives in pycma's unbounded genotype space."""
        return np.asarray(es.to_phenotype(es.mean[:], into_bounds=es.boundary_handler.repair), dtype=float)

    def _mean_x(self, state: CMAESState) -> np.ndarray:
        return state.best_mean if state.best_mean is not None else self._phenotype_mean(state.es)

    def mean(self, state: CMAESState) -> np.ndarray:
        """The distribution mean (of the incumbent run), parameter units."""
        return self.lower + np.clip(self._mean_x(state), 0.0, 1.0) * self.scale

    def std(self, state: CMAESState) -> np.ndarray:
        """σ times the square roots of the covariance's diagonal, parameter units."""
        return state.es.sigma * np.sqrt(np.asarray(state.es.sm.variances, dtype=float)) * self.scale

    def state_to_dict(self, state: CMAESState) -> dict[str, Any]:
        blob = pickle.dumps((state.es, state.rng), protocol=4)
        return {"pycma": base64.b64encode(blob).decode("ascii"), "legacy": _plain_state(state.legacy), "run": state.run,
                "popsize": state.popsize, "evaluations": state.evaluations, "regime": state.regime, "budget_large": state.budget_large,
                "budget_small": state.budget_small, "large_runs": state.large_runs,
                "best_reward": state.best_reward if math.isfinite(state.best_reward) else None,
                "best_mean": None if state.best_mean is None else state.best_mean.tolist()}

    def state_from_dict(self, data: dict[str, Any]) -> CMAESState:
        try:
            es, rng = pickle.loads(base64.b64decode(data["pycma"]))
        except (pickle.UnpicklingError, ValueError, EOFError, TypeError, AttributeError) as exc:
            raise ValueError(f"pycma state unreadable ({exc.__class__.__name__})") from None
        legacy = dict(data["legacy"])
        legacy["state"] = dict(legacy["state"])
        legacy["state"]["key"] = np.asarray(legacy["state"]["key"], dtype=np.uint32)
        best = data["best_reward"]
        return CMAESState(es, rng, legacy, int(data["run"]), int(data["popsize"]), int(data["evaluations"]),
                          str(data["regime"]), int(data["budget_large"]), int(data["budget_small"]), int(data["large_runs"]),
                          -math.inf if best is None else float(best),
                          None if data["best_mean"] is None else np.asarray(data["best_mean"], dtype=float))


def _plain_state(legacy: dict) -> dict:
    out = dict(legacy)
    out["state"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in legacy["state"].items()}
    return out
