"""Every optimiser behind the seam: functions with known optima (sphere, Rosenbrock, an optimum on
a bound), candidates inside the box, and a JSON checkpoint that resumes bit for bit."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mubot.errors import ConfigError
from mubot.optim import DEFAULT_OPTIMIZER, OPTIMIZERS, build_optimizer, display_name, key_from_dict, key_to_dict, new_key, optimizer_config
from mubot.optim.cmaes import into_box, out_of_box

from .conftest import run_optimizer


def _make(table, d=5, lo=-3.0, hi=3.0, mu0=0.0, sigma0=1.0):
    name, cfg = optimizer_config(table)
    return build_optimizer(name, cfg, np.full(d, mu0), np.full(d, sigma0), np.full(d, lo), np.full(d, hi))




def sphere(X):
    return -np.sum((X - 1.5) ** 2, axis=1)


def rosenbrock(X):
    return -np.sum(100 * (X[:, 1:] - X[:, :-1] ** 2) ** 2 + (1 - X[:, :-1]) ** 2, axis=1)


def on_the_bound(X):
    """Maximum at x = upper bound (3) in every coordinate: a linear slope."""
    return np.sum(X, axis=1)


CASES = {
    "cmaes": {"name": "cmaes", "rollouts": 10},
    "cmaes-ipop": {"name": "cmaes", "rollouts": 10, "restarts": "ipop"},
    "cmaes-bipop": {"name": "cmaes", "rollouts": 10, "restarts": "bipop"},
    "pgpe-modern": {"name": "pgpe", "rollouts": 20, "symmetric": True, "fitness_shaping": "centered-rank", "step": "clipup",
                    "space": "normalized", "alpha_mu": 0.05, "alpha_sigma": 0.1, "sigma_max_change": 0.2, "baseline": "mean"},
}


@pytest.mark.parametrize("case", ["cmaes", "cmaes-ipop", "cmaes-bipop"])
def test_cmaes_solves_sphere_and_rosenbrock(case):
    opt = _make(CASES[case])
    st, X = run_optimizer(opt, sphere, 150)
    np.testing.assert_allclose(opt.mean(st), 1.5, atol=1e-4)
    assert np.all(X >= -3.0) and np.all(X <= 3.0)
    opt = _make(CASES[case], d=4, lo=-2.0, hi=2.0)
    st, _ = run_optimizer(opt, rosenbrock, 400)
    assert rosenbrock(opt.mean(st)[None])[0] > -1e-6
    np.testing.assert_allclose(opt.mean(st), 1.0, atol=1e-3)


@pytest.mark.parametrize("case", list(CASES))
def test_optimum_on_a_bound_is_found_and_never_left(case):
    opt = _make(CASES[case])
    st, X = run_optimizer(opt, on_the_bound, 200)
    assert np.all(np.isfinite(X)) and np.all(X >= -3.0) and np.all(X <= 3.0)
    assert np.all(opt.mean(st) > 3.0 - 1e-2)


def test_random_search_is_uniform_and_keeps_the_best():
    opt = _make({"name": "random", "rollouts": 50}, d=2, lo=0.0, hi=1.0, mu0=0.5)
    st, X = run_optimizer(opt, lambda X: -np.sum((X - 0.2) ** 2, axis=1), 40)
    assert X.min() >= 0.0 and X.max() <= 1.0
    # uniform: each coordinate's mean and variance match U(0, 1) (2000 draws: ~5σ bounds)
    np.testing.assert_allclose(X.mean(axis=0), 0.5, atol=0.035)
    np.testing.assert_allclose(X.var(axis=0), 1 / 12, atol=0.01)
    best = X[np.argmax(-np.sum((X - 0.2) ** 2, axis=1))]
    np.testing.assert_array_equal(opt.mean(st), best)


@pytest.mark.parametrize("table", [{"name": "pgpe", "symmetric": True, "step": "adam", "rollouts": 6}, {"name": "cmaes", "rollouts": 6},
                                   {"name": "cmaes", "rollouts": 4, "restarts": "bipop", "tolfun": 1e-3}, {"name": "random"}],
                         ids=["pgpe", "cmaes", "cmaes-bipop", "random"])
def test_checkpoint_resumes_bit_for_bit(table):
    opt = _make(table)
    a, Xa = run_optimizer(opt, sphere, 60)
    b, Xb = run_optimizer(opt, sphere, 60, checkpoint_at=25)
    assert np.array_equal(Xa, Xb)
    assert np.array_equal(opt.mean(a), opt.mean(b)) and np.array_equal(opt.std(a), opt.std(b))


def test_cmaes_leaves_the_global_numpy_stream_alone():
    opt = _make(CASES["cmaes-ipop"])
    np.random.seed(123)
    expect = np.random.random(3)
    np.random.seed(123)
    run_optimizer(opt, sphere, 30)
    assert np.array_equal(np.random.random(3), expect)


def test_registry_and_bad_settings():
    assert set(OPTIMIZERS) == {"pgpe", "cmaes", "random", "bo"}
    for table, message in [({"name": "nelder-mead"}, "optimizer.name: expected one of pgpe, cmaes, random, bo"),
                           ({"name": "cmaes", "sigma0": 0.0}, "optimizer.sigma0: must be > 0"),
                           ({"name": "cmaes", "restarts": "lpop"}, "optimizer.restarts: expected one of none, ipop, bipop"),
                           ({"name": "cmaes", "alpha_mu": 0.1}, "optimizer.alpha_mu: unknown key"),
                           ({"name": "random", "rollouts": 0}, "optimizer.rollouts: must be >= 1")]:
        with pytest.raises(ConfigError, match=message):
            optimizer_config(table)


PURE = {"pgpe": {"name": "pgpe", "rollouts": 6, "symmetric": True, "step": "adam"}, "cmaes": {"name": "cmaes", "rollouts": 6},
        "cmaes-bipop": {"name": "cmaes", "rollouts": 4, "restarts": "bipop", "tolfun": 1e-1}, "random": {"name": "random", "rollouts": 5},
        "bo": {"name": "bo", "rollouts": 3, "initial": 4}, "bo-replicates": {"name": "bo", "rollouts": 3, "initial": 3, "replicates": 1}}


def _plain(opt, st) -> str:
    return json.dumps(opt.state_to_dict(st), allow_nan=False, sort_keys=True)


def _only_json_leaves(obj) -> bool:
    """Plain JSON values all the way down: no blob (a pickle would be a long string)."""
    if isinstance(obj, dict):
        return all(isinstance(k, str) and _only_json_leaves(v) for k, v in obj.items())
    if isinstance(obj, list):
        return all(_only_json_leaves(v) for v in obj)
    return obj is None or isinstance(obj, (bool, int, float)) or (isinstance(obj, str) and len(obj) < 40)


@pytest.mark.parametrize("case", list(PURE))
def test_ask_and_tell_are_pure_and_the_state_is_plain_json(case):
    opt = _make(PURE[case])
    key = new_key(1)
    st = opt.init(key)
    for k in range(300):  # past BO's initial design; BIPOP past a restart
        X, st = opt.ask(st, key)
        st = opt.tell(st, X, sphere(X))
        if k >= 2 and (case != "cmaes-bipop" or st.run >= 1):
            break
    assert case != "cmaes-bipop" or st.run >= 1
    before, k = _plain(opt, st), key_to_dict(key)
    X1, a1 = opt.ask(st, key_from_dict(k))
    X2, a2 = opt.ask(st, key_from_dict(k))
    assert np.array_equal(X1, X2) and _plain(opt, a1) == _plain(opt, a2) and _plain(opt, st) == before  # ask: same key, same batch
    asked = _plain(opt, a1)
    f = sphere(X1) + 100.0  # better than anything seen: every optimiser's state moves
    t1, t2 = opt.tell(a1, X1, f), opt.tell(a1, X1, f)
    assert _plain(opt, t1) == _plain(opt, t2) != asked  # tell twice on one state: one result, and it moved
    assert _plain(opt, a1) == asked and _plain(opt, st) == before  # neither state was changed
    assert _only_json_leaves(json.loads(_plain(opt, t1)))
    back = opt.state_from_dict(json.loads(_plain(opt, t1)))
    assert np.array_equal(opt.mean(back), opt.mean(t1)) and np.array_equal(opt.std(back), opt.std(t1))


def test_cmaes_box_transformation_is_pycmas():
    """The map of the unbounded search space onto the box is pycma's BoundTransform (lin-quad,
    periodic), and out_of_box inverts it on its invertible branch."""
    import cma

    tf = cma.transformations.BoxConstraintsLinQuadTransformation([[0.0, 1.0]])
    y = np.random.default_rng(3).normal(0.5, 2.0, (500, 4))
    np.testing.assert_allclose(into_box(y), np.array([tf(row) for row in y]), rtol=0, atol=1e-15)
    u = np.random.default_rng(4).random((200, 4))
    np.testing.assert_allclose(into_box(out_of_box(u)), u, rtol=0, atol=1e-15)
    assert out_of_box(np.array([0.0, 1.0])).tolist() == pytest.approx([-0.05, 1.05])


def test_cmaes_tells_an_injected_batch_without_blowing_up():
    """Candidates it did not ask (here the asked ones moved onto a bound) are taken in with a
    bounded step: σ stays finite and of its order."""
    opt = _make({"name": "cmaes", "rollouts": 8})
    key = new_key(0)
    st = opt.init(key)
    for _ in range(20):
        X, st = opt.ask(st, key)
        X = np.clip(X + 2.0, -3.0, 3.0)
        st = opt.tell(st, X, -np.sum(X**2, axis=1))
    assert 1e-3 < st.sigma < 1.0 and np.all(np.isfinite(opt.mean(st)))


def test_one_default_and_one_name_list():
    _, cfg = optimizer_config({})
    assert DEFAULT_OPTIMIZER == "pgpe" and type(cfg).__name__ == "PGPEConfig"
    assert [display_name(n) for n in OPTIMIZERS] == ["PGPE", "CMA-ES", "random search", "Bayesian optimisation"]
