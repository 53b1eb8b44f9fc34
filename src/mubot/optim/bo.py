"""Bayesian optimisation (a Gaussian-process surrogate and a noise-aware expected improvement),
batched, behind the optimiser seam: the sample-efficient choice for a few hundred rollouts on
the physical robot, where each rollout costs minutes and its reward is noisy.

The surrogate is scikit-learn's ``GaussianProcessRegressor``: a Matérn-5/2 kernel with one
length scale per parameter (ARD) times a signal variance, plus a white-noise term whose level
is fitted (``noise = "fit"``) or held at a tiny jitter (``"none"``, a deterministic simulator),
by maximum likelihood or, with ``hyperprior = "dimension-scaled"``, a posteriori under
BoTorch's priors (log length scales normal, mean √2 + ln(d)/2, σ √3; log noise variance, mean −4, σ 1;
Hvarfner et al. 2024: :func:`.gp.map_optimizer`), which keep a few dozen noisy rewards from being
explained by short length scales and no noise. It models the rewards after a monotone warp that
compresses the tail below their median (a diverged rollout's −1 or trial 2's large penalties
would otherwise set the kernel's scale) and standardisation.

The acquisition (``acquisition``) is one of:

- ``"logei"``: log expected improvement on the latent reward (the noise excluded) over the best
  *posterior mean* at an observed point, not over the best noisy observation: a lucky rollout
  does not set the bar (the "plug-in" EI for noisy objectives, Picheny et al. 2013); the
  logarithm keeps its gradient alive far from the incumbent (Ament et al. 2023). A batch of
  ``rollouts`` points is chosen one at a time by the Kriging believer (Ginsbourger et al. 2010):
  each chosen point joins the data with the posterior mean as its value, which leaves the mean
  untouched and shrinks the variance there, so the next point goes elsewhere.
- ``"nei"``: log *noisy* expected improvement (Letham et al. 2019; BoTorch's qLogNEI in its
  sequential-greedy form): the expected improvement integrated over the posterior of the latent
  rewards at every observed point, by ``samples`` quasi-Monte-Carlo fantasies; within a batch each
  chosen point joins every fantasy at a draw of its own (:class:`.gp.Fantasies`).
- ``"ucb"``: the posterior mean plus ``beta`` standard deviations (Kriging believer batches).

Search box and warm start: the GP works in the unit cube mapped onto the CPG's bounds
(``prior = "bounds"``) or onto mean0 ± ``prior_width`` × sigma0, clipped to the bounds
(``prior = "mean"``: a warm start from a simulated optimum, its mean and width given through
the CPG's parameters and search sigma as every optimiser gets them). The initial design is the
mean itself (``include_mean``) and a Latin hypercube of the box.

Determinism and resume: the state holds every observation, the seed of the next likelihood
maximisation's restarts (drawn from the key at each ask) and the fitted kernel hyper-parameters
(log values, as scikit-learn keeps them); the GP is refitted from those alone, so a checkpoint
written as JSON continues bit for bit, and the state is immutable (ask and tell return a new one). ``mean`` is the
incumbent (the observed point of highest posterior mean; with ``replicates``, of those measured
more than once, once there are any: the posterior mean of the best re-measured point), ``std``
half the fitted length scales in parameter units (the distance over which the surrogate expects the reward to change).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc  # its rng= argument: SciPy >= 1.15 (the extra asks for it)

from ..errors import ConfigError, check_bool, check_choice, check_int, check_number
from .base import checked_batch, config_from_table, config_table
from .gp import Fantasies, Posterior, log_h, map_optimizer

try:  # an optional extra: the other optimisers run without it
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover - exercised only where the extra is missing
    GaussianProcessRegressor = None

__all__ = ["BOConfig", "BayesOpt", "BOState", "bo_config_from_dict", "MISSING_EXTRA"]

ACQUISITIONS = ("logei", "nei", "ucb")
NOISES = ("fit", "none")
HYPERPRIORS = ("none", "dimension-scaled")
PRIORS = ("bounds", "mean")
WARPS = ("log-below-median", "none")
MISSING_EXTRA = 'optimizer.name: "bo" needs scikit-learn; install the extra: pip install "mubot[bo]"'
#: white-noise level of a deterministic objective (standardised reward units²): a jitter only
JITTER = 1e-6
#: trust region side lengths in the unit cube: initial, largest, smallest (TuRBO's)
TR_INIT, TR_MAX, TR_MIN = 0.8, 1.6, 0.5**7
#: a positive parameter is searched on a log scale when upper/lower is at least this
LOG_SPAN = 10.0


@dataclass(frozen=True)
class BOConfig:
    popsize: int = 5  # points per ask: one batch of simulated rollouts
    initial: int = 10  # initial design (the mean, then a Latin hypercube), before any GP
    acquisition: str = "logei"
    xi: float = 0.0  # EI's margin over the incumbent, standardised reward units
    beta: float = 2.0  # UCB: the mean plus beta standard deviations
    noise: str = "fit"
    noise_max: float = 0.5  # the fitted noise variance's upper bound, standardised units²
    length_min: float = 0.01  # the length scales' lower bound (unit cube): finer structure is noise
    warp: str = "log-below-median"
    prior: str = "bounds"
    prior_width: float = 3.0  # prior "mean": the box half-width, in sigma0
    include_mean: bool = True  # evaluate mean0 first (the preset's start or a warm start)
    log_inputs: bool = True  # log scale for positive parameters whose box spans >= LOG_SPAN
    restarts: int = 2  # random restarts of the kernel's likelihood maximisation
    trust_region: bool = False  # TuRBO's box around the incumbent (Eriksson et al. 2019)
    candidates: int = 1024  # random points scored per acquisition maximisation
    local_starts: int = 4  # of which the best are polished by L-BFGS-B
    replicates: int = 0  # rollouts of each batch after the design that re-measure the incumbent
    samples: int = 64  # noisy EI: fantasies of the latent rewards at the observed points
    hyperprior: str = "none"  # "dimension-scaled": the kernel fitted by MAP under BoTorch's priors (gp.map_optimizer)

    def __post_init__(self) -> None:
        object.__setattr__(self, "popsize", check_int(self.popsize, "optimizer.rollouts", minimum=1))  # 5.0 -> 5
        object.__setattr__(self, "initial", check_int(self.initial, "optimizer.initial", minimum=2))  # 5.0 -> 5
        check_choice(self.acquisition, "optimizer.acquisition", ACQUISITIONS)
        check_number(self.xi, "optimizer.xi", minimum=0.0)
        check_number(self.beta, "optimizer.beta", minimum=0.0)
        check_choice(self.noise, "optimizer.noise", NOISES)
        check_number(self.noise_max, "optimizer.noise_max", minimum=1e-4, maximum=10.0)
        check_number(self.length_min, "optimizer.length_min", minimum=1e-3, maximum=1.0)
        check_choice(self.warp, "optimizer.warp", WARPS)
        check_choice(self.prior, "optimizer.prior", PRIORS)
        check_number(self.prior_width, "optimizer.prior_width", minimum=0.0, strict_min=True)
        check_bool(self.include_mean, "optimizer.include_mean")
        check_bool(self.log_inputs, "optimizer.log_inputs")
        check_bool(self.trust_region, "optimizer.trust_region")
        object.__setattr__(self, "restarts", check_int(self.restarts, "optimizer.restarts", minimum=0, maximum=50))  # 5.0 -> 5
        object.__setattr__(self, "candidates", check_int(self.candidates, "optimizer.candidates", minimum=16))  # 5.0 -> 5
        object.__setattr__(self, "local_starts", check_int(self.local_starts, "optimizer.local_starts", minimum=0, maximum=self.candidates))  # 5.0 -> 5
        object.__setattr__(self, "replicates", check_int(self.replicates, "optimizer.replicates", minimum=0,
                                                         maximum=self.popsize - 1))  # at least one new point a batch
        check_choice(self.hyperprior, "optimizer.hyperprior", HYPERPRIORS)
        object.__setattr__(self, "samples", check_int(self.samples, "optimizer.samples", minimum=1, maximum=4096))  # 5.0 -> 5

    def to_dict(self) -> dict[str, Any]:
        return config_table(self)


def bo_config_from_dict(data: dict[str, Any]) -> BOConfig:
    """A :class:`BOConfig` from an ``[optimizer]`` table (without ``name``)."""
    return config_from_table(BOConfig, data)


@dataclass(frozen=True)
class BOState:
    """Everything the search needs to continue; points in the unit cube of the search box."""

    design: np.ndarray  # initial-design points not yet asked (k, d)
    X: np.ndarray  # observed points (n, d)
    y: np.ndarray  # their rewards (n,)
    fit_seed: int = 0  # seeds the next fit's likelihood restarts (drawn at each ask)
    theta: np.ndarray | None = None  # fitted kernel hyper-parameters (log), None before the first fit
    incumbent: int = -1  # index into X of the answer (below); -1 before any data
    leader: int = -1  # index into X of the highest posterior mean: what a replicate re-measures
    tr: tuple[float, ...] | None = None  # trust region: (side length (unit cube), successes, failures, best reward)


class BayesOpt:
    """Batched GP Bayesian optimisation over a finite box [lower, upper], maximising the reward."""

    def __init__(self, config: BOConfig, mu0: np.ndarray, sigma0: np.ndarray, lower: np.ndarray, upper: np.ndarray):
        if GaussianProcessRegressor is None:
            raise ConfigError(MISSING_EXTRA)
        self.config = config
        lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
        mu0, sigma0 = np.asarray(mu0, dtype=float), np.asarray(sigma0, dtype=float)
        if mu0.shape != lower.shape or sigma0.shape != lower.shape or upper.shape != lower.shape:
            raise ConfigError(f"optimizer: mean, sigma and bounds must have one value per parameter ({lower.size})")
        _first_bad(~(np.isfinite(lower) & np.isfinite(upper)), "Bayesian optimisation needs finite bounds", lower, upper)
        _first_bad(lower >= upper, "bounds must have lower < upper", lower, upper)
        _first_bad(~np.isfinite(mu0) | (mu0 < lower) | (mu0 > upper), "initial mean outside the bounds", mu0)
        _first_bad(~np.isfinite(sigma0) | (sigma0 <= 0), "initial sigma must be finite and > 0", sigma0)
        if config.prior == "mean":  # the warm start's box: the prior width around the mean, inside the bounds
            lower, upper = np.maximum(lower, mu0 - config.prior_width * sigma0), np.minimum(upper, mu0 + config.prior_width * sigma0)
            _first_bad(lower >= upper, "the warm start's box (mean +- optimizer.prior_width x sigma, inside the bounds) is empty",
                       lower, upper)
        # the GP's coordinates: each parameter mapped onto [0, 1], on a log scale where its box is
        # positive and spans a decade or more (time constants: a 5 ms and a 50 ms τ differ as much
        # as 50 ms and 500 ms do)
        self.log = (lower > 0) & (upper >= LOG_SPAN * lower) if config.log_inputs else np.zeros(lower.size, dtype=bool)
        self._glo, self._ghi = self._g(lower), self._g(upper)
        self.lower, self.scale = lower, upper - lower
        self._u0 = self._to_u(mu0)
        self._mu0 = mu0

    @property
    def popsize(self) -> int:
        return self.config.popsize

    # --- coordinates
    def _g(self, theta: np.ndarray) -> np.ndarray:
        return np.where(self.log, np.log(np.where(self.log, theta, 1.0)), theta)

    def _to_theta(self, u: np.ndarray) -> np.ndarray:
        g = self._glo + np.clip(u, 0.0, 1.0) * (self._ghi - self._glo)
        theta = np.where(self.log, np.exp(np.where(self.log, g, 0.0)), g)
        return np.clip(theta, self.lower, self.lower + self.scale)  # exp(log(x)) may round past a bound

    def _to_u(self, theta: np.ndarray) -> np.ndarray:
        return np.clip((self._g(np.asarray(theta, dtype=float)) - self._glo) / (self._ghi - self._glo), 0.0, 1.0)

    # --- the seam
    def init(self, key: np.random.Generator) -> BOState:
        """The initial design: the mean (``include_mean``) and a Latin hypercube drawn from ``key``."""
        d, n = self._u0.size, self.config.initial
        lhs = qmc.LatinHypercube(d=d, rng=key).random(n - 1 if self.config.include_mean else n)
        design = np.vstack([self._u0[None], lhs]) if self.config.include_mean else lhs
        return BOState(design=design, X=np.empty((0, d)), y=np.empty(0))

    def ask(self, state: BOState, key: np.random.Generator) -> tuple[np.ndarray, BOState]:
        """The next design points, then the acquisition's maximisers (drawing from ``key``);
        once the design is spent, ``replicates`` of them re-measure the observed point of highest
        posterior mean (last in the batch): budget counted; the answer is the best re-measured point."""
        q = self.popsize
        take = state.design[:q]
        k = self.config.replicates if take.shape[0] == 0 and state.incumbent >= 0 else 0
        batch = [take]
        if take.shape[0] < q - k:
            batch.append(self._propose(state, q - k - take.shape[0], take, key))
        first = state.X.shape[0] == 0 and self.config.include_mean and state.design.shape[0] == self.config.initial
        theta = self._to_theta(np.vstack(batch))
        if first:  # the start itself, not its round trip through the unit cube (an ulp off on log axes)
            theta[0] = self._mu0
        if k:
            theta = np.vstack([theta, np.tile(self._point(state, state.leader), (k, 1))])
        return theta, replace(state, design=state.design[take.shape[0]:], fit_seed=int(key.integers(2**31 - 1)))

    def tell(self, state: BOState, x: np.ndarray, f: np.ndarray) -> BOState:
        """The observations ``x`` (parameter units) and their rewards ``f`` added, the GP refitted."""
        x, r = checked_batch(x, f, self._u0.size)
        X, y = np.vstack([state.X, self._to_u(x)]), np.concatenate([state.y, r])
        gp = self._fit(X, y, state.fit_seed)
        new = replace(state, X=X, y=y, theta=gp.kernel_.theta.copy())
        mu = self._posterior(new).mean(X)
        measured = _measured_twice(X) if self.config.replicates else np.zeros(len(X), dtype=bool)
        leader = int(np.argmax(mu))
        if measured.any():  # the answer: the re-measured point of highest posterior mean
            mu = np.where(measured, mu, -np.inf)
        new = replace(new, incumbent=int(np.argmax(mu)), leader=leader)
        if self.config.trust_region and new.design.shape[0] == 0:
            new = replace(new, tr=self._update_region(state.tr, float(r.max()), float(state.y.max()) if state.y.size else -np.inf))
        return new

    def summary(self, state: BOState, key: np.random.Generator) -> dict[str, float]:
        """What a person at the tank needs from the model, in reward units: the incumbent's
        posterior mean and standard deviation (latent, noise excluded), the model's predicted
        optimum (the highest posterior mean over the observations and ``candidates`` random
        points drawn from ``key``), the incumbent's share of it, and the expected improvement over
        the incumbent's mean of the best of those points; NaN before the first fit."""
        if state.theta is None:
            return {k: math.nan for k in ("incumbent_mean", "incumbent_std", "predicted_optimum", "share", "expected_improvement")}
        post = self._posterior(state)
        offset, scale = self._linear_scale(state.y)
        U = np.vstack([state.X, key.random((self.config.candidates, self._u0.size))])
        m_all, s_all = post.predict(U)
        m, sd = post.predict(state.X[state.incumbent][None])
        ei = float(np.max(s_all * np.exp(log_h((m_all - m[0]) / s_all)))) * scale
        best, inc = offset + scale * float(m_all.max()), offset + scale * float(m[0])
        return {"incumbent_mean": inc, "incumbent_std": float(sd[0]) * scale, "predicted_optimum": best,
                "share": inc / best if best > 0 else math.nan, "expected_improvement": ei}

    def replicated(self, state: BOState, x: np.ndarray) -> list[bool]:
        """Which rows of a batch ``x`` asked at ``state`` re-measure an observed point."""
        U = self._to_u(np.asarray(x, dtype=float))
        return [bool(np.any(np.all(np.abs(state.X - u) <= 1e-9, axis=1))) for u in U]

    def _point(self, state: BOState, i: int) -> np.ndarray:
        """Observed point ``i`` in parameter units (the start exactly, not its round trip)."""
        if i < 0 or (i == 0 and self.config.include_mean):
            return self._mu0.copy()
        return self._to_theta(state.X[i])

    def noise_var(self, state: BOState) -> float:
        """The fitted white-noise variance (standardised reward units²; NaN before a fit)."""
        return math.nan if state.theta is None else self._posterior(state).noise

    def _update_region(self, tr: tuple[float, ...] | None, batch_best: float, before: float) -> tuple[float, ...]:
        """TuRBO's rule: the side doubles after 3 batches in a row that improved on the best
        reward, halves after max(4, d)/q that did not; a region shrunk below 0.5⁷ reopens whole."""
        if tr is None and not math.isfinite(before):  # the first batch: the bar to beat, neither success nor failure
            return (TR_INIT, 0.0, 0.0, batch_best)
        length, succ, fail, best = tr if tr is not None else [TR_INIT, 0.0, 0.0, before]
        if batch_best > best + 1e-3 * abs(best):
            succ, fail, best = succ + 1, 0.0, batch_best
        else:
            succ, fail = 0.0, fail + 1
        if succ >= 3:
            length, succ = min(2 * length, TR_MAX), 0.0
        elif fail >= math.ceil(max(4, self._u0.size) / self.popsize):
            length, fail = length / 2, 0.0
        if length < TR_MIN:
            length = TR_MAX
        return (length, succ, fail, best)

    def mean(self, state: BOState) -> np.ndarray:
        """The incumbent (the observed point of highest posterior mean; mean0 before any data)."""
        return self._point(state, state.incumbent)  # X[0] is the start: exact, not its round trip

    def std(self, state: BOState) -> np.ndarray:
        """Half a fitted length scale in parameter units: half the extent of the incumbent ± half a
        length scale, clipped to the box (so a report's μ ± σ band spans one length scale: where the
        surrogate expects the reward to stay alike); before any fit, the box's uniform standard
        deviation, width/√12."""
        if state.theta is None:
            return self.scale / math.sqrt(12.0)
        ls = np.exp(state.theta[1:1 + self.scale.size])  # theta: log(signal var), log(length scales), log(noise)
        u = state.X[state.incumbent]
        return 0.5 * (self._to_theta(np.minimum(u + ls / 2, 1.0)) - self._to_theta(np.maximum(u - ls / 2, 0.0)))

    def state_to_dict(self, state: BOState) -> dict[str, Any]:
        def arr(a):
            return None if a is None else a.tolist()

        return {"design": arr(state.design), "X": arr(state.X), "y": arr(state.y), "fit_seed": state.fit_seed, "theta": arr(state.theta),
                "incumbent": state.incumbent, "leader": state.leader, "tr": None if state.tr is None else list(state.tr)}

    def state_from_dict(self, data: dict[str, Any]) -> BOState:
        d = self._u0.size

        def arr(key: str, ndim: int, optional: bool = False) -> np.ndarray | None:
            if data[key] is None and optional:
                return None
            a = np.asarray(data[key], dtype=float).reshape((-1, d) if ndim == 2 else (-1,))
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{key}: values must be finite")
            return a

        X, y = arr("X", 2), arr("y", 1)
        if X.shape[0] != y.shape[0]:
            raise ValueError(f"X has {X.shape[0]} points, y {y.shape[0]} rewards")
        incumbent = int(data["incumbent"])
        if not -1 <= incumbent < X.shape[0]:
            raise ValueError(f"incumbent: index {incumbent} outside the {X.shape[0]} observations")
        # the previous release kept its stream ("rng", now the caller's key) and no fit_seed
        seed = data["fit_seed"] if "fit_seed" in data else int(np.random.Generator(np.random.PCG64(0)).integers(2**31 - 1))
        return BOState(design=arr("design", 2), X=X, y=y, fit_seed=int(seed), theta=arr("theta", 1, optional=True),
                       incumbent=incumbent, leader=int(data.get("leader", incumbent)), tr=None if data.get("tr") is None else tuple(float(v) for v in data["tr"]))

    # --- the surrogate
    def _kernel(self, d: int):
        noise = ("fixed", JITTER) if self.config.noise == "none" else ((JITTER, self.config.noise_max), 1e-2)
        longest = 1e1 if self.config.hyperprior == "none" else 1e2  # the dimension-scaled prior's median is ~10 at d = 7
        return (ConstantKernel(1.0, (1e-2, 1e2)) * Matern(length_scale=np.full(d, 0.3), length_scale_bounds=(self.config.length_min, longest), nu=2.5)
                + WhiteKernel(noise_level=noise[1], noise_level_bounds=noise[0]))

    def _fit(self, X: np.ndarray, y: np.ndarray, seed: int) -> GaussianProcessRegressor:
        """The GP on the observations, its hyper-parameters fitted afresh by maximum likelihood, or
        a posteriori under ``hyperprior`` (restarts seeded by ``seed``)."""
        opt = "fmin_l_bfgs_b" if self.config.hyperprior == "none" else map_optimizer(X.shape[1], self.config.noise == "fit")
        gp = GaussianProcessRegressor(self._kernel(X.shape[1]), alpha=1e-10, n_restarts_optimizer=self.config.restarts,
                                      random_state=np.random.RandomState(seed), optimizer=opt)
        with warnings.catch_warnings(), threadpool_limits(1):  # a length scale at its bound is information, not an error
            warnings.simplefilter("ignore", ConvergenceWarning)
            return gp.fit(X, self._transform(y))

    def _transform(self, y: np.ndarray) -> np.ndarray:
        """Rewards → the GP's targets: the tail below the median compressed logarithmically
        (scale: the median absolute deviation), then standardised."""
        offset, scale = self._linear_scale(y)
        return (self._warp(y) - offset) / scale

    def _warp(self, y: np.ndarray) -> np.ndarray:
        z = y.astype(float).copy()
        if self.config.warp == "log-below-median" and z.size > 2:
            med = float(np.median(z))
            s = 1.4826 * float(np.median(np.abs(z - med))) or float(np.std(z)) or 1.0
            low = z < med
            z[low] = med - s * np.log1p((med - z[low]) / s)
        return z

    def _linear_scale(self, y: np.ndarray) -> tuple[float, float]:
        """(offset, scale) of the standardisation: the GP's target z is (warp(y) − offset)/scale,
        so above the median, where the warp is the identity, a reward is offset + scale z."""
        z = self._warp(y)
        sd = float(z.std())
        return float(z.mean()), (sd if sd > 0 else 1.0)

    def _posterior(self, state: BOState) -> "Posterior":
        """The GP posterior at the state's hyper-parameters (theta: log signal variance, log
        length scales, then log noise variance unless it is held)."""
        d = state.X.shape[1]
        noise = JITTER if self.config.noise == "none" else float(np.exp(state.theta[1 + d]))
        return Posterior(state.X, self._transform(state.y), float(np.exp(state.theta[0])), np.exp(state.theta[1:1 + d]), noise)

    # --- the acquisition
    def _propose(self, state: BOState, k: int, fixed: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``k`` points chosen one at a time after the design points ``fixed`` of this batch: each
        joins the model before the next is chosen (the Kriging believer for log EI and UCB, a draw
        per fantasy for noisy EI)."""
        if state.theta is None:  # no data yet (an initial design smaller than a batch): more of the box
            return rng.random((k, self._u0.size))
        post = self._posterior(state)
        nei = self.config.acquisition == "nei"
        model = Fantasies.draw(post, self.config.samples, rng) if nei else (post, float(np.max(post.mean(state.X))))
        box = self._region(state)
        out: list[np.ndarray] = []
        with threadpool_limits(1):  # BLAS threads cost more than they save on matrices of a few hundred
            for j in range(fixed.shape[0] + k):
                u = fixed[j] if j < fixed.shape[0] else self._maximise(post if nei else model[0], self._scorer(model), rng, box)
                if j >= fixed.shape[0]:
                    out.append(u)
                model = model.extend(u, rng.standard_normal(self.config.samples)) if nei else _believe(*model, u)
        return np.array(out)

    def _scorer(self, model):
        """The acquisition as a function of U (m, d): log NEI of the fantasies, or log EI (UCB) of
        (posterior, bar), standardised units."""
        if isinstance(model, Fantasies):
            return lambda U: model.log_nei(U, self.config.xi)
        return lambda U: self._acquisition(*model, U)

    def _acquisition(self, post: "Posterior", best: float, U: np.ndarray) -> np.ndarray:
        """Log EI (or UCB) of the latent reward at U (m, d), standardised units."""
        m, s = post.predict(U)
        if self.config.acquisition == "ucb":
            return m + self.config.beta * s
        return log_h((m - best - self.config.xi) / s) + np.log(s)

    def _region(self, state: BOState) -> tuple[np.ndarray, np.ndarray]:
        """Where the acquisition is maximised: the unit cube, or the trust region around the
        incumbent, its sides in proportion to the length scales (geometric mean: the side length)."""
        d = self._u0.size
        if state.tr is None or state.tr[0] >= TR_MAX:
            return np.zeros(d), np.ones(d)
        ls = np.exp(state.theta[1:1 + d])
        w = ls / np.exp(np.mean(np.log(ls)))
        c = state.X[state.incumbent]
        return np.clip(c - state.tr[0] * w / 2, 0.0, 1.0), np.clip(c + state.tr[0] * w / 2, 0.0, 1.0)

    def _maximise(self, post: "Posterior", score, rng: np.random.Generator, box: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """The maximiser of ``score`` over random candidates in ``box`` (half uniform, half around
        the five observed points of highest posterior mean there), the best few polished by L-BFGS-B."""
        c = self.config
        d = self._u0.size
        lo, hi = box
        inside = np.all((post.X >= lo) & (post.X <= hi), axis=1)
        pool = post.X[inside] if inside.any() else post.X
        top = pool[np.argsort(-post.mean(pool), kind="stable")[:5]]
        n_near = c.candidates // 2
        near = np.clip(top[rng.integers(0, top.shape[0], n_near)] + 0.05 * (hi - lo) * rng.standard_normal((n_near, d)), lo, hi)
        U = np.vstack([lo + rng.random((c.candidates - n_near, d)) * (hi - lo), near])
        a = score(U)
        order = np.argsort(-a, kind="stable")
        bu, ba = U[order[0]], float(a[order[0]])
        for i in order[:c.local_starts]:
            res = minimize(lambda u: -float(score(u[None])[0]), U[i], method="L-BFGS-B",
                           bounds=list(zip(lo, hi)), options={"maxiter": 30})
            if np.isfinite(res.fun) and -res.fun > ba:
                bu, ba = np.clip(res.x, lo, hi), -float(res.fun)
        return bu


def _believe(post: "Posterior", best: float, u: np.ndarray) -> tuple["Posterior", float]:
    """The Kriging believer: u joins at its posterior mean (the mean stays, the variance at u
    shrinks to the noise), which may raise the bar."""
    m = float(post.mean(u[None])[0])
    return post.believe(u, m), max(best, m)


def _measured_twice(X: np.ndarray) -> np.ndarray:
    """Which observed points (unit cube) were measured more than once (within 1e-9: a replicate
    goes through parameter units and back)."""
    close = np.all(np.abs(X[:, None, :] - X[None, :, :]) <= 1e-9, axis=-1)
    return close.sum(axis=1) > 1


def _first_bad(bad: np.ndarray, what: str, *values: np.ndarray) -> None:
    """A one-line ConfigError naming the first parameter (by index) where ``bad`` holds."""
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        got = ", ".join(f"{float(v[i])!r}" for v in values)
        raise ConfigError(f"optimizer: parameter {i}: {what} (got {got})")
