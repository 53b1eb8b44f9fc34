"""Gaussians truncated to [a, b]: density (eq. 3.12), sampling, and the characteristic
eligibilities ∇_μ, ∇_σ log p_TG of eq. 3.10–3.11."""

from __future__ import annotations

import numpy as np
from scipy import special

__all__ = ["pdf", "sample", "eligibility", "ppf"]


def _z(a, b, mu, sigma):
    alpha = (a - mu) / sigma
    beta = (b - mu) / sigma
    # Z = Φ(β) − Φ(α), computed on the side of the mean where it does not cancel
    upper = alpha > 0
    Z = np.where(upper, special.ndtr(-alpha) - special.ndtr(-beta), special.ndtr(beta) - special.ndtr(alpha))
    return alpha, beta, Z


def pdf(x, mu, sigma, a, b):
    """p_TG(x | μ, σ, a, b) (eq. 3.12): 0 outside [a, b]."""
    _, _, Z = _z(a, b, mu, sigma)
    g = np.exp(-0.5 * ((x - mu) / sigma) ** 2) / (np.sqrt(2 * np.pi) * sigma)
    return np.where((x >= a) & (x <= b), g / Z, 0.0)


def sample(rng: np.random.Generator, mu, sigma, a, b, size) -> np.ndarray:
    """Draws from the truncated Gaussian by inversion of its CDF (:func:`ppf`)."""
    mu, sigma, a, b = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (mu, sigma, a, b)))
    u = rng.random(size)
    return ppf(u, (a - mu) / sigma, (b - mu) / sigma, mu, sigma)


def _log_sum(log_p, log_q):
    return special.logsumexp([log_p, log_q], axis=0)


def _log_diff(log_p, log_q):  # log(p − q), as −exp(x) = exp(x + πi)
    return special.logsumexp([log_p, log_q + np.pi * 1j], axis=0)


def _log_gauss_mass(a, b):
    """log(Φ(b) − Φ(a)), worked in the left tail (by symmetry) where it does not cancel."""
    left = b <= 0
    right = a > 0
    central = ~(left | right)
    out = np.full_like(a, fill_value=np.nan, dtype=np.complex128)
    if a[left].size:
        out[left] = _log_diff(special.log_ndtr(b[left]), special.log_ndtr(a[left]))
    if a[right].size:
        out[right] = _log_diff(special.log_ndtr(-a[right]), special.log_ndtr(-b[right]))
    if a[central].size:
        out[central] = special.log1p(-special.ndtr(a[central]) - special.ndtr(-b[central]))
    return np.real(out)


def _ppf_standard(q, a, b):
    """Inverse CDF of N(0, 1) truncated to [a, b] at 0 < q < 1, in log space from the nearer tail."""
    left = a < 0
    right = ~left
    out = np.empty_like(q)
    if q[left].size:
        ql, al, bl = q[left], a[left], b[left]
        out[left] = special.ndtri_exp(_log_sum(special.log_ndtr(al), np.log(ql) + _log_gauss_mass(al, bl)))
    if q[right].size:
        qr, ar, br = q[right], a[right], b[right]
        out[right] = -special.ndtri_exp(_log_sum(special.log_ndtr(-br), np.log1p(-qr) + _log_gauss_mass(ar, br)))
    return out


def ppf(q, a, b, loc, scale) -> np.ndarray:
    """Quantile at q of N(loc, scale²) truncated to [loc + a·scale, loc + b·scale] (a, b standard).

    The operations of ``scipy.stats.truncnorm.ppf`` (SciPy 1.17: tail-accurate, in log space),
    written with ``scipy.special`` alone so that a training does not import ``scipy.stats``
    (about a second); tests/test_pgpe.py checks it is that function's value to the bit. NaN
    where a ≥ b, scale ≤ 0 or q outside [0, 1]."""
    q, a, b, loc, scale = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (q, a, b, loc, scale)))
    ok = (a < b) & (scale > 0) & (loc == loc)
    inner = ok & (0 < q) & (q < 1)
    out = np.full(q.shape, np.nan)
    at0 = ok & (q == 0)
    at1 = ok & (q == 1)
    out[at0] = (a * scale + loc)[at0]
    out[at1] = (b * scale + loc)[at1]
    if np.any(inner):
        out[inner] = _ppf_standard(q[inner], a[inner], b[inner]) * scale[inner] + loc[inner]
    return out


def eligibility(theta, mu, sigma, a, b):
    """(∇_μ log p_TG, ∇_σ log p_TG) at θ (eq. 3.10–3.11):

    ∇_μ = (θ − μ)/σ² + p_TG(b) − p_TG(a),
    ∇_σ = ((θ − μ)² − σ²)/σ³ + (p_TG(b)(b − μ) − p_TG(a)(a − μ))/σ."""
    alpha, beta, Z = _z(a, b, mu, sigma)
    inv = 1.0 / (np.sqrt(2 * np.pi) * sigma * Z)
    pb = np.where(np.isfinite(beta), np.exp(-0.5 * np.where(np.isfinite(beta), beta, 0.0) ** 2) * inv, 0.0)
    pa = np.where(np.isfinite(alpha), np.exp(-0.5 * np.where(np.isfinite(alpha), alpha, 0.0) ** 2) * inv, 0.0)
    d = theta - mu
    bm = np.where(np.isfinite(b), b - mu, 0.0)
    am = np.where(np.isfinite(a), a - mu, 0.0)
    g_mu = d / sigma**2 + pb - pa
    g_sigma = (d**2 - sigma**2) / sigma**3 + (pb * bm - pa * am) / sigma
    return g_mu, g_sigma

