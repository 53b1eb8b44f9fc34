"""The phase-bias coupling: its lag locks from any initial state and follows β, against SciPy's
DOP853; the amplitude mode; the steady-state analysis; the travelling-wave presets."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mubot.cli.main import main
from mubot.cpg import analyze, compile_networks, cpg_rollout, integrate, load_cpg, steady_state
from mubot.cpg.analysis import fundamental_phases
from mubot.errors import ConfigError
from mubot.sim import SimConfig
from mubot.train.config import load_train_config, resolve


def _wave(**changes):
    return replace(load_cpg("wave").network, **changes)


def _lags(t, outputs, window):
    """Neighbour lags (rad) over the window's whole periods, at the frequency of module 1."""
    sel = (t >= window[0]) & (t <= window[1])
    f = analyze(t[sel], outputs[sel], transient=window[0]).frequency_hz
    p = fundamental_phases(t[sel], outputs[sel], f)
    return np.angle(p[:-1] / p[1:])


def _scipy_lags(general, z0s, T=5.0):
    """Every initial state of z0s (S, 2n) integrated at once by DOP853; lags over 4–5 s."""
    n, S = general.n, z0s.shape[0]

    def f(_, Z):
        z = Z.reshape(S, 2 * n)
        x, xa = z[:, :n], z[:, n:]
        y = np.maximum(x, 0.0)
        dx = (-x - y @ general.C.T + general.s - general.b * xa) / general.tau1
        dxa = (-xa + y) / general.tau2
        return np.concatenate([dx, dxa], axis=1).ravel()

    t = np.arange(0, T + 1e-9, 1e-3)
    sol = solve_ivp(f, (0, T), z0s.ravel(), method="DOP853", rtol=1e-8, atol=1e-10, max_step=2e-3, t_eval=t)
    assert sol.success
    Z = sol.y.T.reshape(len(t), S, 2 * n)
    y = np.maximum(Z[:, :, :n], 0.0)
    V = y @ general.O.T  # (T, S, m)
    return np.array([_lags(t, V[:, s], (4.0, 5.0)) for s in range(S)])


def test_lag_locks_from_any_initial_state_and_follows_beta():
    """Done-when of the wave issue: over random initial states the lags after 5 s agree within
    0.05 rad, and they follow β monotonically across 0.3–1.6 rad (SciPy DOP853)."""
    rng = np.random.default_rng(4)
    means = []
    for beta in (-0.2, 0.7, 1.45):
        g = compile_networks([_wave(beta=beta)])[0]
        n = g.n
        z0s = np.concatenate([rng.uniform(-2, 2, size=(10, n)), rng.uniform(0, 2, size=(10, n))], axis=1)
        lags = _scipy_lags(g, z0s)
        spread = np.abs(np.angle(np.exp(1j * (lags - lags[0])))).max()
        assert spread < 0.05, (beta, spread)
        means.append(lags.mean(axis=0))
    means = np.array(means)
    assert np.all(np.diff(means, axis=0) > 0.3)  # every link's lag grows with β
    assert means.min() < 0.3 and means.max() > 1.6


def test_rk4_of_the_phase_bias_network_matches_dop853():
    g = compile_networks([_wave(beta=1.0, w=0.3)])[0]
    traj = integrate(g, 1.0, dt=1e-4, record_rate=100.0)
    n = g.n

    def f(_, z):
        x, xa = z[:n], z[n:]
        y = np.maximum(x, 0.0)
        return np.concatenate([(-x - g.C @ y + g.s - g.b * xa) / g.tau1, (-xa + y) / g.tau2])

    sol = solve_ivp(f, (0, 1.0), g.z0(), method="DOP853", rtol=1e-10, atol=1e-12, max_step=1e-3, t_eval=traj.t)
    np.testing.assert_allclose(traj.z[0], sol.y.T, rtol=0, atol=1e-6)


def test_lag_vs_beta_is_monotone_over_the_whole_range():
    betas = np.linspace(-0.3, 1.8, 8)
    nets = [_wave(beta=b) for b in betas]
    traj = integrate(nets, 8.0, dt=2e-4, record_rate=1000.0)
    lags = np.array([_lags(traj.t, traj.voltage[i], (6.0, 8.0)) for i in range(len(betas))])
    assert np.all(np.diff(lags, axis=0) > 0)
    np.testing.assert_allclose(lags[:, 1], lags[:, 2], atol=0.03)  # one lag along the body


@pytest.mark.parametrize("amplitude", [4.0, 15.0])
def test_amplitude_mode_sets_the_peak_voltage_without_clipping(amplitude):
    net = _wave(beta=1.0, amplitude=amplitude)
    traj = integrate(net, 11.0, dt=5e-4, record_rate=1000.0)
    peak = np.abs(traj.voltage[0, traj.t >= 8.0]).max(axis=0)
    np.testing.assert_allclose(peak, amplitude, rtol=2e-3)  # calibrated at 2 ms, measured at 0.5 ms
    # in the loop (no feedback) the robot gets that smooth wave: the same steady peak, and (but
    # for the start-up's overshoot) nothing on the 15 V clip
    space = load_cpg("wave").space
    roll = cpg_rollout("mubot-5", space, space.values_of(net)[None], SimConfig(duration=11.0, record_rate=500.0))
    rec = roll.recording
    steady = rec.t >= 8.0
    np.testing.assert_allclose(np.abs(rec.command[0, steady]).max(axis=0), amplitude, rtol=3e-3)
    assert np.mean(np.abs(rec.command[0]) >= 15.0) < 0.01


def test_a_network_compiles_the_same_alone_and_in_any_batch():
    """The amplitude gains and the head's frequency are measured on each network at its own step
    (τ1/10, τ1/2.5): a slow network beside a fast one (τ1 = 5 ms) used to be measured at the fast
    one's step, so an episode's best rollout re-simulated alone swam another gait (issue 22)."""
    slow = _wave(beta=1.0, amplitude=12.0)
    fast = replace(slow, tau1=0.005)
    alone = compile_networks([slow])[0].controller_row()
    for batch in ([slow, fast], [fast, slow, fast]):
        rows = [g.controller_row() for g in compile_networks(batch)]
        np.testing.assert_array_equal(rows[batch.index(slow)], alone)
        np.testing.assert_array_equal(rows[batch.index(fast)], compile_networks([fast])[0].controller_row())
    assert not np.array_equal(alone, compile_networks([fast])[0].controller_row())


def test_steady_state_analysis_of_the_thesis_ring_and_a_drifting_pair():
    """Table 2-2's ring pulls its modules into phase: steady lags ≈ 0, locked. Two sinusoids of
    different frequencies are never locked."""
    net = load_cpg("thesis-table-2-2").network

    def run(T):
        tr = integrate(net, T, dt=1e-4, record_rate=1000.0)
        return tr.t, tr.voltage[0]

    s = steady_state(run)
    assert s.locked and s.shared_frequency
    assert np.abs(s.phase_lags_rad).max() < 0.01
    assert s.frequency_hz == pytest.approx(4.197, abs=0.01)

    def drifting(T):
        t = np.arange(0, T, 1e-3)
        return t, np.stack([np.sin(2 * np.pi * 3.0 * t), np.sin(2 * np.pi * 3.1 * t)], axis=1)

    d = steady_state(drifting, max_duration=16.0)
    assert not d.locked and not d.shared_frequency
    assert d.drift_rad_per_period[0] == pytest.approx(2 * np.pi * 0.1 / 3.0, rel=0.05)


def test_cli_cpg_reports_steady_state(capsys):
    assert main(["cpg", "--preset", "thesis-table-2-2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["locked"] is True and np.abs(out["phase_lags_rad"]).max() < 0.01
    for key in ("frequency_hz", "amplitudes", "phase_lags_rad", "drift_rad_per_period", "lag_spread_rad", "shared_frequency"):
        assert key in out
    assert main(["cpg", "--preset", "wave", "--beta", "1.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["locked"] and min(out["phase_lags_rad"]) > 1.3
    np.testing.assert_allclose(out["amplitudes"], 7.5, rtol=2e-3)
    assert main(["cpg", "--dt", "0"]) == 2
    assert "--dt: must be > 0" in capsys.readouterr().err


def test_wave_space_and_bad_descriptions():
    space = load_cpg("wave").space
    assert space.names == ["b", "tau1", "tau2", "a", "w", "beta", "amplitude"]
    base = load_cpg("wave").to_table()
    from mubot.cpg import cpg_from_dict

    for change, message in [({"feedback_from": "tail"}, "the phase-bias coupling is a head → tail chain"),
                            ({"gain_v": 2.0}, "cpg.gain_v: not with parameters.amplitude"),
                            ({"parameters": {**base["parameters"], "amplitude": -1.0}}, "cpg.amplitude: must be >= 0")]:
        with pytest.raises(ConfigError, match=message):
            cpg_from_dict({**base, **change})


def test_wave_trial2_starts_from_trial_1s_answer_inside_its_box(capsys):
    """wave-trial2's start (cpg preset wave-trial1-answer) is a trial-1 gait that holds: inside the
    wave preset's box, the training's own initial mean, and 0.3655 m/s over the final 3 s of 11 s
    from rest with the 0.5 s soft start at 2 ms and at 0.5 ms to 1e-4 (its header's figure)."""
    cfg = resolve(load_train_config("wave-trial2"))
    answer, wave = load_cpg("wave-trial1-answer"), load_cpg("wave")
    x = answer.space.defaults()
    np.testing.assert_array_equal(cfg.space.defaults(), x)
    np.testing.assert_array_equal(answer.space.lower(), wave.space.lower())
    np.testing.assert_array_equal(answer.space.upper(), wave.space.upper())
    assert np.all(x >= wave.space.lower()) and np.all(x <= wave.space.upper())
    speeds = []
    for dt in (2e-3, 5e-4):
        capsys.readouterr()
        assert main(["simulate", "--cpg", "wave-trial1-answer", "--ramp", "0.5", "--dt", str(dt), "--json", "--quiet"]) == 0
        out = json.loads(capsys.readouterr().out)
        speeds.append(out["mean_forward_speed_m_s"])
    assert speeds[0] == pytest.approx(speeds[1], rel=1e-4) and speeds[1] == pytest.approx(0.3655, abs=1e-4)
