"""PGPE: truncated-Gaussian eligibilities against SciPy, sampling, baselines, benchmark problems,
determinism and the σ safeguards."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from mubot.errors import ConfigError
from mubot.optim import PGPE, PGPEConfig, PGPEState, key_from_dict, key_to_dict, new_key
from mubot.optim import truncnorm as tn

CASES = [  # (θ, μ, σ, a, b)
    (0.3, 0.1, 0.5, -1.0, 1.0),
    (0.012, 0.02, 0.005, 0.005, 0.2),  # τ1 of Table 4-1 near its lower bound
    (2.9, 2.5, 0.625, 0.5, 10.0),
    (-0.5, 0.2, 0.3, -np.inf, 0.6),  # one-sided
    (4.0, 3.0, 1.0, 2.9, 4.1),  # narrow, mean near an edge
]


@pytest.mark.parametrize("theta, mu, sigma, a, b", CASES)
def test_eligibilities_equal_finite_differences_of_scipy_logpdf(theta, mu, sigma, a, b):
    """eq. 3.10–3.11 against central differences of scipy.stats.truncnorm.logpdf in μ and σ."""

    def logp(m, s):
        return stats.truncnorm.logpdf(theta, (a - m) / s, (b - m) / s, loc=m, scale=s)

    h_mu, h_s = 1e-6 * sigma, 1e-6 * sigma
    fd_mu = (logp(mu + h_mu, sigma) - logp(mu - h_mu, sigma)) / (2 * h_mu)
    fd_s = (logp(mu, sigma + h_s) - logp(mu, sigma - h_s)) / (2 * h_s)
    g_mu, g_s = tn.eligibility(np.float64(theta), mu, sigma, a, b)
    assert g_mu == pytest.approx(fd_mu, rel=1e-6, abs=1e-6 / sigma)
    assert g_s == pytest.approx(fd_s, rel=1e-6, abs=1e-6 / sigma)
    # and the density itself (eq. 3.12)
    assert tn.pdf(theta, mu, sigma, a, b) == pytest.approx(stats.truncnorm.pdf(theta, (a - mu) / sigma, (b - mu) / sigma, loc=mu, scale=sigma), rel=1e-12)


@pytest.mark.parametrize("mu, sigma, a, b", [(0.0, 1.0, -0.5, 2.0), (0.02, 0.005, 0.005, 0.2), (5.0, 1.0, 0.0, 1.0)])
def test_truncated_samples_follow_scipy_truncnorm(mu, sigma, a, b):
    rng = np.random.default_rng(7)
    x = tn.sample(rng, mu, sigma, a, b, 4000)
    assert x.min() >= a and x.max() <= b
    ks = stats.kstest(x, stats.truncnorm((a - mu) / sigma, (b - mu) / sigma, loc=mu, scale=sigma).cdf)
    assert ks.pvalue > 0.01


def test_ppf_is_scipy_truncnorm_ppf_to_the_bit():
    # the port keeps trainings' samples, and so their numbers, those of scipy.stats: tails, one
    # infinite bound, narrow intervals far from the mean, q = 0, and a bad interval (NaN)
    rng = np.random.default_rng(3)
    n = 20000
    mu = rng.normal(0, 3, n)
    sigma = np.exp(rng.normal(-1, 1.5, n))
    lo = mu - np.abs(rng.normal(0, 4, n)) * sigma * rng.choice([0.01, 1, 10], n) - rng.choice([0, 5], n)
    hi = lo + np.abs(rng.normal(0, 4, n)) * sigma * rng.choice([0.001, 1, 10], n)
    hi[::7], lo[::11], hi[3] = np.inf, -np.inf, lo[3]
    u = rng.random(n)
    u[:5] = 0.0
    a, b = (lo - mu) / sigma, (hi - mu) / sigma
    with np.errstate(invalid="ignore"):
        ref = stats.truncnorm.ppf(u, a, b, loc=mu, scale=sigma)
        got = tn.ppf(u, a, b, mu, sigma)
    assert np.isnan(got[3]) and np.isnan(ref[3])
    np.testing.assert_array_equal(got, ref)


def test_a_training_imports_no_scipy_stats():
    code = "import sys, mubot.train, mubot.cli.main; print('scipy.stats' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_symmetric_pairs_stay_inside_the_bounds_together():
    lo, hi = np.array([0.0, 0.0]), np.array([1.0, 10.0])
    opt = PGPE(PGPEConfig(popsize=400, symmetric=True), np.array([0.9, 5.0]), np.array([0.5, 3.0]), lo, hi)
    X, st = opt.ask(opt.init(), new_key(3))
    plus, minus = X[0::2], X[1::2]
    np.testing.assert_allclose((plus + minus) / 2, np.broadcast_to([0.9, 5.0], plus.shape), atol=1e-12)
    assert np.all(X >= lo) and np.all(X <= hi)
    assert np.abs(plus[:, 0] - 0.9).max() <= 0.1 + 1e-12  # ε truncated to min(μ − a, b − μ)


def test_optimal_baseline_is_eq_3_13():
    opt = PGPE(PGPEConfig(popsize=8, eligibility="vanilla"), np.zeros(3), np.ones(3), -5 * np.ones(3), 5 * np.ones(3))
    X, st = opt.ask(opt.init(), new_key(0))
    r = np.array([3.0, -1.0, 0.5, 2.0, 0.0, 1.0, -2.0, 4.0])
    g_mu, g_s = tn.eligibility(X, np.zeros(3), np.ones(3), -5.0, 5.0)
    g = np.concatenate([g_mu, g_s], axis=1)
    w = (g**2).sum(axis=1)
    b = (r * w).sum() / w.sum()
    out = opt.gradients(st, X, r)
    assert out["baseline"] == pytest.approx(np.full(6, b))
    np.testing.assert_allclose(out["grad_mu"], np.mean(g_mu * (r - b)[:, None], axis=0), rtol=1e-12)
    pc = PGPE(PGPEConfig(popsize=8, eligibility="vanilla", baseline="optimal-per-component"), np.zeros(3), np.ones(3),
              -5 * np.ones(3), 5 * np.ones(3)).gradients(st, X, r)
    np.testing.assert_allclose(pc["baseline"], (r[:, None] * g**2).sum(0) / (g**2).sum(0), rtol=1e-12)


def _sphere(X):
    return -np.sum((X - 1.5) ** 2, axis=1)


def _rosenbrock(X):
    return -np.sum(100 * (X[:, 1:] - X[:, :-1] ** 2) ** 2 + (1 - X[:, :-1]) ** 2, axis=1)


def test_thesis_mode_solves_bounded_sphere_10d():
    """Budget: 1000 episodes × 20 rollouts, thesis-faithful settings (truncated, optimal baseline)."""
    d = 10
    opt = PGPE(PGPEConfig(popsize=20, alpha_mu=0.1, alpha_sigma=0.05), -3 * np.ones(d), 2 * np.ones(d), -5 * np.ones(d), 5 * np.ones(d))
    st, hist = opt.optimize(_sphere, 1000, seed=1)
    assert _sphere(opt.mean(st)[None])[0] > -1e-2
    assert hist[-1] > hist[0]


def test_modern_mode_solves_bounded_rosenbrock_10d():
    """Budget: 4000 episodes × 20 rollouts; symmetric sampling, centered ranks, Adam, σ cap."""
    d = 10
    cfg = PGPEConfig(popsize=20, symmetric=True, fitness_shaping="centered-rank", step="adam", alpha_mu=0.01,
                     alpha_sigma=0.1, space="normalized", sigma_max_change=0.2, baseline="mean")
    opt = PGPE(cfg, -3 * np.ones(d), 2 * np.ones(d), -5 * np.ones(d), 5 * np.ones(d))
    st, _ = opt.optimize(_rosenbrock, 4000, seed=2)
    x = opt.mean(st)
    assert _rosenbrock(x[None])[0] > -0.05
    assert np.abs(x - 1).max() < 0.3


def test_same_seed_same_run_and_checkpoint_round_trip():
    d = 4
    cfg = PGPEConfig(popsize=6, step="clipup", symmetric=True)
    make = lambda: PGPE(cfg, np.zeros(d), np.ones(d), -3 * np.ones(d), 3 * np.ones(d))  # noqa: E731
    a, _ = make().optimize(_sphere, 30, seed=5)
    b, _ = make().optimize(_sphere, 30, seed=5)
    assert np.array_equal(a.mu, b.mu) and np.array_equal(a.sigma, b.sigma)
    # stop after 10, serialise state and key, continue: identical to the uninterrupted run
    opt = make()
    key = new_key(5)
    st = opt.init(key)
    for k in range(30):
        if k == 10:
            import json

            st = PGPEState.from_dict(json.loads(json.dumps(st.to_dict())))
            key = key_from_dict(json.loads(json.dumps(key_to_dict(key))))
        X, st = opt.ask(st, key)
        st = opt.tell(st, X, _sphere(X))
    assert np.array_equal(st.mu, a.mu) and np.array_equal(st.sigma, a.sigma) and np.array_equal(st.m, a.m)


def test_sigma_floor_and_relative_cap():
    d = 3
    cfg = PGPEConfig(popsize=10, alpha_mu=0.0, alpha_sigma=50.0, sigma_min=1e-3, sigma_max_change=0.2)
    opt = PGPE(cfg, np.zeros(d), np.ones(d), -1 * np.ones(d), np.ones(d))
    st, key = opt.init(), new_key(0)
    for _ in range(80):
        prev = st.sigma.copy()
        X, st = opt.ask(st, key)
        # rewards that punish spread: σ is pushed down hard every episode
        st = opt.tell(st, X, -np.sum(X**2, axis=1) * 1e3)
        assert np.all(st.sigma >= 2e-3 - 1e-15)  # floor: 1e-3 × the range 2
        assert np.all(st.sigma >= 0.8 * prev - 1e-15) and np.all(st.sigma <= 1.2 * prev + 1e-15)
    assert st.sigma.max() < 5e-3  # driven down to the floor's order, never below it


@pytest.mark.parametrize(
    "kw, message",
    [
        (dict(popsize=5, symmetric=True), "symmetric sampling needs an even number"),
        (dict(baseline="zero"), "optimizer.baseline: expected one of optimal, optimal-per-component, mean, none"),
        (dict(alpha_mu=-1.0), "optimizer.alpha_mu: must be >= 0"),
        (dict(sigma_max_change=1.5), "optimizer.sigma_max_change: must be <= 1"),
        (dict(step="rmsprop"), "optimizer.step: expected one of sgd, clipup, adam"),
    ],
)
def test_bad_optimizer_settings(kw, message):
    with pytest.raises(ConfigError, match=message):
        PGPEConfig(**kw)
    with pytest.raises(ConfigError, match="initial mean outside the bounds"):
        PGPE(PGPEConfig(), np.array([2.0]), np.array([1.0]), np.array([0.0]), np.array([1.0]))


@pytest.mark.parametrize("side", ["lower", "upper"])
def test_symmetric_sampling_with_a_mean_on_each_bound(side):
    """A mean sitting on a bound (the symmetric half-width min(μ − a, b − μ) is 0): every sample
    stays finite and inside the box, the coordinate on the bound keeps exploring, and the
    update stays finite."""
    lo, hi = np.array([0.0, -1.0, 2.0]), np.array([1.0, 1.0, 5.0])
    mu = np.where(np.arange(3) == 0, lo if side == "lower" else hi, (lo + hi) / 2)
    mu[2] = lo[2] if side == "lower" else hi[2]
    opt = PGPE(PGPEConfig(popsize=40, symmetric=True), mu, np.array([0.2, 0.3, 0.5]), lo, hi)
    st, key = opt.init(), new_key(11)
    for _ in range(5):
        centre = opt.mean(st)
        X, st = opt.ask(st, key)
        assert np.all(np.isfinite(X)) and np.all(X >= lo) and np.all(X <= hi)
        assert X[:, 0].std() > 0.05 and X[:, 2].std() > 0.1  # exploration stays alive on the bound
        np.testing.assert_allclose((X[0::2, 1] + X[1::2, 1]) / 2, centre[1], atol=1e-12)  # the free coordinate stays paired
        st = opt.tell(st, X, -np.sum((X - mu) ** 2, axis=1))
        assert np.all(np.isfinite(st.mu)) and np.all(np.isfinite(st.sigma))


def test_utility_shaping_is_nes_weights_times_popsize():
    """NES utilities: log-decreasing on the better half, one constant on the worse half (its
    order ignored), summing to 0; invariant to any increasing transform of the rewards."""
    opt = PGPE(PGPEConfig(popsize=10, fitness_shaping="utility"), np.zeros(2), np.ones(2), -np.ones(2), np.ones(2))
    r = np.array([0.3, -5.0, 2.0, 0.0, 1e-9, 7.0, -1.0, 0.5, 0.1, -0.2])
    u = opt._shape(r)
    assert abs(u.sum()) < 1e-12
    order = np.argsort(-r)
    assert np.all(np.diff(u[order][:5]) < 0)  # strictly decreasing over the better half
    np.testing.assert_allclose(u[order][5:], -1.0)  # the worse half: -1/λ × λ, whatever its order
    lam, k = 10, np.arange(1, 6)
    w = np.log(lam / 2 + 1) - np.log(k)
    np.testing.assert_allclose(u[order][:5], lam * (w / w.sum() - 1 / lam))
    np.testing.assert_allclose(opt._shape(np.exp(r) * 100 - 3), u)


def test_log_space_maps_bounds_to_unit_interval_and_keeps_samples_inside():
    lo, hi = np.array([0.005, 0.5, 0.0]), np.array([0.2, 10.0, 30.0])
    mu0 = np.array([0.02, 2.5, 12.0])
    opt = PGPE(PGPEConfig(space="log", sigma_init=0.2), mu0, 0.25 * mu0, lo, hi)
    np.testing.assert_allclose(opt._to_x(lo), 0.0, atol=1e-15)
    np.testing.assert_allclose(opt._to_x(hi), 1.0)
    np.testing.assert_allclose(opt._to_x(mu0), [np.log(4) / np.log(40), np.log(5) / np.log(20), 0.4])
    np.testing.assert_allclose(opt._to_theta(opt._to_x(mu0)), mu0)
    st = opt.init()
    np.testing.assert_allclose(st.sigma, 0.2)  # sigma_init: a fraction of each (log-)range
    np.testing.assert_allclose(opt.mean(st), mu0)
    X, st = opt.ask(st, new_key(0))
    assert np.all(X >= lo) and np.all(X <= hi)
    # without sigma_init the given σ is carried through dx/dθ at the mean
    st = PGPE(PGPEConfig(space="log"), mu0, 0.25 * mu0, lo, hi).init()
    np.testing.assert_allclose(st.sigma, [0.25 / np.log(40), 0.25 / np.log(20), 3.0 / 30.0])


def test_snes_like_mode_solves_bounded_rosenbrock_10d():
    """Budget: 6000 episodes × 15 rollouts. Utilities, natural-gradient steps (α_μ = 1), a σ
    start relative to the range: the settings of the ``pgpe`` training preset, on a curved valley
    (a diagonal Gaussian crawls along it: at 3000 episodes the mean is still 0.6 from the optimum)."""
    d = 10
    cfg = PGPEConfig(popsize=15, fitness_shaping="utility", baseline="mean", alpha_mu=1.0, alpha_sigma=0.2,
                     space="normalized", sigma_init=0.2, sigma_max_change=0.2)
    opt = PGPE(cfg, -3 * np.ones(d), 2 * np.ones(d), -5 * np.ones(d), 5 * np.ones(d))
    st, _ = opt.optimize(_rosenbrock, 6000, seed=2)
    x = opt.mean(st)
    assert _rosenbrock(x[None])[0] > -0.05
    assert np.abs(x - 1).max() < 0.3
