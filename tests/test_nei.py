"""Noisy expected improvement (mubot.optim.gp.Fantasies, Letham et al. 2019) against its
definition and its noise-free limit, and BO with ``acquisition = "nei"`` on a noisy problem.

NEI(x) = E[max(f(x) − max_j f(x_j), 0)] over the joint posterior of the latent reward at x and at
the observed points x_j: the fantasies compute it by conditioning on draws at the x_j; here it is
estimated independently by drawing (f(x), f(x_1), …, f(x_n)) jointly from the posterior."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

pytest.importorskip("sklearn", reason='the optional extra: pip install "mubot[bo]"')

from mubot.optim import build_optimizer, new_key, optimizer_config  # noqa: E402
from mubot.optim.gp import Fantasies, Posterior  # noqa: E402

from .conftest import run_optimizer  # noqa: E402
from .test_bo import FAST, quadratic  # noqa: E402


def _posterior(noise: float) -> Posterior:
    rng = np.random.default_rng(3)
    X = rng.random((12, 2))
    X[5] = X[2]  # a replicate: one latent value, two measurements
    z = np.sin(4 * X[:, 0]) + X[:, 1] + np.sqrt(noise) * rng.standard_normal(12)
    return Posterior(X, z, signal=1.0, lengths=np.array([0.3, 0.5]), noise=noise)


def test_nei_is_the_expected_improvement_over_the_joint_posterior():
    post = _posterior(0.05)
    V = np.array([[0.2, 0.9], [0.4, 0.99], [0.3, 0.6], [0.6, 0.95]])  # NEI 0.02-0.08: Monte Carlo errors < 1 %
    nei = np.exp(Fantasies.draw(post, 20000, np.random.default_rng(0)).log_nei(V))
    rng = np.random.default_rng(1)
    for v, got in zip(V, nei):
        mu, cov = post.joint(np.vstack([v[None], post.X]))
        f = rng.multivariate_normal(mu, cov, size=200000, method="eigh")
        want = np.mean(np.maximum(f[:, 0] - f[:, 1:].max(axis=1), 0.0))
        assert got == pytest.approx(want, rel=0.03), v


def test_without_noise_nei_is_ei_over_the_best_observation():
    post = _posterior(1e-10)
    V = np.array([[0.2, 0.9], [0.8, 0.8], [0.5, 0.1]])
    nei = np.exp(Fantasies.draw(post, 64, np.random.default_rng(0)).log_nei(V))
    m, s = post.predict(V)
    best = post.z.max()
    ei = (m - best) * norm.cdf((m - best) / s) + s * norm.pdf((m - best) / s)
    np.testing.assert_allclose(nei, ei, rtol=2e-3)  # the fantasies' jitter


def test_a_point_joined_to_the_fantasies_is_worth_little_a_second_time():
    post = _posterior(0.05)
    fant = Fantasies.draw(post, 256, np.random.default_rng(0))
    u = np.array([0.2, 0.9])
    before = fant.log_nei(u[None])[0]
    after = fant.extend(u, np.random.default_rng(1).standard_normal(256)).log_nei(u[None])[0]
    assert after < before - 3  # e^3 = 20 times less: its fantasy value is known now


def _make(table):
    name, cfg = optimizer_config({"name": "bo", **FAST, "acquisition": "nei", **table})
    return build_optimizer(name, cfg, np.full(6, 0.5), np.full(6, 0.2), np.zeros(6), np.ones(6))


def test_bo_with_nei_finds_a_noisy_optimum_and_its_batches_spread():
    rng = np.random.default_rng(1)
    opt = _make({"rollouts": 5, "samples": 32})
    st, X = run_optimizer(opt, lambda X: quadratic(X) + 0.05 * rng.standard_normal(X.shape[0]), 12)
    assert quadratic(opt.mean(st)[None])[0] > -0.05  # the start scores −0.36
    last = X[-5:]
    gaps = np.linalg.norm(last[:, None] - last[None], axis=-1)[np.triu_indices(5, 1)]
    assert gaps.min() > 1e-3  # the fantasies keep a batch's points apart


def test_nei_resumes_bit_for_bit():
    opt = _make({"rollouts": 3, "initial": 4, "samples": 16})
    a, Xa = run_optimizer(opt, lambda X: quadratic(X) + 0.01 * np.sin(40 * X[:, 0]), 6)
    b, Xb = run_optimizer(opt, lambda X: quadratic(X) + 0.01 * np.sin(40 * X[:, 0]), 6, checkpoint_at=3)
    assert np.array_equal(Xa, Xb) and np.array_equal(opt.mean(a), opt.mean(b))
    c, Xc = _make({"rollouts": 3, "initial": 4, "samples": 16}), None
    X1, _ = c.ask(a, new_key(5))
    X2, _ = c.ask(a, new_key(5))
    assert np.array_equal(X1, X2)  # the fantasies are drawn from the key alone
