"""Policy Gradients with Parameter-based Exploration (Sehnke et al. 2010; thesis ch. 3), with an
explicit state and an ask/tell interface over whole batches.

Thesis-faithful mode (the defaults): parameters sampled from Gaussians truncated to their bounds
(eq. 3.12), characteristic eligibilities of eq. 3.10–3.11, the optimal baseline of eq. 3.13
(Zhao et al. 2012), updates of eq. 3.14–3.15 averaged over the rollouts (eq. 3.7), a floor on σ.

The eligibilities are scaled by σ² by default (``eligibility = "natural"``): the update of
Sehnke et al.'s PGPE, Δμ = α_μ (r − b)(θ − μ), Δσ = α_σ (r − b)((θ − μ)² − σ²)/σ, which the
thesis's learning rates (Table 5-1: 0.1, 0.05) are sized for. ``"vanilla"`` uses eq. 3.10–3.11 as
written: its step is 1/σ² larger, for τ1 (σ = 5 ms) 40 000 times, far past the parameter range.

Modern options (the thesis's "alternative sampling methods", ch. 6): symmetric sampling
(Sehnke et al. 2010; a truncated pair μ ± ε stays in bounds together: ε is drawn truncated to
±min(μ − a, b − μ)), centered-rank fitness shaping, ClipUp (Toklu et al. 2020) and Adam steps for
μ, a cap on the relative change of σ per update (0.2 in pgpelib/EvoTorch), and a normalised
search space (each parameter mapped from its bounds to [0, 1]).

Settings that need no tuning to the problem (the ``pgpe`` training preset): NES utilities
(``fitness_shaping = "utility"``, Wierstra et al. 2014), which weigh only the better half of the
rollouts by rank; a ``"log"`` space, normalised like ``"normalized"`` but logarithmic for
parameters with a positive lower bound; σ started at a fraction of each range (``sigma_init``);
with natural eligibilities and plain steps (α_μ = 1, α_σ = 0.2) this is separable NES (SNES,
Schaul et al. 2011) with truncated sampling.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError, check_bool, check_choice, check_int, check_number
from . import truncnorm
from .base import checked_batch, config_from_table, config_table
from .steps import StepRule, ascent_step

__all__ = ["PGPEConfig", "PGPEState", "PGPE", "pgpe_config_from_dict"]

SAMPLINGS = ("truncated", "gaussian")
BASELINES = ("optimal", "optimal-per-component", "mean", "none")
SHAPINGS = ("none", "centered-rank", "standardized", "utility")
ELIGIBILITIES = ("natural", "vanilla")
SPACES = ("raw", "normalized", "log")
#: symmetric sampling: least room to the nearest bound, in σ, for a coordinate to be paired
MIN_PAIR_ROOM = 0.1


@dataclass(frozen=True)
class PGPEConfig:
    popsize: int = 15
    alpha_mu: float = 0.1
    alpha_sigma: float = 0.05
    sampling: str = "truncated"
    symmetric: bool = False
    baseline: str = "optimal"
    fitness_shaping: str = "none"
    eligibility: str = "natural"
    space: str = "raw"
    step: str = "sgd"
    momentum: float = 0.9  # ClipUp
    max_speed: float | None = None  # ClipUp; default 2 α_μ (EvoTorch)
    beta1: float = 0.9  # Adam
    beta2: float = 0.999
    epsilon: float = 1e-8
    sigma_min: float = 1e-4  # σ floor, as a fraction of each parameter's bound range
    sigma_max: float = 1.0  # σ ceiling, same units
    sigma_max_change: float | None = None  # cap on |Δσ|/σ per update (pgpelib: 0.2)
    sigma_init: float | None = None  # initial σ as a fraction of each parameter's bound range (None: the CPG's σ)

    def __post_init__(self) -> None:
        object.__setattr__(self, "popsize", check_int(self.popsize, "optimizer.rollouts", minimum=2))  # 5.0 -> 5
        if self.symmetric and self.popsize % 2:
            raise ConfigError(f"optimizer.rollouts: symmetric sampling needs an even number, got {self.popsize}")
        check_number(self.alpha_mu, "optimizer.alpha_mu", minimum=0.0)
        check_number(self.alpha_sigma, "optimizer.alpha_sigma", minimum=0.0)
        check_choice(self.sampling, "optimizer.sampling", SAMPLINGS)
        check_bool(self.symmetric, "optimizer.symmetric")
        check_choice(self.baseline, "optimizer.baseline", BASELINES)
        check_choice(self.fitness_shaping, "optimizer.fitness_shaping", SHAPINGS)
        check_choice(self.eligibility, "optimizer.eligibility", ELIGIBILITIES)
        check_choice(self.space, "optimizer.space", SPACES)
        self.step_rule()  # validates the step settings
        check_number(self.sigma_min, "optimizer.sigma_min", minimum=0.0, strict_min=True)
        check_number(self.sigma_max, "optimizer.sigma_max", minimum=self.sigma_min, strict_min=True)
        if self.sigma_init is not None:
            check_number(self.sigma_init, "optimizer.sigma_init", minimum=0.0, strict_min=True, maximum=1.0)
        if self.sigma_max_change is not None:
            check_number(self.sigma_max_change, "optimizer.sigma_max_change", minimum=0.0, strict_min=True, maximum=1.0)

    def step_rule(self) -> StepRule:
        """The rule that moves the mean (:mod:`mubot.optim.steps`)."""
        return StepRule(self.step, self.alpha_mu, self.momentum, self.max_speed, self.beta1, self.beta2, self.epsilon)

    def to_dict(self) -> dict[str, Any]:
        """The ``[optimizer]`` table of these settings (without ``name``)."""
        return {k: v for k, v in config_table(self).items() if v is not None}


def pgpe_config_from_dict(data: dict[str, Any]) -> PGPEConfig:
    """A :class:`PGPEConfig` from an ``[optimizer]`` table (without ``name``)."""
    return config_from_table(PGPEConfig, data)


@dataclass(frozen=True)
class PGPEState:
    """Everything the optimizer needs to continue, in its internal coordinates (immutable: ask
    and tell return a new state)."""

    mu: np.ndarray
    sigma: np.ndarray
    episode: int = 0
    m: np.ndarray | None = None  # Adam first moment / ClipUp velocity
    v: np.ndarray | None = None  # Adam second moment

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        for k, v in list(d.items()):
            if isinstance(v, np.ndarray):
                d[k] = v.tolist()
        return d

    @staticmethod
    def from_dict(d: dict[str, Any]) -> "PGPEState":
        # the previous release's state also held its random stream and the pending batch
        # ("rng", "pending", "pending_lo", "pending_hi"): the stream is now the caller's key
        kw = {k: d[k] for k in ("mu", "sigma", "episode", "m", "v") if k in d}
        for k in ("mu", "sigma", "m", "v"):
            if kw.get(k) is not None:
                kw[k] = np.asarray(kw[k], dtype=float)
        return PGPEState(**kw)


class PGPE:
    """PGPE over a box [lower, upper] (entries may be ±inf without truncation)."""

    def __init__(self, config: PGPEConfig, mu0: np.ndarray, sigma0: np.ndarray, lower: np.ndarray, upper: np.ndarray):
        self.config = config
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        mu0 = np.asarray(mu0, dtype=float)
        sigma0 = np.asarray(sigma0, dtype=float)
        d = mu0.shape[0]
        for name, a in (("sigma", sigma0), ("lower", self.lower), ("upper", self.upper)):
            if a.shape != (d,):
                raise ValueError(f"optimizer: {name} has {a.size} values for {d} parameters")
        if np.any(sigma0 <= 0) or not np.all(np.isfinite(sigma0)):
            raise ConfigError("optimizer: initial sigma must be finite and > 0")
        if np.any(self.lower >= self.upper):
            raise ConfigError("optimizer: bounds must have lower < upper")
        if np.any(mu0 < self.lower) or np.any(mu0 > self.upper):
            raise ConfigError("optimizer: initial mean outside the bounds")
        finite = np.isfinite(self.lower) & np.isfinite(self.upper)
        if config.space in ("normalized", "log") and not finite.all():
            raise ConfigError(f"optimizer.space: {config.space} needs finite bounds on every parameter")
        # internal coordinates: x = (θ − offset) / scale; in the "log" space, a parameter with a
        # positive lower bound is mapped by x = ln(θ / lower) / ln(upper / lower) instead (its
        # bounds to [0, 1], equal ratios to equal distances), the others as in "normalized"
        self._log = np.zeros(d, dtype=bool)
        if config.space in ("normalized", "log"):
            self.offset, self.scale = self.lower.copy(), self.upper - self.lower
            if config.space == "log":
                self._log = self.lower > 0
                self._lnlo = np.log(np.where(self._log, self.lower, 1.0))
                self._lnw = np.log(np.where(self._log, self.upper / np.where(self._log, self.lower, 1.0), np.e))
        else:
            self.offset, self.scale = np.zeros(d), np.ones(d)
        rng_range = np.where(finite, (self.upper - self.lower) / self.scale, np.abs(sigma0 / self.scale) * 10.0)
        self.sigma_floor = config.sigma_min * rng_range
        self.sigma_ceiling = config.sigma_max * rng_range
        if config.sigma_init is not None and not finite.all():
            raise ConfigError("optimizer.sigma_init: needs finite bounds on every parameter")
        self._range = rng_range  # each parameter's bound range in internal units (1 when normalized or log)
        self._mu0, self._sigma0 = mu0, sigma0

    # --- coordinates
    def _to_x(self, theta):
        x = (theta - self.offset) / self.scale
        if self._log.any():
            x = np.where(self._log, (np.log(np.maximum(theta, 1e-300)) - self._lnlo) / self._lnw, x)
        return x

    def _to_theta(self, x):
        theta = x * self.scale + self.offset
        if self._log.any():
            theta = np.where(self._log, np.exp(self._lnlo + x * self._lnw), theta)
        return theta

    def _dtheta_dx(self, x):
        """dθ/dx at x: the scale between σ in parameter units and in internal units."""
        if self._log.any():
            return np.where(self._log, self._to_theta(x) * self._lnw, self.scale)
        return self.scale

    @property
    def _xlo(self):
        return self._to_x(self.lower) if self.config.sampling == "truncated" else np.full_like(self.lower, -np.inf)

    @property
    def _xhi(self):
        return self._to_x(self.upper) if self.config.sampling == "truncated" else np.full_like(self.upper, np.inf)

    @property
    def popsize(self) -> int:
        return self.config.popsize

    def state_to_dict(self, state: PGPEState) -> dict[str, Any]:
        return state.to_dict()

    def state_from_dict(self, data: dict[str, Any]) -> PGPEState:
        state = PGPEState.from_dict(data)
        d = self.lower.size
        for k in ("mu", "sigma", "m", "v"):
            a = getattr(state, k, None)
            if a is not None and np.shape(a) != (d,):
                raise ValueError(f"{k}: expected {d} values, got shape {np.shape(a)}")
        return state

    def init(self, key: np.random.Generator | None = None) -> PGPEState:
        """The initial μ and σ (no random draw: ``key`` is unused)."""
        if self.config.sigma_init is not None:
            s0 = self.config.sigma_init * self._range
        else:  # the given σ, in internal units (the log space: through dx/dθ at the initial mean)
            s0 = self._sigma0 / self._dtheta_dx(self._to_x(self._mu0))
        sigma = np.clip(s0, self.sigma_floor, self.sigma_ceiling)
        return PGPEState(mu=self._to_x(self._mu0), sigma=sigma)

    def mean(self, state: PGPEState) -> np.ndarray:
        """Current mean μ in parameter units."""
        return np.clip(self._to_theta(state.mu), self.lower, self.upper)

    def std(self, state: PGPEState) -> np.ndarray:
        """Current standard deviation σ in parameter units (in the log space: σ times dθ/dx at μ)."""
        return state.sigma * self._dtheta_dx(state.mu)

    # --- ask / tell
    def ask(self, state: PGPEState, key: np.random.Generator) -> tuple[np.ndarray, PGPEState]:
        """A batch of ``popsize`` parameter vectors (popsize, d), in parameter units, drawn from
        ``key``; the state is unchanged (tell recovers the samples from the batch)."""
        c = self.config
        mu, sigma = state.mu, state.sigma
        lo, hi = self._xlo, self._xhi
        if c.symmetric:
            x = self._symmetric_pairs(key, mu, sigma, lo, hi)
        else:
            x = truncnorm.sample(key, mu, sigma, lo, hi, (c.popsize, mu.size))
        return np.clip(self._to_theta(x), self.lower, self.upper), state

    def _truncation(self, state: PGPEState) -> tuple[np.ndarray, np.ndarray]:
        """The bounds each coordinate's sample was truncated to at ``state`` (internal units):
        the box, or for symmetric sampling the pair's room around μ where it was paired."""
        lo, hi = self._xlo, self._xhi
        if not self.config.symmetric:
            return lo, hi
        room = np.minimum(state.mu - lo, hi - state.mu)
        paired = room >= MIN_PAIR_ROOM * state.sigma
        return np.where(paired, state.mu - room, lo), np.where(paired, state.mu + room, hi)

    def _symmetric_pairs(self, rng, mu, sigma, lo, hi):
        """Pairs μ ± ε, each ε truncated to ±(room to the nearest bound) so both stay inside.

        A coordinate with less room than ``MIN_PAIR_ROOM`` σ (a mean on or next to a bound) has
        no pair that explores it: there both members are drawn independently from the Gaussian
        truncated to the whole box, so exploration stays alive and no sample is degenerate."""
        c = self.config
        k = c.popsize // 2
        room = np.minimum(mu - lo, hi - mu)
        paired = room >= MIN_PAIR_ROOM * sigma
        half = np.where(paired, room, 1.0)
        eps = truncnorm.sample(rng, 0.0, sigma, -half, half, (k, mu.size))
        x = np.empty((c.popsize, mu.size))
        x[0::2] = mu + eps
        x[1::2] = mu - eps
        if not paired.all():
            free = ~paired
            x[:, free] = truncnorm.sample(rng, mu[free], sigma[free], lo[free], hi[free], (c.popsize, int(free.sum())))
        return x

    def _shape(self, rewards: np.ndarray) -> np.ndarray:
        if self.config.fitness_shaping == "centered-rank":
            ranks = np.empty(rewards.size)
            ranks[np.argsort(rewards, kind="stable")] = np.arange(rewards.size)
            return ranks / (rewards.size - 1) - 0.5
        if self.config.fitness_shaping == "utility":
            # NES utilities (Wierstra et al. 2014): log-decreasing weights on the better half,
            # a constant on the worse half (its order, often noise among failed rollouts, is
            # ignored), centred to sum 0; times λ, so that with natural eligibilities
            # alpha_mu = 1 is SNES's mean step and alpha_sigma its η_σ/2 (Schaul et al. 2011)
            lam = rewards.size
            k = np.arange(1, lam + 1)
            u = np.maximum(0.0, np.log(lam / 2 + 1) - np.log(k))
            u = u / u.sum() - 1.0 / lam
            out = np.empty(lam)
            out[np.argsort(-rewards, kind="stable")] = u
            return out * lam
        if self.config.fitness_shaping == "standardized":
            sd = rewards.std()
            return (rewards - rewards.mean()) / sd if sd > 0 else np.zeros_like(rewards)
        return rewards

    def gradients(self, state: PGPEState, theta: np.ndarray, rewards: np.ndarray) -> dict[str, np.ndarray]:
        """Eligibilities, baseline and the gradient estimates of eq. 3.7 for the batch ``theta``
        (parameter units) asked at ``state``."""
        c = self.config
        theta, rewards = checked_batch(theta, rewards, self.lower.size)
        x = self._to_x(theta)
        r = self._shape(rewards)
        if not np.all(np.isfinite(r)):
            raise ValueError("optimizer: the shaped rewards are not finite")
        plo, phi = self._truncation(state)
        g_mu, g_sigma = truncnorm.eligibility(x, state.mu, state.sigma, np.broadcast_to(plo, x.shape), np.broadcast_to(phi, x.shape))
        if c.eligibility == "natural":
            s2 = state.sigma**2
            g_mu, g_sigma = g_mu * s2, g_sigma * s2
        g = np.concatenate([g_mu, g_sigma], axis=1)
        if c.baseline == "optimal":
            w = np.sum(g**2, axis=1)
            b = np.full(g.shape[1], np.sum(r * w) / np.sum(w) if np.sum(w) > 0 else r.mean())
        elif c.baseline == "optimal-per-component":
            w = g**2
            den = w.sum(axis=0)
            b = np.where(den > 0, (r[:, None] * w).sum(axis=0) / np.where(den > 0, den, 1.0), r.mean())
        elif c.baseline == "mean":
            b = np.full(g.shape[1], r.mean())
        else:
            b = np.zeros(g.shape[1])
        grad = np.mean(g * (r[:, None] - b[None, :]), axis=0)
        d = x.shape[1]
        return {"grad_mu": grad[:d], "grad_sigma": grad[d:], "baseline": b, "shaped": r}

    def tell(self, state: PGPEState, x: np.ndarray, f: np.ndarray) -> PGPEState:
        """μ and σ updated from the rewards ``f`` of the batch ``x`` asked at ``state`` (eq. 3.14–3.15)."""
        return self.step(state, x, f)[0]

    def step(self, state: PGPEState, x: np.ndarray, f: np.ndarray) -> tuple[PGPEState, dict[str, float]]:
        """(:meth:`tell`'s state, diagnostics: the baseline, the gradients' and the step's norms)."""
        c = self.config
        gr = self.gradients(state, x, f)
        g_mu, g_sigma = gr["grad_mu"], gr["grad_sigma"]
        t = state.episode + 1
        step, m, v = ascent_step(c.step_rule(), g_mu, state.m, state.v, t)
        lo, hi = self._to_x(self.lower), self._to_x(self.upper)
        mu = np.clip(state.mu + step, lo, hi)
        sigma = state.sigma + c.alpha_sigma * g_sigma
        if c.sigma_max_change is not None:
            sigma = np.clip(sigma, state.sigma * (1 - c.sigma_max_change), state.sigma * (1 + c.sigma_max_change))
        sigma = np.clip(sigma, self.sigma_floor, self.sigma_ceiling)
        new = PGPEState(mu=mu, sigma=sigma, episode=t, m=m, v=v)
        info = {"baseline": float(np.mean(gr["baseline"])), "grad_mu_norm": float(np.linalg.norm(g_mu)),
                "grad_sigma_norm": float(np.linalg.norm(g_sigma)), "step_norm": float(np.linalg.norm(step))}
        return new, info

    def optimize(self, f, episodes: int, seed: int = 0) -> tuple[PGPEState, list[float]]:
        """Maximise ``f`` (batch (popsize, d) → rewards (popsize,)) for ``episodes`` updates;
        returns the final state and the mean reward of each batch."""
        key = np.random.Generator(np.random.PCG64(seed))
        state = self.init(key)
        history = []
        for _ in range(episodes):
            X, state = self.ask(state, key)
            r = np.asarray(f(X), dtype=float)
            history.append(float(r.mean()))
            state = self.tell(state, X, r)
        return state, history
