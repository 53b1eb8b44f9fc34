"""Bayesian optimisation behind the seam: known optima (a 6-d quadratic, Branin, an optimum on a
bound) within a few dozen evaluations, candidates inside the box, noise tolerated, a warm-start
box, a JSON checkpoint that resumes bit for bit, one-line errors, and a training smoke run."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("sklearn", reason='the optional extra: pip install "mubot[bo]"')

from mubot.cli.main import main  # noqa: E402
from mubot.errors import ConfigError  # noqa: E402
from mubot.optim import build_optimizer, key_from_dict, key_to_dict, new_key, optimizer_config  # noqa: E402

from .conftest import run_optimizer  # noqa: E402

#: small acquisition settings: the tests measure behaviour, not the last digit of an optimum
FAST = {"candidates": 256, "local_starts": 2, "restarts": 1}


def _make(table, d=6, lo=0.0, hi=1.0, mu0=None, sigma0=0.2):
    name, cfg = optimizer_config({"name": "bo", **FAST, **table})
    lo, hi = np.broadcast_to(np.asarray(lo, float), (d,)), np.broadcast_to(np.asarray(hi, float), (d,))
    mu0 = (lo + hi) / 2 if mu0 is None else np.asarray(mu0, float)
    return build_optimizer(name, cfg, mu0, np.full(d, sigma0), lo, hi)




CENTRE = np.array([0.2, 0.35, 0.5, 0.65, 0.8, 0.3])


def quadratic(X):
    """A 6-d anisotropic quadratic, maximum 0 at CENTRE."""
    return -np.sum(np.arange(1, 7) * (X - CENTRE) ** 2, axis=1)


def branin(X):
    """Branin (negated, to maximise) on x1 ∈ [−5, 10], x2 ∈ [0, 15]: maximum −0.397887 at three points."""
    x1, x2 = X[:, 0], X[:, 1]
    b, c, t = 5.1 / (4 * math.pi**2), 5 / math.pi, 1 / (8 * math.pi)
    return -((x2 - b * x1**2 + c * x1 - 6) ** 2 + 10 * (1 - t) * np.cos(x1) + 10)


def test_quadratic_in_6d_reaches_its_optimum_within_60_evaluations():
    opt = _make({"rollouts": 5, "noise": "none"})
    st, X = run_optimizer(opt, quadratic, 12)
    assert X.shape == (60, 6) and np.all(X >= 0.0) and np.all(X <= 1.0)
    assert quadratic(opt.mean(st)[None])[0] > -0.01  # the start (the box's centre) scores −0.36


def test_branin_reaches_its_optimum_within_40_evaluations():
    opt = _make({"rollouts": 4, "initial": 8, "noise": "none"}, d=2, lo=[-5.0, 0.0], hi=[10.0, 15.0])
    st, X = run_optimizer(opt, branin, 10)
    assert np.all(X[:, 0] >= -5) and np.all(X[:, 0] <= 10) and np.all(X[:, 1] >= 0) and np.all(X[:, 1] <= 15)
    assert branin(opt.mean(st)[None])[0] > -0.397887 - 0.05


def test_noisy_quadratic_incumbent_is_the_posterior_best_not_the_luckiest_rollout():
    rng = np.random.default_rng(1)
    opt = _make({"rollouts": 5})
    st, _ = run_optimizer(opt, lambda X: quadratic(X) + 0.05 * rng.standard_normal(X.shape[0]), 12)
    assert quadratic(opt.mean(st)[None])[0] > -0.05
    X, st = opt.ask(st, new_key(9))
    st = opt.tell(st, X, quadratic(X) + 0.05 * rng.standard_normal(5))
    assert opt.noise_var(st) > 1e-3  # the noise was fitted, not ignored (standardised units)


def test_optimum_on_a_bound_and_the_log_scale():
    # maximum at the upper corner; parameter 0 spans two decades, so it is searched on a log scale
    opt = _make({"rollouts": 5}, d=3, lo=[0.01, 0.0, 0.0], hi=[1.0, 1.0, 1.0])
    assert opt.log.tolist() == [True, False, False]
    st, X = run_optimizer(opt, lambda X: np.log(X[:, 0]) + X[:, 1] + X[:, 2], 8)
    assert np.all(X >= [0.01, 0, 0]) and np.all(X <= 1.0)
    assert np.all(opt.mean(st) > 0.95)


def test_warm_start_box_and_first_point():
    mu0 = np.full(6, 0.3)
    opt = _make({"rollouts": 5, "prior": "mean", "prior_width": 2.0}, mu0=mu0, sigma0=0.05)
    st, X = run_optimizer(opt, quadratic, 3)
    np.testing.assert_array_equal(X[0], mu0)  # the warm start is the first rollout
    assert np.all(X >= 0.2 - 1e-12) and np.all(X <= 0.4 + 1e-12)  # mean ± 2 sigma0
    assert np.all(opt.std(st) > 0)


@pytest.mark.parametrize("table", [{}, {"trust_region": True, "acquisition": "ucb"}], ids=["logei", "trust-region-ucb"])
def test_checkpoint_resumes_bit_for_bit(table):
    opt = _make({"rollouts": 3, "initial": 4, **table})
    a, Xa = run_optimizer(opt, lambda X: quadratic(X) + 0.01 * np.sin(40 * X[:, 0]), 7)
    b, Xb = run_optimizer(opt, lambda X: quadratic(X) + 0.01 * np.sin(40 * X[:, 0]), 7, checkpoint_at=4)
    assert np.array_equal(Xa, Xb)
    assert np.array_equal(opt.mean(a), opt.mean(b)) and np.array_equal(opt.std(a), opt.std(b))
    assert (a.tr is not None) == bool(table) and a.tr == b.tr
    c, Xc = run_optimizer(opt, quadratic, 7, seed=1)  # another seed: another design
    assert not np.array_equal(Xa[:4], Xc[:4])


def test_corrupt_state_and_misuse():
    opt = _make({"rollouts": 2, "initial": 2})
    key = new_key(0)
    X, st = opt.ask(opt.init(key), key)
    data = opt.state_to_dict(st)
    with pytest.raises(ValueError, match="incumbent"):
        opt.state_from_dict({**data, "incumbent": 5})
    with pytest.raises(ValueError, match="X: values must be finite"):
        opt.state_from_dict({**data, "X": [[float("nan")] * 6]})
    with pytest.raises(ValueError, match="expected 2 finite rewards"):
        opt.tell(st, X, np.array([1.0, np.nan]))
    with pytest.raises(ValueError, match="finite 6-parameter vectors"):
        opt.tell(st, X[:, :3], np.array([1.0, 0.0]))


@pytest.mark.parametrize("table, message", [
    ({"rollouts": 0}, "optimizer.rollouts: must be >= 1"),
    ({"initial": 1}, "optimizer.initial: must be >= 2"),
    ({"acquisition": "pi"}, "optimizer.acquisition: expected one of logei, nei, ucb"),
    ({"noise": "white"}, "optimizer.noise: expected one of fit, none"),
    ({"prior": "run"}, "optimizer.prior: expected one of bounds, mean"),
    ({"prior_width": 0}, "optimizer.prior_width: must be > 0"),
    ({"sigma0": 0.2}, "optimizer.sigma0: unknown key"),
])
def test_bad_settings_are_one_line_errors(table, message):
    with pytest.raises(ConfigError, match=message) as exc:
        optimizer_config({"name": "bo", **table})
    assert "\n" not in str(exc.value)


def test_infinite_bounds_are_refused():
    name, cfg = optimizer_config({"name": "bo"})
    with pytest.raises(ConfigError, match="finite bounds"):
        build_optimizer(name, cfg, np.zeros(2), np.ones(2), np.array([-np.inf, 0.0]), np.ones(2))


def test_train_smoke_run(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["train", "thesis-trial1-bo", "--episodes", "2", "--out", str(out), "--quiet", "--json",
               "--set", "sim.duration_s=4.0", "--set", "optimizer.initial=6", "--set", "optimizer.candidates=128"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["rollouts"] == 10 and math.isfinite(summary["final_reward"])
    ck = json.loads((out / "checkpoint.json").read_text())
    assert len(ck["state"]["y"]) == 10 and ck["state"]["theta"] is not None
    # resumed to 3 episodes, it continues from the checkpoint
    assert main(["train", "--resume", str(out), "--episodes", "3", "--quiet"]) == 0
    assert len(json.loads((out / "checkpoint.json").read_text())["state"]["y"]) == 15


def test_measured_rounds_with_bo_are_the_training_run(tmp_path, capsys):
    """ask/tell with mubot simulate as the robot: the physical robot's workflow, bit for bit the
    training run of the same preset, budget and seed (the GP is refitted from the run's files)."""
    sets = ["--set", "optimizer.rollouts=2", "--set", "optimizer.initial=4", "--set", "optimizer.candidates=64",
            "--set", "optimizer.restarts=0", "--set", "sim.duration_s=4.0"]
    d = tmp_path / "robot"
    assert main(["learn", "init", "wave-trial1-bo", "--out", str(d), "--episodes", "4", *sets]) == 0
    capsys.readouterr()
    for _ in range(8):
        assert main(["ask", str(d), "--json"]) == 0
        asked = json.loads(capsys.readouterr().out)
        assert main(["simulate", "--cpg", asked["cpg_toml"], "--duration", "4", "--json"]) == 0
        speed = json.loads(capsys.readouterr().out)["mean_forward_speed_m_s"]
        assert main(["tell", str(d), "--id", asked["id"], f"--reward={0.01 * 1000 * speed!r}", "--json"]) == 0
        told = json.loads(capsys.readouterr().out)
    assert told["episode"] == 4
    assert main(["train", "wave-trial1-bo", "--episodes", "4", *sets, "--out", str(tmp_path / "sim"), "--quiet"]) == 0
    final = json.loads((tmp_path / "sim" / "final.json").read_text())["final"]["parameters"]
    assert told["mean"] == pytest.approx(final, rel=0, abs=0)


def test_warm_start_from_a_simulated_run(tmp_path, capsys):
    """cpg = a run's cpg_learned.toml with prior = "mean": the first rollout is the learned
    CPG, every rollout stays inside its mean ± prior_width x sigma box."""
    sim = tmp_path / "sim"
    assert main(["train", "thesis-trial1", "--episodes", "2", "--set", "optimizer.rollouts=4", "--set", "sim.duration_s=4.0",
                 "--out", str(sim), "--quiet"]) == 0
    learned = json.loads((sim / "final.json").read_text())["final"]["parameters"]
    robot = tmp_path / "robot"
    assert main(["train", "thesis-trial1-bo", "--episodes", "3", "--out", str(robot), "--quiet", "--set", "sim.duration_s=4.0",
                 "--set", f"cpg={sim / 'cpg_learned.toml'}", "--set", "optimizer.prior=mean", "--set", "optimizer.prior_width=2.0",
                 "--set", "optimizer.initial=4", "--set", "optimizer.candidates=64"]) == 0
    capsys.readouterr()
    ck = json.loads((robot / "checkpoint.json").read_text())
    names = list(learned)
    from mubot.train.config import load_train_config, resolve

    cfg = resolve(load_train_config(str(robot / "config.toml")))
    opt = cfg.make_optimizer()
    X = np.array([opt._to_theta(np.asarray(u)) for u in ck["state"]["X"]])
    np.testing.assert_allclose(X[0], [learned[k] for k in names], rtol=1e-12)
    sigma = cfg.cpg.sigma
    lo = np.maximum(cfg.space.lower(), X[0] - 2.0 * sigma)
    hi = np.minimum(cfg.space.upper(), X[0] + 2.0 * sigma)
    assert np.all(X >= lo * (1 - 1e-12)) and np.all(X <= hi * (1 + 1e-12))


def test_trust_region_from_the_first_batch_resumes_through_the_run_files():
    """initial <= rollouts: the region's first bar is the first batch's best (finite), so later
    batches can succeed and the state survives the run directory's JSON writer."""
    from mubot.plain import plain

    opt = _make({"rollouts": 3, "initial": 3, "trust_region": True})
    f = lambda X: quadratic(X) + 0.01 * np.sin(40 * X[:, 0])  # noqa: E731
    a, Xa = run_optimizer(opt, f, 6)
    assert all(math.isfinite(v) for v in a.tr)
    key = new_key(0)
    st = opt.init(key)
    for k in range(6):
        if k == 3:
            st = opt.state_from_dict(json.loads(json.dumps(plain(opt.state_to_dict(st)), allow_nan=False)))
            key = key_from_dict(json.loads(json.dumps(key_to_dict(key))))
        X, st = opt.ask(st, key)
        np.testing.assert_array_equal(X, Xa[3 * k:3 * k + 3])
        st = opt.tell(st, X, f(X))
    assert st.tr == a.tr


def test_the_start_is_asked_exactly_not_its_round_trip():
    # 0.1 on a log axis [0.05, 1] does not survive exp(log(.)) to the last bit
    opt = _make({"rollouts": 2, "initial": 3}, d=2, lo=[0.05, 0.0], hi=[1.0, 1.0], mu0=[0.1, 0.3])
    assert opt.log.tolist() == [True, False]
    key = new_key(0)
    X, st = opt.ask(opt.init(key), key)
    assert X[0].tolist() == [0.1, 0.3]
    st = opt.tell(st, X, np.array([1.0, 0.0]))  # the start is the best: the incumbent, exactly
    assert opt.mean(st).tolist() == [0.1, 0.3]


@pytest.mark.parametrize("name", ["pgpe", "cmaes", "random", "bo"])
def test_whole_number_floats_are_integers(name):
    _, cfg = optimizer_config({"name": name, "rollouts": 4.0})
    assert type(cfg.popsize) is int and cfg.popsize == 4


def test_bad_means_and_empty_warm_boxes_are_one_line_errors():
    name, cfg = optimizer_config({"name": "bo"})
    with pytest.raises(ConfigError, match=r"parameter 1: initial mean outside the bounds \(got nan\)"):
        build_optimizer(name, cfg, np.array([0.5, np.nan]), np.ones(2), np.zeros(2), np.ones(2))
    name, cfg = optimizer_config({"name": "bo", "prior": "mean"})
    with pytest.raises(ConfigError, match="parameter 0: the warm start's box .* is empty"):
        build_optimizer(name, cfg, np.array([1.0, 0.5]), np.array([1e-17, 0.1]), np.zeros(2), np.ones(2) * 2)


def test_std_is_half_a_length_scale_inside_the_box():
    opt = _make({"rollouts": 4, "initial": 4}, d=2, lo=[-1.0, 0.0], hi=[1.0, 1.0])
    assert opt.log.tolist() == [False, False]
    key = new_key(3)
    X, st = opt.ask(opt.init(key), key)
    np.testing.assert_allclose(opt.std(st), [2 / math.sqrt(12), 1 / math.sqrt(12)])  # before a fit: uniform on the box
    st = opt.tell(st, X, quadratic(np.hstack([X, np.zeros((4, 4))])))
    ls, u = np.exp(st.theta[1:3]), st.X[st.incumbent]
    half_extent = 0.5 * (np.minimum(u + ls / 2, 1.0) - np.maximum(u - ls / 2, 0.0)) * np.array([2.0, 1.0])
    np.testing.assert_allclose(opt.std(st), half_extent, rtol=1e-12)


def test_a_missing_extra_is_a_one_line_error_naming_it(monkeypatch, tmp_path, capsys):
    import mubot.optim.bo as bo

    monkeypatch.setattr(bo, "GaussianProcessRegressor", None)  # as where scikit-learn is not installed
    rc = main(["train", "thesis-trial1-bo", "--episodes", "1", "--out", str(tmp_path / "r"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and 'pip install "mubot[bo]"' in err and "\n" not in err
    assert not (tmp_path / "r").exists()
    rc = main(["learn", "init", "thesis-trial1-bo", "--out", str(tmp_path / "robot")])
    assert rc == 2 and 'pip install "mubot[bo]"' in capsys.readouterr().err
    assert not (tmp_path / "robot").exists()
