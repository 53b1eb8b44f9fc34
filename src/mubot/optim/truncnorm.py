"""Gaussians truncated to [a, b]: density (eq. 3.12), sampling, and the characteristic
eligibilities ∇_μ, ∇_σ log p_TG of eq. 3.10–3.11."""

from __future__ import annotations

import numpy as np
from scipy import special, stats

__all__ = ["pdf", "sample", "eligibility"]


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
    """Draws from the truncated Gaussian by inversion of its CDF (SciPy's tail-accurate ppf)."""
    mu, sigma, a, b = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (mu, sigma, a, b)))
    u = rng.random(size)
    return stats.truncnorm.ppf(u, (a - mu) / sigma, (b - mu) / sigma, loc=mu, scale=sigma)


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

