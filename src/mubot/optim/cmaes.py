"""CMA-ES (Hansen 2016, "The CMA Evolution Strategy: A Tutorial", with its negative weights, as
the ``cmaes`` library Optuna uses implements it) in NumPy, with optional IPOP or BIPOP restarts,
behind the optimiser seam. The whole state is arrays and numbers (:class:`CMAESState`), so a
checkpoint is plain JSON: no pickle, and reading one cannot execute code.

The search runs in the box normalised to [0, 1] per parameter, from the initial mean with step
size ``sigma0`` in those units. As in pycma (its default ``BoundTransform``), the distribution
lives in an unbounded space mapped onto the box by a periodic transformation, linear inside and
quadratic within ``MARGIN`` of each bound (:func:`into_box`; pycma's
``BoxConstraintsLinQuadTransformation``), so an optimum on a bound is a smooth optimum for the
search. As pycma keeps the unbounded points it sampled (its archive of the asked solutions),
the state ``ask`` returns holds them (``asked``), and ``tell`` uses the one behind each candidate
it is given; a candidate it did not ask (an injected one) is mapped back onto the invertible
branch [−MARGIN, 1 + MARGIN] (:func:`out_of_box`) and given at most the Mahalanobis length
√n + 2n/(n + 2) (Hansen 2011, "Injecting external solutions into CMA-ES"). The samples come from the caller's key, so a resumed run continues bit for bit.

A run stops on the ``cmaes`` library's criteria (pycma's defaults): the rewards of the last
10 + ⌈30 n/λ⌉ generations within ``tolfun`` of each other, σ and the evolution path below
``TOLX`` in every coordinate, σ times the largest axis above ``TOLXUP``, a step that no longer
moves the mean along a coordinate or a principal axis, or a covariance condition number above
``TOLCOND``.

Restarts (``restarts``): ``ipop`` (Auger & Hansen 2005) starts a new run from a uniform random
mean with the population doubled each time a run stops; ``bipop`` (Hansen 2009) alternates those
large-population runs with small-population local runs of a smaller step, giving each regime the
same budget. The restart happens at the next ``ask`` (it draws from the key). ``mean`` is the
distribution mean of the run that produced the best rollout so far (the current run's, unless a
stopped run did better).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..errors import ConfigError, RunDirError, check_choice, check_int, check_number
from .base import checked_batch, config_from_table, config_table

__all__ = ["CMAESConfig", "CMAES", "CMAESState", "cmaes_config_from_dict", "PICKLED"]

RESTARTS = ("none", "ipop", "bipop")
#: width of the quadratic zones of the box transformation at each bound of [0, 1] (pycma's max(1, |bound|)/20)
MARGIN = 0.05
#: stopping thresholds in the unit box (pycma's and ``cmaes``'s defaults)
TOLX, TOLXUP, TOLCOND = 1e-11, 1e4, 1e14
PICKLED = ("a CMA-ES state of mubot 0.2 or older (a pycma pickle); it is not read, since unpickling a file can run code: "
           "start the run again (mubot train without --resume)")


@dataclass(frozen=True)
class CMAESConfig:
    popsize: int = 15
    sigma0: float = 0.25  # initial step size, in units of each parameter's bound range
    restarts: str = "none"
    max_restarts: int = 9
    popsize_factor: float = 2.0  # IPOP: population growth per restart
    tolfun: float = 1e-11  # stop on a flat objective (pycma's default)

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


@dataclass(frozen=True)
class CMAESState:
    """One CMA-ES run's distribution (unit box) and the restarts' bookkeeping; immutable."""

    mean: np.ndarray  # (n,)
    sigma: float
    C: np.ndarray  # (n, n) covariance
    p_sigma: np.ndarray  # (n,) conjugate evolution path
    p_c: np.ndarray  # (n,) evolution path
    popsize: int
    generation: int = 0
    funhist: np.ndarray | None = None  # (k, 2): best and worst reward of the last k generations
    stopped: bool = False
    run: int = 0
    evaluations: int = 0
    regime: str = "large"  # BIPOP: the current run's regime, and the rollouts each has spent
    budget_large: int = 0
    budget_small: int = 0
    large_runs: int = 0
    best_reward: float = -math.inf
    best_mean: np.ndarray | None = None  # mean of the stopped run that produced the best rollout
    asked: np.ndarray | None = None  # (λ, n): the unbounded points behind the last ask's candidates


@dataclass(frozen=True)
class _Weights:
    """The strategy parameters of Hansen's tutorial (2016) for dimension n and population λ."""

    mu: int
    weights: np.ndarray
    mu_eff: float
    c1: float
    cmu: float
    c_sigma: float
    d_sigma: float
    cc: float
    chi_n: float

    @staticmethod
    def of(n: int, lam: int) -> "_Weights":
        mu = lam // 2
        w = math.log((lam + 1) / 2) - np.log(np.arange(1, lam + 1))
        mu_eff = w[:mu].sum() ** 2 / (w[:mu] ** 2).sum()
        mu_eff_minus = w[mu:].sum() ** 2 / (w[mu:] ** 2).sum() if lam > mu else 0.0
        c1 = 2.0 / ((n + 1.3) ** 2 + mu_eff)
        cmu = min(1 - c1 - 1e-8, 2.0 * (mu_eff - 2 + 1 / mu_eff) / ((n + 2) ** 2 + mu_eff))
        inf = math.inf  # cmu is 0 for λ = 3: the negative weights then do not count
        alpha = min(1 + c1 / cmu if cmu > 0 else inf, 1 + 2 * mu_eff_minus / (mu_eff + 2), (1 - c1 - cmu) / (n * cmu) if cmu > 0 else inf)
        neg = -w[w < 0].sum()
        weights = np.where(w >= 0, w / w[w > 0].sum(), alpha * w / (neg if neg > 0 else 1.0))
        c_sigma = (mu_eff + 2) / (n + mu_eff + 5)
        d_sigma = 1 + 2 * max(0.0, math.sqrt((mu_eff - 1) / (n + 1)) - 1) + c_sigma
        cc = (4 + mu_eff / n) / (n + 4 + 2 * mu_eff / n)
        chi_n = math.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n * n))
        return _Weights(mu, weights, float(mu_eff), c1, cmu, c_sigma, d_sigma, cc, chi_n)


def into_box(y: np.ndarray) -> np.ndarray:
    """pycma's lin-quad transformation of ``y`` onto [0, 1]: periodic (period 2 + 4·MARGIN),
    mirrored at −MARGIN and 1 + MARGIN, the identity on [MARGIN, 1 − MARGIN], quadratic between."""
    a = MARGIN
    y = np.array(y, dtype=float, copy=True)
    out = (y < -2 * a - 0.5) | (y > 1 + 2 * a + 0.5)
    r, start = 2 * (1 + 2 * a), -2 * a - 0.5
    y[out] -= r * ((y[out] - start) // r)
    hi = y > 1 + a
    y[hi] -= 2 * (y[hi] - 1 - a)
    lo = y < -a
    y[lo] += 2 * (-a - y[lo])
    lo = y < a
    y[lo] = (y[lo] + a) ** 2 / (4 * a)
    hi = y > 1 - a
    y[hi] = 1 - (y[hi] - (1 + a)) ** 2 / (4 * a)
    return y


def out_of_box(x: np.ndarray) -> np.ndarray:
    """The inverse of :func:`into_box` on its invertible branch [−MARGIN, 1 + MARGIN]."""
    a = MARGIN
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    return np.where(x < a, -a + 2 * np.sqrt(a * x), np.where(x > 1 - a, 1 + a - 2 * np.sqrt(a * (1 - x)), x))


def _eigen(C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(B, D): C = B diag(D²) Bᵀ, D floored at a tiny positive value."""
    d2, B = np.linalg.eigh((C + C.T) / 2)
    return B, np.sqrt(np.maximum(d2, 1e-20))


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

    def _new_run(self, x0: np.ndarray, sigma: float, popsize: int) -> CMAESState:
        n = x0.size
        return CMAESState(mean=out_of_box(x0), sigma=float(sigma), C=np.eye(n), p_sigma=np.zeros(n), p_c=np.zeros(n),
                          popsize=int(popsize), funhist=np.empty((0, 2)))

    def init(self, key: np.random.Generator | None = None) -> CMAESState:
        """The first run from the initial mean (no random draw: ``key`` is unused)."""
        return self._new_run(self._x0, self.config.sigma0, self.popsize)

    # --- ask / tell
    def ask(self, state: CMAESState, key: np.random.Generator) -> tuple[np.ndarray, CMAESState]:
        """λ candidates (parameter units) drawn from ``key``; a stopped run is restarted first."""
        c = self.config
        if state.stopped and c.restarts != "none" and state.run < c.max_restarts:
            state = self._restart(state, key)
        B, D = _eigen(state.C)
        y = state.mean + state.sigma * (key.standard_normal((state.popsize, state.mean.size)) * D) @ B.T
        return self._phenotype(y), replace(state, asked=y)

    def _phenotype(self, y: np.ndarray) -> np.ndarray:
        return self.lower + into_box(y) * self.scale

    def _genotype(self, state: CMAESState, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the unbounded points behind the candidates ``x``, which of them were not asked)."""
        y = out_of_box((x - self.lower) / self.scale)
        injected = np.ones(x.shape[0], dtype=bool)
        if state.asked is not None and state.asked.shape == x.shape:
            injected = np.any(self._phenotype(state.asked) != x, axis=1)
            y[~injected] = state.asked[~injected]
        return y, injected

    def tell(self, state: CMAESState, x: np.ndarray, f: np.ndarray) -> CMAESState:
        """The distribution updated by the rewards ``f`` of the candidates ``x`` (Hansen 2016, eq. 39–47)."""
        x, r = checked_batch(x, f, self.lower.size)
        if r.size != state.popsize:
            raise ValueError(f"optimizer: expected {state.popsize} rewards (this run's population), got {r.size}")
        y, injected = self._genotype(state, x)
        best_mean = None if r.max() > state.best_reward else state.best_mean  # None: the current run holds the best
        order = np.argsort(-r, kind="stable")
        moved = self._update(state, y[order], injected[order])
        term = 10 + math.ceil(30 * state.mean.size / state.popsize)
        funhist = np.vstack([state.funhist, [[r.max(), r.min()]]])[-term:]
        large = state.regime == "large"
        new = replace(moved, funhist=funhist, evaluations=state.evaluations + r.size, best_reward=max(state.best_reward, float(r.max())),
                      best_mean=best_mean, budget_large=state.budget_large + (r.size if large else 0),
                      budget_small=state.budget_small + (0 if large else r.size), asked=None)
        return replace(new, stopped=self._should_stop(new, term))

    def _update(self, s: CMAESState, y_sorted: np.ndarray, injected: np.ndarray) -> CMAESState:
        """Mean, paths, σ and covariance from the candidates' unbounded points, best first."""
        n, p = s.mean.size, _Weights.of(s.mean.size, s.popsize)
        g = s.generation + 1
        B, D = _eigen(s.C)
        C_half_inv = B @ np.diag(1 / D) @ B.T
        y = (y_sorted - s.mean) / s.sigma
        length = np.linalg.norm(y @ C_half_inv.T, axis=1)
        cap = math.sqrt(n) + 2 * n / (n + 2)
        y = y * np.where(injected, np.minimum(1.0, cap / np.maximum(length, 1e-300)), 1.0)[:, None]  # an injected step, bounded
        y_w = p.weights[:p.mu] @ y[:p.mu]
        mean = s.mean + s.sigma * y_w
        p_sigma = (1 - p.c_sigma) * s.p_sigma + math.sqrt(p.c_sigma * (2 - p.c_sigma) * p.mu_eff) * C_half_inv @ y_w
        norm = float(np.linalg.norm(p_sigma))
        sigma = min(s.sigma * math.exp((p.c_sigma / p.d_sigma) * (norm / p.chi_n - 1)), 1e32)
        h_sigma = norm / math.sqrt(1 - (1 - p.c_sigma) ** (2 * (g + 1))) < (1.4 + 2 / (n + 1)) * p.chi_n
        p_c = (1 - p.cc) * s.p_c + h_sigma * math.sqrt(p.cc * (2 - p.cc) * p.mu_eff) * y_w
        w_io = p.weights * np.where(p.weights >= 0, 1.0, n / (np.sum((y @ C_half_inv.T) ** 2, axis=1) + 1e-8))
        delta_h = (1 - h_sigma) * p.cc * (2 - p.cc)
        rank_mu = (w_io[:, None] * y).T @ y
        C = (1 + p.c1 * delta_h - p.c1 - p.cmu * p.weights.sum()) * s.C + p.c1 * np.outer(p_c, p_c) + p.cmu * rank_mu
        return replace(s, mean=mean, sigma=sigma, C=(C + C.T) / 2, p_sigma=p_sigma, p_c=p_c, generation=g)

    def _should_stop(self, s: CMAESState, term: int) -> bool:
        B, D = _eigen(s.C)
        dC = np.diag(s.C)
        i = s.generation % s.mean.size
        return bool((s.generation > term and np.ptp(s.funhist) < self.config.tolfun)
                    or (np.all(s.sigma * np.sqrt(dC) < TOLX) and np.all(s.sigma * np.abs(s.p_c) < TOLX))
                    or s.sigma * D.max() > TOLXUP
                    or np.any(s.mean == s.mean + 0.2 * s.sigma * np.sqrt(dC))
                    or np.all(s.mean == s.mean + 0.1 * s.sigma * D[i] * B[:, i])
                    or D.max() ** 2 / D.min() ** 2 > TOLCOND)

    def _restart(self, state: CMAESState, key: np.random.Generator) -> CMAESState:
        best_mean = state.mean if state.best_mean is None else state.best_mean  # the stopping run is the incumbent: keep its mean
        c = self.config
        sigma, large_runs = c.sigma0, state.large_runs
        if c.restarts == "ipop" or state.budget_large <= state.budget_small:
            regime, large_runs = "large", large_runs + 1
            popsize = int(round(self.popsize * c.popsize_factor ** large_runs))
        else:  # BIPOP's local regime: a smaller population and step, budget-balanced
            regime = "small"
            u = key.random()
            large = self.popsize * c.popsize_factor ** large_runs
            popsize = max(2, int(self.popsize * (large / self.popsize) ** (u * u)))
            sigma = c.sigma0 * 10.0 ** (-2.0 * key.random())
        run = self._new_run(key.random(self._x0.size), sigma, popsize)
        return replace(run, run=state.run + 1, evaluations=state.evaluations, regime=regime, budget_large=state.budget_large,
                       budget_small=state.budget_small, large_runs=large_runs, best_reward=state.best_reward, best_mean=best_mean)

    # --- the distribution
    def mean(self, state: CMAESState) -> np.ndarray:
        """The distribution mean (of the incumbent run) mapped into the box, parameter units."""
        m = state.best_mean if state.best_mean is not None else state.mean
        return self.lower + into_box(m) * self.scale

    def std(self, state: CMAESState) -> np.ndarray:
        """σ times the square roots of the covariance's diagonal, parameter units."""
        return state.sigma * np.sqrt(np.diag(state.C)) * self.scale

    # --- checkpoints
    def state_to_dict(self, state: CMAESState) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in state.__dict__.items():
            out[k] = v.tolist() if isinstance(v, np.ndarray) else v
        out["best_reward"] = state.best_reward if math.isfinite(state.best_reward) else None
        return out

    def state_from_dict(self, data: dict[str, Any]) -> CMAESState:
        if "pycma" in data:
            raise RunDirError(PICKLED)
        n = self._x0.size

        def arr(key: str, shape: tuple[int, ...]) -> np.ndarray:
            a = np.asarray(data[key], dtype=float).reshape(shape)
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{key}: values must be finite")
            return a

        best = data["best_reward"]
        st = CMAESState(mean=arr("mean", (n,)), sigma=float(data["sigma"]), C=arr("C", (n, n)), p_sigma=arr("p_sigma", (n,)),
                        p_c=arr("p_c", (n,)), popsize=int(data["popsize"]), generation=int(data["generation"]),
                        funhist=arr("funhist", (-1, 2)), stopped=bool(data["stopped"]), run=int(data["run"]),
                        evaluations=int(data["evaluations"]), regime=check_choice(data["regime"], "regime", ("large", "small")),
                        budget_large=int(data["budget_large"]), budget_small=int(data["budget_small"]),
                        large_runs=int(data["large_runs"]), best_reward=-math.inf if best is None else float(best),
                        best_mean=None if data["best_mean"] is None else arr("best_mean", (n,)),
                        asked=None if data.get("asked") is None else arr("asked", (-1, n)))
        if not (st.sigma > 0 and math.isfinite(st.sigma)) or st.popsize < 2:
            raise ValueError(f"sigma {st.sigma!r} or popsize {st.popsize!r} out of range")
        return st
