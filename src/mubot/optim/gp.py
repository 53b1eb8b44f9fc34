"""The Gaussian-process posterior Bayesian optimisation works with (:mod:`.bo`), and the
acquisitions computed from it: log expected improvement over a fixed bar and log *noisy* expected
improvement (Letham et al. 2019), which integrates over what the noise-free rewards at the
observed points may be instead of trusting any one of them.

All in the GP's units: inputs in the unit cube, rewards warped and standardised (dimensionless).
The kernel is Matérn-5/2 with one length scale per input (ARD) times a signal variance; the
observations carry white noise of a fitted variance."""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import cho_solve, cholesky, solve_triangular
from scipy.optimize import minimize
from scipy.special import erfcx, log_ndtr, logsumexp

__all__ = ["Posterior", "Fantasies", "log_h", "map_optimizer"]

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
#: relative jitter on the diagonal of a noise-free kernel matrix (the fantasies' conditioning)
FANTASY_JITTER = 1e-6


#: the noise variance's prior (standardised units²): log σ_n² ~ Normal(−4, 1), BoTorch's default
NOISE_PRIOR = (-4.0, 1.0)


def length_prior(d: int) -> tuple[float, float]:
    """(mean, standard deviation) of each log length scale's normal prior in ``d`` dimensions (the
    unit cube): √2 + ln(d)/2 and √3, the dimension-scaled prior of Hvarfner et al. (2024, "Vanilla
    Bayesian optimization performs great in high dimensions"), BoTorch's default."""
    return math.sqrt(2.0) + 0.5 * math.log(d), math.sqrt(3.0)


def map_optimizer(d: int, noise_fitted: bool):
    """A scikit-learn ``optimizer`` for a kernel signal × Matérn(ℓ_1..ℓ_d) + white noise whose
    hyper-parameters θ (logs: signal, ℓ, noise) maximise the marginal likelihood plus the log
    priors above (maximum a posteriori): with a few dozen noisy rewards the likelihood alone may
    explain the noise by length scales at their lower bound and no noise, the priors keep the
    length scales long and the noise fitted unless the data insist (the signal's prior is flat)."""
    loc, scale = length_prior(d)
    mean = np.full(1 + d + int(noise_fitted), loc)
    sd = np.full(mean.size, scale)
    weight = np.ones(mean.size)
    weight[0] = 0.0  # the signal variance: no prior
    if noise_fitted:
        mean[-1], sd[-1] = NOISE_PRIOR

    def optimizer(obj_func, initial_theta, bounds):
        def f(theta):
            value, grad = obj_func(theta, eval_gradient=True)  # −log marginal likelihood and its gradient
            r = weight * (theta - mean) / sd**2
            return value + 0.5 * float(np.sum(r * (theta - mean))), grad + r

        res = minimize(f, initial_theta, jac=True, method="L-BFGS-B", bounds=bounds)
        return res.x, float(res.fun)

    return optimizer


class Posterior:
    """A GP posterior with a Matérn-5/2 ARD kernel at fixed hyper-parameters (scikit-learn's
    kernel, evaluated here: its ``predict`` costs ~0.2 ms a call in input checks, and the
    acquisition's maximisation makes thousands of calls)."""

    def __init__(self, X: np.ndarray, z: np.ndarray, signal: float, lengths: np.ndarray, noise: float):
        self.X, self.z, self.signal, self.lengths, self.noise = X, z, signal, lengths, noise
        K = self.k(X, X) + (noise + 1e-10) * np.eye(X.shape[0])
        self.L = cholesky(K, lower=True)
        self.alpha = cho_solve((self.L, True), z)

    def k(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """The kernel matrix k(A, B) (len(A), len(B))."""
        diff = (A[:, None, :] - B[None, :, :]) / self.lengths
        r = math.sqrt(5.0) * np.sqrt(np.sum(diff * diff, axis=-1))
        return self.signal * (1.0 + r + r * r / 3.0) * np.exp(-r)

    def mean(self, U: np.ndarray) -> np.ndarray:
        return self.k(U, self.X) @ self.alpha

    def predict(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mean, standard deviation of the latent function) at U (m, d)."""
        Ks = self.k(U, self.X)
        v = solve_triangular(self.L, Ks.T, lower=True)
        var = self.signal - np.sum(v * v, axis=0)
        return Ks @ self.alpha, np.sqrt(np.maximum(var, 1e-18))

    def joint(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mean (m,), covariance (m, m)) of the latent function at U, jointly."""
        Ks = self.k(U, self.X)
        v = solve_triangular(self.L, Ks.T, lower=True)
        return Ks @ self.alpha, self.k(U, U) - v.T @ v

    def believe(self, u: np.ndarray, value: float) -> "Posterior":
        """The posterior with u observed at ``value`` (the Kriging believer's fantasy)."""
        return Posterior(np.vstack([self.X, u[None]]), np.append(self.z, value), self.signal, self.lengths, self.noise)


class Fantasies:
    """Noisy expected improvement by quasi-Monte Carlo over fantasies (Letham et al. 2019, eq. 6):
    ``S`` joint draws f_s of the latent reward at the distinct observed points from the posterior;
    for each, the GP conditioned on f_s without noise gives an analytic EI over the bar max f_s;
    NEI(x) = (1/S) Σ_s EI_s(x). No measurement sets the bar: a lucky rollout is one draw's value
    among many. A batch is chosen greedily: each chosen point joins every fantasy at a draw from
    that fantasy's own posterior there (the joint fantasy of sequential q-NEI), so the next point
    is scored as if the first had been measured, without knowing its value."""

    def __init__(self, post: Posterior, U: np.ndarray, F: np.ndarray):
        self.post, self.U, self.F = post, U, F  # distinct points (m, d), their fantasy values (m, S)
        K = post.k(U, U)
        for jitter in (FANTASY_JITTER, 1e-4, 1e-2):  # points a hair apart: the conditioning is noise-free
            try:
                self.L = cholesky(K + jitter * post.signal * np.eye(U.shape[0]), lower=True)
                break
            except np.linalg.LinAlgError:
                continue
        else:
            raise np.linalg.LinAlgError("the fantasies' kernel matrix is not positive definite even with a 1 % jitter")
        self.alpha = cho_solve((self.L, True), F)
        self.best = F.max(axis=0)  # (S,)

    @classmethod
    def draw(cls, post: Posterior, samples: int, rng: np.random.Generator) -> "Fantasies":
        """``samples`` fantasies at the distinct observed points of ``post`` (replicates merged: a
        point measured twice has one latent value), drawn from ``rng``."""
        U = _distinct(post.X)
        mu, cov = post.joint(U)
        return cls(post, U, mu[:, None] + _psd_cholesky(cov) @ rng.standard_normal((U.shape[0], samples)))

    def log_nei(self, V: np.ndarray, xi: float = 0.0) -> np.ndarray:
        """log NEI at V (p, d), standardised reward units."""
        Ks = self.post.k(V, self.U)
        m = Ks @ self.alpha  # (p, S)
        v = solve_triangular(self.L, Ks.T, lower=True)
        s = np.sqrt(np.maximum(self.post.signal - np.sum(v * v, axis=0), 1e-18))[:, None]
        log_ei = log_h((m - self.best[None, :] - xi) / s) + np.log(s)
        return logsumexp(log_ei, axis=1) - math.log(self.F.shape[1])

    def extend(self, u: np.ndarray, z: np.ndarray) -> "Fantasies":
        """The fantasies with ``u`` (d,) joined, at each fantasy's posterior mean plus its standard
        deviation times ``z`` (S,) normal deviates."""
        Ks = self.post.k(u[None], self.U)
        m = (Ks @ self.alpha)[0]
        v = solve_triangular(self.L, Ks.T, lower=True)
        s = math.sqrt(max(self.post.signal - float(np.sum(v * v)), 0.0))
        return Fantasies(self.post, np.vstack([self.U, u[None]]), np.vstack([self.F, (m + s * z)[None]]))


def _distinct(X: np.ndarray) -> np.ndarray:
    """The rows of X with repeats (within 1e-9) removed, first occurrences in order."""
    keep = []
    for i in range(X.shape[0]):
        if not any(np.all(np.abs(X[i] - X[j]) <= 1e-9) for j in keep):
            keep.append(i)
    return X[keep]


def _psd_cholesky(C: np.ndarray) -> np.ndarray:
    """A lower factor L with L Lᵀ ≈ C for a covariance that rounding may leave slightly indefinite:
    Cholesky with a growing jitter, the eigen-decomposition (negative eigenvalues zeroed) if that fails."""
    C = 0.5 * (C + C.T)
    scale = max(float(np.max(np.diag(C))), 1e-12)
    for jitter in (1e-10, 1e-8, 1e-6):
        try:
            return cholesky(C + jitter * scale * np.eye(C.shape[0]), lower=True)
        except np.linalg.LinAlgError:
            continue
    w, V = np.linalg.eigh(C)
    return V * np.sqrt(np.maximum(w, 0.0))


def log_h(z: np.ndarray) -> np.ndarray:
    """log(φ(z) + z Φ(z)), the expected improvement of a unit Gaussian over z, without underflow:
    directly for z > −1, else through the scaled complementary error function (Mills ratio)."""
    z = np.asarray(z, dtype=float)
    out = np.empty_like(z)
    hi = z > -1.0
    zh = z[hi]
    out[hi] = np.log(np.exp(-0.5 * zh**2 - _LOG_SQRT_2PI) + zh * np.exp(log_ndtr(zh)))
    zl = z[~hi]
    # φ(z)(1 + z Φ(z)/φ(z)), Φ(z)/φ(z) = √(π/2) erfcx(−z/√2); the bracket stays in (0, 1)
    bracket = 1.0 + zl * math.sqrt(math.pi / 2.0) * erfcx(-zl / math.sqrt(2.0))
    out[~hi] = -0.5 * zl**2 - _LOG_SQRT_2PI + np.log(np.maximum(bracket, 1e-300))
    return out
